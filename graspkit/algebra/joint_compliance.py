"""The joint compliance an actuation chain implies: dq = -C dtau with its reference input held.

The FGM's rows after the contact law are the actuation's own equations (eqs. 10-13 for the
soft synergy, or another chain's, :mod:`graspkit.model.actuation`). With the reference input
held (dsigma_r = 0, or dq_r, or dsigma at the end of a hard synergy), their solutions over
(dtau, dq and the chain's internal variables) form a #q-dimensional space parametrized by
dtau; -C maps dtau to dq on it (tau is the actuation's torque, which falls as the joints move
away from their references: dtau = -K_q dq for compliant joints, so C = K_q^-1). For the soft synergy C = K_q^-1 + S (K_sigma + Sigma)^-1 S^T, for
rigid joints on a position-controlled synergy C = 0; every chain gets it from the same
equations the FGM has, so it cannot drift from them.

This is the hand's stiffness as graspkit models it, the quantity checked against MuJoCo's own
forces (:mod:`graspkit.scene.hand_check`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..errors import SingularFGMError
from .fgm import FGM

__all__ = ["joint_compliance", "compliance_mismatch"]

_CONTACT_ROWS = ("object_equilibrium", "hand_equilibrium", "contact_law")


def joint_compliance(fgm: FGM) -> np.ndarray:
    """C (#q, #q) with dq = -C dtau for the chain of ``fgm`` at its reference input held.

    Raises :class:`SingularFGMError` when some joint torque has no balancing actuation (the
    chain leaves a joint direction without stiffness)."""
    act = fgm.actuation
    rows = [r for r in fgm.rows.names if r not in _CONTACT_ROWS]
    cols = [c for c in fgm.cols.names if c not in ("fc", "u", "w", act.reference)]
    layout = fgm.cols.sub(cols)
    A = fgm.matrix[np.ix_(fgm.rows.indices(rows), fgm.cols.indices(cols))]
    N = scipy.linalg.null_space(A)
    n_tau, n_q = N[layout.slice("tau")], N[layout.slice("q")]
    nq = n_tau.shape[0]
    s = np.linalg.svd(n_tau, compute_uv=False) if n_tau.size else np.zeros(0)
    if N.shape[1] != nq or (nq and s[-1] <= 1e-10 * s[0]):
        raise SingularFGMError(
            f"the actuation {act.describe()} leaves {nq - int(np.sum(s > 1e-10 * s[0])) if nq else 0} joint "
            "direction(s) without stiffness (a torque there has no balancing actuation force)",
            variables=("tau", "q"), equations=tuple(rows))
    return -n_q @ np.linalg.inv(n_tau)


def compliance_mismatch(C: np.ndarray, K: np.ndarray) -> tuple[float, np.ndarray]:
    """How far a modelled joint compliance C is from a measured stiffness K, direction by direction.

    The generalized eigenvalues lambda of K C (lambda = 1 where C = K^-1 along a direction; 0
    where the model is rigid and K is not, or where K has no stiffness) give
    max |lambda - 1|: the largest relative difference of the stiffness along any joint direction
    (0.1: some direction is 10% off). Returns it and the direction (#q,) where it is largest."""
    lam, vec = np.linalg.eig(K @ C)
    off = np.abs(lam - 1.0)
    i = int(np.argmax(off)) if off.size else 0
    if not off.size:
        return 0.0, np.zeros(0)
    direction = np.real(vec[:, i])
    return float(off[i]), direction / max(float(np.linalg.norm(direction)), 1e-300)
