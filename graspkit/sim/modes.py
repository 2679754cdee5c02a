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

__all__ = ["Modes", "ConstrainedModes", "contact_blocks", "tangent_stiffness"]


def contact_blocks(gm, Kc=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(f_qq, f_qu, f_uq, f_uu): d(generalized force on q, u)/d(q, u) of the contacts and the
    object at the reference of the grasp model ``gm`` (eq. 14's blocks; ``Kc`` in place of
    the model's)."""
    J, G, Kc = gm.J, gm.G, (gm.Kc if Kc is None else Kc)
    fuq = G @ Kc @ J if gm.Qg is None else G @ Kc @ J + gm.Qg
    return -gm.Qj - J.T @ Kc @ J, -gm.Uj + J.T @ Kc @ G.T, fuq, gm.Ug - G @ Kc @ G.T


def tangent_stiffness(gm, network=None, reduced=None, Kc=None) -> np.ndarray:
    """-d(generalized force)/d(coordinates) at the reference: over (q, u) with the actuation
    ``network``'s joint stiffness on free joints, over the ``reduced`` coordinates on rigid ones."""
    fqq, fqu, fuq, fuu = contact_blocks(gm, Kc)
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


class ConstrainedModes(Modes):
    """:class:`Modes` of a system whose coordinates keep the rigid constraints ``A x = 0`` (rows:
    MuJoCo's sticking friction): the modes of K and M on the null space Z of A, the damping
    C = M Z phi diag(2 omega) phi^T Z^T M, and displacements solved with the constraints held."""

    def __init__(self, K: np.ndarray, M: np.ndarray, A: np.ndarray):
        n = K.shape[0]
        A = scipy.linalg.orth(A.T).T if A.size else np.zeros((0, n))
        Z = scipy.linalg.null_space(A) if A.shape[0] else np.eye(n)
        Kz, Mz = Z.T @ K @ Z, Z.T @ M @ Z
        lam, phi = scipy.linalg.eigh(0.5 * (Kz + Kz.T), Mz)
        if lam[0] <= 0:
            raise SimulationError(
                f"the grasp's tangent stiffness with sticking contacts is not positive definite (smallest modal "
                f"stiffness {lam[0]:.3g}): the reference is not a stable equilibrium, a replay would not settle"
            )
        omega = np.sqrt(lam)
        self.omega_min, self.omega_max = float(omega[0]), float(omega[-1])
        MZphi = M @ Z @ phi
        self.C = MZphi @ np.diag(2.0 * omega) @ MZphi.T
        self._n = n
        self._K = scipy.linalg.lu_factor(np.block([[K, A.T], [A, np.zeros((A.shape[0], A.shape[0]))]]))

    def implied_displacement(self, r: np.ndarray) -> float:
        rhs = np.concatenate([r, np.zeros(self._K[0].shape[0] - self._n)])
        return float(np.max(np.abs(scipy.linalg.lu_solve(self._K, rhs)[: self._n])))
