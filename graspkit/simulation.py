"""Replaying quasi-static predictions in MuJoCo: spring mode.

The analysis model (the MJCF with the object on its virtual chain) is simulated by MuJoCo,
with every force of the paper's model applied by graspkit at each step and nothing else:

- each contact is a linear spring K_c between its two material points, pre-stretched by the
  preload: ``fc = fc0 + K_c p`` with p the displacement of the hand's material frame relative
  to the object's, in the object-attached contact frame (translation R_c^T (p_h - p_o), rotation
  vector of the relative rotation); fc acts on the object at p_o and -fc on the hand link at
  p_h (at p_o for ``conventions.jacobian = "coincident"``);
- the soft-synergy actuation of eqs. (10)-(13): joint springs ``tau = K_q (q_r - q)`` with
  ``q_r = q_r0 + S sigma``, and the (massless) synergy in equilibrium between
  ``eta = K_sigma (sigma_r - sigma)`` and ``eta = S^T tau``, solved exactly at every step;
- the external wrench ``w0 + dw`` as efforts of the object's virtual chain (``wrench =
  "object"``: a wrench fixed in the object frame), with w0 = -G fc0.

q_r0 and sigma_r0 pre-load the joint and synergy springs so that the reference is an exact
static equilibrium (:meth:`SpringReplay.reference_residual` reports the residual). Gravity,
MuJoCo's contacts, actuators, joint and tendon limits, equality constraints, friction loss and
passive springs and dampers are off (the FGM models none of them): w0 stands for every external
load of the reference. Damping (modal, critical, from the tangent stiffness of eq. 14) only
shapes the path to the new equilibrium. A run stops when the equilibrium is resolved in
displacement: both the displacement the static residual force r still implies, |K_t^-1 r|, and
the velocity times the slowest mode's time constant, |v| / omega_min, are below ``tolerance``
times the displacement scale of the input (|K_t^-1 f_input|), with K_t the tangent stiffness.
"""

from __future__ import annotations

import copy
import time as _time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.linalg

from .errors import GraspkitError
from .grasp import Grasp

__all__ = ["SimulationError", "Settle", "Replay", "SpringReplay"]


class SimulationError(GraspkitError):
    """A replay diverged, or cannot be set up for this grasp."""


@dataclass(frozen=True)
class Settle:
    """How a replay came to rest: simulated time [s] and steps; the final residual force
    (max |generalized force| [N, N m]) and velocity (max |qvel|); the displacement each implies
    (|K_t^-1 r|, |v| / omega_min) and the displacement tolerance they were held to."""

    settled: bool
    time: float
    steps: int
    residual: float
    velocity: float
    residual_displacement: float
    velocity_displacement: float
    tolerance: float
    wall_time: float


@dataclass(frozen=True)
class Replay:
    """The deviations from the reference that a replay settled to, by variable name
    (``fc, tau, eta, u, q, sigma``), and how it settled."""

    outputs: dict
    settle: Settle


def _rotvec(R: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).ravel())
    vec = np.zeros(3)
    mujoco.mju_quat2Vel(vec, quat, 1.0)
    return vec


class SpringReplay:
    """Spring-mode replay of a :class:`~graspkit.grasp.Grasp` (see the module doc).

    ``force_tolerance`` is relative to the force scale of the grasp and of the input;
    ``max_time`` [s] of simulated time bounds a run (default: 60 periods of the slowest mode).
    """

    def __init__(self, grasp: Grasp, *, tolerance: float = 1e-9, max_time: float | None = None):
        if grasp.scene is None or not grasp.material:
            raise SimulationError("spring mode needs a grasp extracted from an MJCF spec (graspkit.grasp.load_grasp)")
        self.grasp = grasp
        self.notes: list[str] = []
        scene, gm = grasp.scene, grasp.model
        m = self._build_model(grasp)
        m.opt.gravity[:] = 0.0
        # the FGM models none of MuJoCo's actuators, limits, equality constraints, friction loss or
        # passive springs and dampers (graspkit applies its own springs and damping)
        bits = mujoco.mjtDisableBit
        for bit in ("mjDSBL_ACTUATION", "mjDSBL_LIMIT", "mjDSBL_EQUALITY", "mjDSBL_FRICTIONLOSS", "mjDSBL_SPRING",
                    "mjDSBL_DAMPER"):
            m.opt.disableflags |= int(getattr(bits, bit))
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        m.jnt_stiffness[:] = 0.0
        m.dof_damping[:] = 0.0
        self.model, self.data = m, mujoco.MjData(m)
        self.hand_dofs, self.object_dofs = scene.hand_dofs, scene.object_dofs
        self.dofs = np.concatenate([self.hand_dofs, self.object_dofs])
        self.hand_qpos = m.jnt_qposadr[list(scene.hand_joints)]
        self.chain_qpos = m.jnt_qposadr[list(scene.chain_joints)]
        self.qpos_ref = scene.qpos_ref.copy()
        self.q_ref = self.qpos_ref[self.hand_qpos].copy()
        self.contacts = grasp.material
        self.point = grasp.spec.conventions.jacobian
        self.wrench_frame = grasp.spec.conventions.wrench
        self.fc0 = grasp.fc.copy()
        self.w0 = grasp.w0.copy()
        self.Kc, self.Kq, self.Ks, self.S = gm.Kc, gm.Kq, gm.Ks, gm.S
        self.tau0 = gm.J.T @ self.fc0
        self.eta0 = self.S.T @ self.tau0
        self.qr0 = self.q_ref + np.linalg.solve(self.Kq, self.tau0)
        self.sigma_r0 = np.linalg.solve(self.Ks, self.eta0)
        self._synergy = scipy.linalg.lu_factor(self.Ks + self.S.T @ self.Kq @ self.S)
        d = self.data
        d.qpos[:] = self.qpos_ref
        mujoco.mj_kinematics(m, d)
        self.R_ref = {b: d.xmat[b].reshape(3, 3).copy() for c in self.contacts for b in (c.hand_body, c.object_body)}
        self._damping_and_step()
        self.tolerance = tolerance
        self.max_time = max_time if max_time is not None else 60.0 * 2 * np.pi / self.omega_min
        self.sizes = [c.size for c in self.contacts]

    # --- set-up ---------------------------------------------------------------------------
    def _build_model(self, grasp: Grasp) -> mujoco.MjModel:
        """The simulated model: the analysis model with MuJoCo's contacts off."""
        m = copy.deepcopy(grasp.scene.model)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        return m

    def tangent_stiffness(self) -> np.ndarray:
        """-d(generalized force)/d(q, u) at the reference, from the model's matrices (eq. 14)."""
        gm = self.grasp.model
        J, G, Kc, Kq, S = gm.J, gm.G, gm.Kc, gm.Kq, gm.S
        syn = Kq @ S @ scipy.linalg.lu_solve(self._synergy, S.T @ Kq)
        fqq = -gm.Qj - J.T @ Kc @ J + syn - Kq
        fqu = -gm.Uj + J.T @ Kc @ G.T
        fuq = G @ Kc @ J
        fuu = gm.Ug - G @ Kc @ G.T
        return -np.block([[fqq, fqu], [fuq, fuu]])

    def _damping_and_step(self) -> None:
        m, d = self.model, self.data
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        M = M[np.ix_(self.dofs, self.dofs)]
        K = self.tangent_stiffness()
        self._Kt = scipy.linalg.lu_factor(K)
        Ks = 0.5 * (K + K.T)
        lam, phi = scipy.linalg.eigh(Ks, M)
        if lam[0] <= 0:
            raise SimulationError(
                f"the grasp's tangent stiffness is not positive definite (smallest modal stiffness {lam[0]:.3g}): "
                "the reference is not a stable equilibrium, a replay would not settle"
            )
        omega = np.sqrt(lam)
        self.omega_min, self.omega_max = float(omega[0]), float(omega[-1])
        # modal critical damping: C = M phi diag(2 omega) phi^T M (phi M-orthonormal)
        self.C = M @ phi @ np.diag(2.0 * omega) @ phi.T @ M
        m.opt.timestep = min(float(m.opt.timestep), 0.5 / self.omega_max)

    # --- forces -----------------------------------------------------------------------------
    def _state_forces(self, dw, dsigma_r, qfrc: np.ndarray) -> dict:
        """Add every model force at the current kinematics to ``qfrc``; returns the state."""
        d = self.data
        fc = self._contact_forces(qfrc)
        q = d.qpos[self.hand_qpos]
        sigma_r = self.sigma_r0 + dsigma_r
        sigma = scipy.linalg.lu_solve(self._synergy, self.Ks @ sigma_r - self.S.T @ self.Kq @ (self.qr0 - q))
        tau = self.Kq @ (self.qr0 + self.S @ sigma - q)
        qfrc[self.hand_dofs] += tau
        w = self.w0 + dw
        if self.wrench_frame == "world":
            qfrc[self.object_dofs] += w
        else:
            self._object_frame_wrench(w, qfrc)
        eta = self.Ks @ (sigma_r - sigma)
        return {"fc": fc, "tau": tau, "eta": eta, "sigma": sigma, "q": q.copy(), "u": d.qpos[self.chain_qpos].copy()}

    def _contact_forces(self, qfrc: np.ndarray) -> np.ndarray:
        """Spring forces fc = fc0 + K_c p between the material points, added to ``qfrc``."""
        m, d = self.model, self.data
        p, frames = [], []
        for c in self.contacts:
            Rh, Ro = d.xmat[c.hand_body].reshape(3, 3), d.xmat[c.object_body].reshape(3, 3)
            dRo = Ro @ self.R_ref[c.object_body].T
            Rc = dRo @ c.frame
            p_h = d.xpos[c.hand_body] + Rh @ c.r_hand
            p_o = d.xpos[c.object_body] + Ro @ c.r_object
            rel = _rotvec((Rh @ self.R_ref[c.hand_body].T) @ dRo.T)
            p.append(c.B @ np.concatenate([Rc.T @ (p_h - p_o), Rc.T @ rel]))
            frames.append((Rc, p_h, p_o))
        fc = self.fc0 + self.Kc @ np.concatenate(p)
        start = 0
        for c, (Rc, p_h, p_o), size in zip(self.contacts, frames, self.sizes):
            w6 = c.B.T @ fc[start : start + size]
            start += size
            F, M = Rc @ w6[:3], Rc @ w6[3:]
            mujoco.mj_applyFT(m, d, F, M, p_o, c.object_body, qfrc)
            mujoco.mj_applyFT(m, d, -F, -M, p_h if self.point == "material" else p_o, c.hand_body, qfrc)
        return fc

    def _residual(self, qfrc: np.ndarray) -> np.ndarray:
        """The static generalized-force residual on the hand and chain dofs."""
        return qfrc[self.dofs]

    def _final_state(self, dw, dsigma_r, state: dict) -> dict:
        """The state a run reports (spring mode: the last one evaluated)."""
        return state

    def world_forces(self, fc) -> tuple[np.ndarray, np.ndarray]:
        """(points, forces): the object's material points and the force part of each contact's
        fc in world coordinates, at the current kinematics. Shapes (ncontacts, 3)."""
        d = self.data
        points, forces, start = [], [], 0
        for c, size in zip(self.contacts, self.sizes):
            Ro = d.xmat[c.object_body].reshape(3, 3)
            Rc = Ro @ self.R_ref[c.object_body].T @ c.frame
            points.append(d.xpos[c.object_body] + Ro @ c.r_object)
            forces.append(Rc @ (c.B.T @ np.asarray(fc)[start : start + size])[:3])
            start += size
        return np.array(points), np.array(forces)

    def _object_frame_wrench(self, w, qfrc) -> None:
        m, d = self.model, self.data
        b = self.contacts[0].object_body
        dR = d.xmat[b].reshape(3, 3) @ self.R_ref[b].T
        if w.size == 3:  # planar: (Fx, Fy, Mz) in the object frame
            F, M = dR @ np.array([w[0], w[1], 0.0]), dR @ np.array([0.0, 0.0, w[2]])
        else:
            F, M = dR @ w[:3], dR @ w[3:]
        mujoco.mj_applyFT(m, d, F, M, d.xpos[b].copy(), b, qfrc)

    def displacement_scale(self, dw, dsigma_r) -> float:
        """|K_t^-1 f| for the generalized force f that the input adds at the reference."""
        f = np.zeros(self.dofs.size)
        nq = self.hand_dofs.size
        f[nq:] = dw
        sigma = scipy.linalg.lu_solve(self._synergy, self.Ks @ dsigma_r)
        f[:nq] = self.Kq @ self.S @ sigma
        x = float(np.max(np.abs(scipy.linalg.lu_solve(self._Kt, f)))) if f.size else 0.0
        return x if x > 0 else 1e-12 * max(float(self.model.stat.extent), 1.0)

    def reference_residual(self) -> float:
        """Max |generalized force| at the reference: zero for an exact static equilibrium."""
        m, d = self.model, self.data
        d.qpos[:] = self.qpos_ref
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)  # mj_applyFT's Jacobians need cdof
        qfrc = np.zeros(m.nv)
        self._state_forces(np.zeros_like(self.w0), np.zeros_like(self.sigma_r0), qfrc)
        return float(np.max(np.abs(qfrc[self.dofs])))

    # --- running ----------------------------------------------------------------------------
    def run(
        self,
        *,
        dw=None,
        dsigma_r=None,
        progress: Callable[[str], None] | None = None,
        on_frame: Callable[[float, "SpringReplay", dict], None] | None = None,
        frame_every: float | None = None,
    ) -> Replay:
        """Apply the inputs at t = 0 and simulate until static equilibrium.

        ``on_frame(t, replay, state)`` is called every ``frame_every`` seconds of simulated
        time (for recordings); ``progress`` receives a line about every second of wall time.
        """
        m, d = self.model, self.data
        dw = np.zeros_like(self.w0) if dw is None else np.asarray(dw, dtype=float)
        dsigma_r = np.zeros_like(self.sigma_r0) if dsigma_r is None else np.asarray(dsigma_r, dtype=float)
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self.qpos_ref
        tol = self.tolerance * self.displacement_scale(dw, dsigma_r)
        qfrc = d.qfrc_applied
        steps, start, last_report, next_frame = 0, _time.perf_counter(), _time.perf_counter(), 0.0
        settled = False
        residual = velocity = ex = ev = np.inf
        state: dict = {}
        max_steps = int(np.ceil(self.max_time / m.opt.timestep)) + 1
        bad = int(mujoco.mjtWarning.mjWARN_BADQACC)
        while d.time < self.max_time and steps < max_steps:
            mujoco.mj_step1(m, d)
            qfrc[:] = 0.0
            state = self._state_forces(dw, dsigma_r, qfrc)
            r = self._residual(qfrc)
            v = d.qvel[self.dofs]
            residual, velocity = float(np.max(np.abs(r))), float(np.max(np.abs(v)))
            if not (np.isfinite(residual) and np.isfinite(velocity)):
                raise SimulationError(f"the replay diverged at t = {d.time:.4g} s (non-finite forces)")
            if on_frame is not None and d.time >= next_frame:
                on_frame(d.time, self, state)
                next_frame += frame_every or 0.0
            ev = velocity / self.omega_min
            if ev <= tol:
                ex = float(np.max(np.abs(scipy.linalg.lu_solve(self._Kt, r))))
                if ex <= tol and steps > 0:
                    settled = True
                    break
            qfrc[self.dofs] -= self.C @ v
            mujoco.mj_step2(m, d)
            if d.warning[bad].number:  # MuJoCo resets the state (and time) when it diverges
                raise SimulationError(
                    f"the replay diverged after {steps} steps (MuJoCo: bad acceleration, state reset); "
                    f"time step {m.opt.timestep:.3g} s against the fastest mode's period {2 * np.pi / self.omega_max:.3g} s"
                )
            steps += 1
            now = _time.perf_counter()
            if progress is not None and now - last_report > 1.0:
                progress(f"settling: t = {d.time:.3g} s of at most {self.max_time:.3g} s, "
                         f"velocity x time constant {ev:.1e} (tolerance {tol:.1e})")
                last_report = now
        state = self._final_state(dw, dsigma_r, state)
        if on_frame is not None:
            on_frame(d.time, self, state)
        outputs = {
            "fc": state["fc"] - self.fc0,
            "tau": state["tau"] - self.tau0,
            "eta": state["eta"] - self.eta0,
            "u": state["u"],
            "q": state["q"] - self.q_ref,
            "sigma": state["sigma"],
        }
        wall = _time.perf_counter() - start
        if not np.isfinite(ex):
            ex = float(np.max(np.abs(scipy.linalg.lu_solve(self._Kt, self._residual(qfrc)))))
        return Replay(outputs, Settle(settled, float(d.time), steps, residual, velocity, ex, ev, tol, wall))
