"""The linearized dynamics of a replay at its reference: tangent stiffness, modes and modal
critical damping.

With K the tangent stiffness (from eq. 14's blocks, over the replay's coordinates: (q, u) on
free joints, (dsigma, u) or u on rigid ones) and M the mass matrix,
the generalized eigenproblem K phi = lambda M phi gives the modes; C = M phi diag(2 omega) phi^T M
(phi M-orthonormal) damps every mode critically. The damping only shapes a replay's path to
its static equilibrium; K also converts a residual force into the displacement it implies.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..errors import SimulationError

__all__ = ["Modes", "contact_blocks", "tangent_stiffness"]


def contact_blocks(gm) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(f_qq, f_qu, f_uq, f_uu): d(generalized force on q, u)/d(q, u) of the contacts and the
    object at the reference of the grasp model ``gm`` (eq. 14's blocks)."""
    J, G, Kc = gm.J, gm.G, gm.Kc
    return -gm.Qj - J.T @ Kc @ J, -gm.Uj + J.T @ Kc @ G.T, G @ Kc @ J, gm.Ug - G @ Kc @ G.T


def tangent_stiffness(gm, network=None, reduced=None) -> np.ndarray:
    """-d(generalized force)/d(coordinates) at the reference: over (q, u) with the actuation
    ``network``'s joint stiffness on free joints, over the ``reduced`` coordinates on rigid ones."""
    fqq, fqu, fuq, fuu = contact_blocks(gm)
    if reduced is not None:
        return reduced.tangent(fqq, fqu, fuq, fuu, gm.Sigma)
    return -np.block([[fqq + network.joint_stiffness, fqu], [fuq, fuu]])


class Modes:
    """``omega_min``/``omega_max`` [rad/s], the damping ``C`` (n, n), and
    :meth:`implied_displacement` for the stiffness ``K`` (n, n) and mass ``M`` (n, n)."""

    def __init__(self, K: np.ndarray, M: np.ndarray):
        self._K = scipy.linalg.lu_factor(K)
        lam, phi = scipy.linalg.eigh(0.5 * (K + K.T), M)
        if lam[0] <= 0:
            raise SimulationError(
                f"the grasp's tangent stiffness is not positive definite (smallest modal stiffness {lam[0]:.3g}): "
                "the reference is not a stable equilibrium, a replay would not settle"
            )
        omega = np.sqrt(lam)
        self.omega_min, self.omega_max = float(omega[0]), float(omega[-1])
        self.C = M @ phi @ np.diag(2.0 * omega) @ phi.T @ M

    def implied_displacement(self, r: np.ndarray) -> float:
        """max |K^-1 r|: the displacement the generalized force ``r`` implies."""
        return float(np.max(np.abs(scipy.linalg.lu_solve(self._K, r))))
