"""The massless actuation network of a chain on free joints (spring mode).

The actuation equations A_x dx + A_q dq + A_r dr = 0 (the FGM's rows below the hand's) give
x = (dtau, the actuation variables) for the joint deviation dq and the reference input dr. They
are exact for constant S, R and stiffnesses; a configuration-dependent synergy adds the
non-linear remainder of its two equations (eqs. 10-12 with psi(sigma) and S(sigma)^T), solved by
fixed-point (chord) iterations on the reference's A_x.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..errors import SimulationError

__all__ = ["ActuationNetwork"]


class ActuationNetwork:
    """``solve(dq, dr)`` returns the actuation's deviations by name (``tau`` and the chain's
    variables). ``joint_stiffness`` (#q, #q) is d(dtau)/d(dq) and ``input_torque`` (#q, #ref)
    d(dtau)/d(dr), both at the reference. ``tau0`` (#q,) is the reference joint torque J^T fc0."""

    CORE = ("object_equilibrium", "hand_equilibrium", "contact_law")

    def __init__(self, fgm, tau0: np.ndarray, synergy=None):
        act = fgm.actuation
        rows = [e for e in fgm.rows.names if e not in self.CORE]
        unknown = ["tau"] + [v for v in fgm.cols.names if v not in ("fc", "tau", "u", "q", "w", act.reference)]
        self.rows, self.layout = fgm.rows.sub(rows), fgm.cols.sub(unknown)
        r = fgm.rows.indices(rows)
        M = fgm.matrix
        A = M[np.ix_(r, fgm.cols.indices(unknown))]
        if A.shape[0] != A.shape[1]:  # pragma: no cover - the chains of graspkit.model.actuation are square
            raise SimulationError(f"the actuation {act.describe()} is not determined by q and its reference")
        self._lu = scipy.linalg.lu_factor(A)
        self._Aq = M[np.ix_(r, fgm.cols.indices(["q"]))]
        self._Ar = M[np.ix_(r, fgm.cols.indices([act.reference]))]
        tau = self.layout.slice("tau")
        self._Xq = -scipy.linalg.lu_solve(self._lu, self._Aq)  # x = Xq dq + Xr dr where the chain is linear
        self._Xr = -scipy.linalg.lu_solve(self._lu, self._Ar)
        self.joint_stiffness = self._Xq[tau]
        self.input_torque = self._Xr[tau]
        self.tau0 = tau0
        nonlinear = synergy is not None and not synergy.is_constant and "joint_elasticity" in self.rows
        self.synergy = synergy if nonlinear else None
        self._last = None
        if self.synergy is not None:
            self.S0 = synergy.matrix()
            self.Sigma = -np.asarray(fgm.block("synergy_equilibrium", "sigma"))
            self.Kq = np.asarray(fgm.block("joint_elasticity", "q"))

    def solve(self, dq: np.ndarray, dr: np.ndarray) -> dict[str, np.ndarray]:
        if self.synergy is None:
            return self.layout.split(self._Xq @ dq + self._Xr @ dr)
        rhs = self._Aq @ dq + self._Ar @ dr
        x = self._last if self._last is not None else self._Xq @ dq + self._Xr @ dr
        for _ in range(30):  # chord iterations, warm-started from the previous step's solution
            x_new = -scipy.linalg.lu_solve(self._lu, rhs + self._remainder(x, dr))
            done = np.max(np.abs(x_new - x)) <= 1e-12 * max(float(np.max(np.abs(x_new))), 1e-300)
            x = x_new
            if done:
                break
        self._last = x
        return self.layout.split(x)

    def _remainder(self, x: np.ndarray, dr: np.ndarray) -> np.ndarray:
        """The non-linear parts of the joint spring and the synergy equilibrium (rows of A)."""
        v = self.layout.split(x)
        ds = v["sigma"] if "sigma" in v else dr  # dsigma is the reference input of a chain ending on it
        dtau = v["tau"]
        rem = np.zeros(self.rows.total)
        rem[self.rows.slice("joint_elasticity")] = -self.Kq @ (self.synergy.psi(ds) - self.S0 @ ds)
        S = self.synergy.at(ds)
        rem[self.rows.slice("synergy_equilibrium")] = -(
            S.T @ (self.tau0 + dtau) - self.S0.T @ self.tau0 - self.S0.T @ dtau - self.Sigma @ ds)
        return rem
