"""Rigid joints in spring mode: the hand moves in the synergy's coordinates.

For a chain that starts with a hard synergy, q = q_ref + psi(dsigma). graspkit integrates the
reduced coordinates x (dsigma when it is free, i.e. with a compliant synergy, then the object
chain; only the chain when dsigma is the input) with MuJoCo's kinematics and ``mj_applyFT``:
semi-implicit Euler with the reference's mass matrix T^T M T (which shapes the path only), and
the generalized force on x: the synergy force S(sigma)^T f_hand of the joint-space forces plus
the synergy spring's eta. MuJoCo's equality constraints are soft, and their compliance would
show as a first-order error, hence this integrator.
"""

from __future__ import annotations

import numpy as np

from ..errors import SimulationError
from ..model.synergy import SynergyMap

__all__ = ["ReducedCoordinates"]


class ReducedCoordinates:
    """The reduced coordinates x of a rigid-joint replay and their semi-implicit Euler state
    (``x``, ``v``, ``t``). ``nq``/``nu`` are #q and #u; ``size`` is #x."""

    def __init__(self, grasp, tau0: np.ndarray, joint_types: np.ndarray):
        gm = grasp.model
        self.synergy = grasp.synergy if grasp.synergy is not None else SynergyMap.constant(gm.S)
        if np.any((joint_types != 2) & (joint_types != 3)):  # pragma: no cover - graspkit.scene keeps hinges/slides
            raise SimulationError("a rigid synergy replay needs hinge or slide hand joints")
        self.sigma_free = "Ks" in gm.actuation.parameters  # a compliant synergy: dsigma moves
        self.S0, self.Ks, self.tau0 = gm.S, gm.Ks, tau0
        self.eta0 = self.S0.T @ tau0
        self.ns, self.nq, self.nu = gm.sizes["sigma"], gm.sizes["q"], gm.sizes["u"]
        self.size = (self.ns if self.sigma_free else 0) + self.nu

    def transform(self) -> np.ndarray:
        """T = d(q, u)/dx at the reference, shape (#q + #u, #x)."""
        T = np.zeros((self.nq + self.nu, self.size))
        if self.sigma_free:
            T[: self.nq, : self.ns] = self.S0
        T[self.nq :, self.size - self.nu :] = np.eye(self.nu)
        return T

    def tangent(self, fqq, fqu, fuq, fuu, Sigma) -> np.ndarray:
        """-d(generalized force on x)/dx from the (q, u) blocks of d(force)/d(q, u)."""
        if not self.sigma_free:
            return -fuu
        S = self.S0
        return -np.block([[S.T @ fqq @ S - Sigma - self.Ks, S.T @ fqu], [fuq @ S, fuu]])

    def input_force(self, dref: np.ndarray, fuq: np.ndarray) -> np.ndarray:
        """The generalized force on x that the reference input ``dref`` adds at the reference."""
        f = np.zeros(self.size)
        if self.sigma_free:
            f[: self.ns] = self.Ks @ dref
        else:
            f[self.size - self.nu :] = fuq @ self.S0 @ dref
        return f

    def place(self, qpos: np.ndarray, qpos_ref, hand_qpos, chain_qpos, dref: np.ndarray) -> np.ndarray:
        """Write the configuration of the current x into ``qpos``; returns dsigma."""
        dsigma = self.x[: self.ns] if self.sigma_free else dref
        qpos[:] = qpos_ref
        qpos[hand_qpos] = qpos_ref[hand_qpos] + self.synergy.psi(dsigma)
        qpos[chain_qpos] = qpos_ref[chain_qpos] + self.x[self.size - self.nu :]
        return dsigma

    def reduce(self, dsigma, dref, f_hand: np.ndarray, f_object: np.ndarray) -> tuple[np.ndarray, dict]:
        """(generalized force on x, the actuation's deviations) for the joint-space forces of the
        contacts on the hand (``f_hand``) and of the contacts and the wrench on the chain."""
        S = self.synergy.at(dsigma)
        parts = []
        if self.sigma_free:
            deta = self.Ks @ (dref - dsigma)
            parts.append(S.T @ f_hand + self.eta0 + deta)
            act = {"dsigma": np.array(dsigma, copy=True), "deta": deta}
        else:
            act = {"deta": -S.T @ f_hand - self.eta0}
        act["dtau"] = -f_hand - self.tau0
        parts.append(f_object)
        return np.concatenate(parts), act

    def begin(self, mass: np.ndarray, timestep: float) -> None:
        self.x, self.v, self.t = np.zeros(self.size), np.zeros(self.size), 0.0
        self.dt = timestep
        self._Minv_dt = timestep * np.linalg.inv(mass)

    def advance(self, r: np.ndarray, v: np.ndarray, damping: np.ndarray) -> float:
        """One semi-implicit Euler step under the force ``r`` and ``damping`` (#x, #x); returns t."""
        self.v = v + self._Minv_dt @ (r - damping @ v)
        self.x = self.x + self.dt * self.v
        self.t += self.dt
        return self.t
