"""Replaying quasi-static predictions in MuJoCo: spring mode.

The analysis model (the MJCF with the object on its virtual chain) is simulated by MuJoCo,
with every force of the paper's model applied by graspkit at each step and nothing else:

- each contact is a linear spring K_c between its two material points, pre-stretched by the
  preload: ``fc = fc0 + K_c p`` with p the displacement of the hand's material frame relative
  to the object's, in the object-attached contact frame (translation R_c^T (p_h - p_o), rotation
  vector of the relative rotation); fc acts on the object at p_o and -fc on the hand link at
  p_h (at p_o for ``conventions.jacobian = "coincident"``);
- the actuation chain (:mod:`graspkit.model.actuation`), massless: on free joints (a chain starting
  with compliant joints or an adaptive synergy) its equations, below the hand's in the FGM, are
  solved at every step for the joint torque and the actuation variables given q and the
  reference input (for the soft synergy: joint springs ``tau = K_q (q_r - q)``, ``q_r = S
  sigma``, the synergy in equilibrium between ``eta = K_sigma (sigma_r - sigma)`` and ``eta =
  S^T tau``). These equations are exact for constant S, R and stiffnesses; a configuration-
  dependent synergy enters through its map psi(sigma) and S(sigma) (:mod:`graspkit.model.synergy`),
  solved by Newton iterations. On rigid joints (a chain starting with a hard synergy) the hand
  moves in the synergy's coordinates, q = q_ref + psi(dsigma): graspkit integrates the reduced
  coordinates (dsigma and the object chain; only the chain when dsigma is the input) with
  MuJoCo's kinematics and mj_applyFT, semi-implicit Euler and the reference's mass matrix
  T^T M T (which shapes the path only), and the synergy force S(sigma)^T (generalized force on
  the joints) plus the synergy spring's eta;
- the external wrench ``w0 + dw`` as efforts of the object's virtual chain (``wrench =
  "object"``: a wrench fixed in the object frame), with w0 = -G fc0.

The actuation is pre-loaded by tau0 = J^T fc0 so that the reference is an exact static
equilibrium (:meth:`SpringReplay.reference_residual` reports the residual); its variables are
reported as deviations from the reference. Gravity,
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

from ..errors import SimulationError
from ..scene.grasp import Grasp

__all__ = ["SimulationError", "Settle", "Replay", "SpringReplay"]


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


class ActuationNetwork:
    """The massless actuation of a chain on free joints (see the module doc).

    The actuation equations A_x dx + A_q dq + A_r dr = 0 (the FGM's rows below the hand's) give
    x = (dtau, the actuation variables) for the joint deviation dq and the reference input dr:
    ``solve(dq, dr)`` returns them by name. ``joint_stiffness`` (#q, #q) is d(dtau)/d(dq) and
    ``input_torque`` (#q, #ref) d(dtau)/d(dr), both at the reference. A configuration-dependent
    synergy adds the non-linear remainder of its two equations (eqs. 10-12 with psi(sigma) and
    S(sigma)^T), solved by fixed-point (chord) iterations on the reference's A_x.
    """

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
        self.joint_stiffness = -scipy.linalg.lu_solve(self._lu, self._Aq)[tau]
        self.input_torque = -scipy.linalg.lu_solve(self._lu, self._Ar)[tau]
        self.tau0 = tau0
        nonlinear = synergy is not None and not synergy.is_constant and "joint_elasticity" in self.rows
        self.synergy = synergy if nonlinear else None
        self._last = None
        if self.synergy is not None:
            self.S0 = synergy.matrix()
            self.Sigma = -np.asarray(fgm.block("synergy_equilibrium", "sigma"))
            self.Kq = np.asarray(fgm.block("joint_elasticity", "q"))

    def solve(self, dq: np.ndarray, dr: np.ndarray) -> dict[str, np.ndarray]:
        rhs = self._Aq @ dq + self._Ar @ dr
        if self.synergy is None:
            return self.layout.split(-scipy.linalg.lu_solve(self._lu, rhs))
        x = self._last if self._last is not None else -scipy.linalg.lu_solve(self._lu, rhs)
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


class SpringReplay:
    """Spring-mode replay of a :class:`~graspkit.scene.grasp.Grasp` (see the module doc).

    ``tolerance`` is relative to the displacement scale of the input; ``max_time`` [s] of
    simulated time bounds a run (default: 60 periods of the slowest mode). ``reference`` names
    the actuation's reference input (``sigma_r`` for the soft synergy; ``q_r``, ``sigma``
    for other chains), of size ``nref``.
    """

    def __init__(self, grasp: Grasp, *, tolerance: float = 1e-9, max_time: float | None = None):
        if grasp.scene is None or not grasp.material:
            raise SimulationError("spring mode needs a grasp extracted from an MJCF spec (graspkit.scene.grasp.load_grasp)")
        from ..algebra.fgm import assemble_fgm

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
        self.Kc = gm.Kc
        self.tau0 = gm.J.T @ self.fc0
        self.fgm = assemble_fgm(gm)
        self.actuation = act = gm.actuation
        self.reference = act.reference
        self.nref = gm.sizes[act.reference]
        self.rigid = act.rigid
        self.synergy = grasp.synergy
        if self.rigid:
            self._setup_rigid()
        else:
            self.network = ActuationNetwork(self.fgm, self.tau0, grasp.synergy)
        d = self.data
        d.qpos[:] = self.qpos_ref
        mujoco.mj_kinematics(m, d)
        self.R_ref = {b: d.xmat[b].reshape(3, 3).copy() for c in self.contacts for b in (c.hand_body, c.object_body)}
        self._damping_and_step()
        self.tolerance = tolerance
        self.max_time = max_time if max_time is not None else 60.0 * 2 * np.pi / self.omega_min
        self.sizes = [c.size for c in self.contacts]

    def _setup_rigid(self) -> None:
        """Rigid joints: coordinates (dsigma when it is free, then the object chain)."""
        gm = self.grasp.model
        if self.synergy is None:
            from ..model.synergy import SynergyMap

            self.synergy = SynergyMap.constant(gm.S)
        bad = [j for j in self.grasp.scene.hand_joints if self.model.jnt_type[j] not in (2, 3)]
        if bad:  # pragma: no cover - hand joints are hinges and slides (graspkit.scene.scene)
            raise SimulationError("a rigid synergy replay needs hinge or slide hand joints")
        self.sigma_free = "Ks" in gm.actuation.parameters  # a compliant synergy: dsigma moves
        self.S0 = gm.S
        self.eta0 = self.S0.T @ self.tau0
        ns, nu = gm.sizes["sigma"], self.object_dofs.size
        self.ncoord = (ns if self.sigma_free else 0) + nu

    # --- set-up ---------------------------------------------------------------------------
    def _build_model(self, grasp: Grasp) -> mujoco.MjModel:
        """The simulated model: the analysis model with MuJoCo's contacts off."""
        m = copy.deepcopy(grasp.scene.model)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        return m

    def tangent_stiffness(self) -> np.ndarray:
        """-d(generalized force)/d(coordinates) at the reference, from the model's matrices
        (eq. 14): over (q, u) on free joints, over (dsigma, u) or u on rigid ones."""
        gm = self.grasp.model
        J, G, Kc = gm.J, gm.G, gm.Kc
        fqq = -gm.Qj - J.T @ Kc @ J
        fqu = -gm.Uj + J.T @ Kc @ G.T
        fuq = G @ Kc @ J
        fuu = gm.Ug - G @ Kc @ G.T
        if not self.rigid:
            return -np.block([[fqq + self.network.joint_stiffness, fqu], [fuq, fuu]])
        if not self.sigma_free:
            return -fuu
        S = self.S0
        fss = S.T @ fqq @ S - gm.Sigma - gm.Ks
        return -np.block([[fss, S.T @ fqu], [fuq @ S, fuu]])

    def _mass(self) -> np.ndarray:
        m, d = self.model, self.data
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        M = M[np.ix_(self.dofs, self.dofs)]
        if not self.rigid:
            return M
        nq, nu = self.hand_dofs.size, self.object_dofs.size
        T = np.zeros((self.dofs.size, self.ncoord))  # d(q, u)/d(coordinates)
        if self.sigma_free:
            T[:nq, : self.S0.shape[1]] = self.S0
        T[nq:, self.ncoord - nu :] = np.eye(nu)
        return T.T @ M @ T

    def _damping_and_step(self) -> None:
        m = self.model
        M = self._mass()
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
        self._M = M
        m.opt.timestep = min(float(m.opt.timestep), 0.5 / self.omega_max)

    # --- forces -----------------------------------------------------------------------------
    def _state_forces(self, dw, dref, qfrc: np.ndarray) -> dict:
        """Add every model force at the current kinematics to ``qfrc``; returns the state
        (fc, q and u absolute; the actuation's variables as deviations)."""
        d = self.data
        fc = self._contact_forces(qfrc)
        q = d.qpos[self.hand_qpos]
        state = {"fc": fc, "q": q.copy(), "u": d.qpos[self.chain_qpos].copy()}
        if not self.rigid:
            act = self.network.solve(q - self.q_ref, dref)
            qfrc[self.hand_dofs] += self.tau0 + act["tau"]
            state.update({f"d{k}": v for k, v in act.items()})
        w = self.w0 + dw
        if self.wrench_frame == "world":
            qfrc[self.object_dofs] += w
        else:
            self._object_frame_wrench(w, qfrc)
        return state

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

    def _final_state(self, dw, dref, state: dict) -> dict:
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

    def displacement_scale(self, dw, dref) -> float:
        """|K_t^-1 f| for the generalized force f that the input adds at the reference."""
        f = np.zeros(self._M.shape[0])
        nu = self.object_dofs.size
        f[f.size - nu :] = dw
        if not self.rigid:
            f[: self.hand_dofs.size] = self.network.input_torque @ dref
        elif self.sigma_free:
            f[: self.S0.shape[1]] = self.grasp.model.Ks @ dref
        else:
            fuq = self.grasp.model.G @ self.Kc @ self.grasp.model.J
            f[f.size - nu :] += fuq @ self.S0 @ dref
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
        self._state_forces(np.zeros_like(self.w0), np.zeros(self.nref), qfrc)
        if self.rigid:
            zero = np.zeros(self.S0.shape[1])
            return float(np.max(np.abs(self._reduced(zero, np.zeros(self.nref), qfrc)[0])))
        return float(np.max(np.abs(qfrc[self.dofs])))

    # --- rigid joints: reduced coordinates ----------------------------------------------------------
    def _place(self, x: np.ndarray, dref: np.ndarray) -> np.ndarray:
        """Set qpos for the coordinates x; returns dsigma."""
        d = self.data
        ns = self.S0.shape[1]
        dsigma = x[:ns] if self.sigma_free else dref
        d.qpos[:] = self.qpos_ref
        d.qpos[self.hand_qpos] = self.q_ref + self.synergy.psi(dsigma)
        d.qpos[self.chain_qpos] = self.qpos_ref[self.chain_qpos] + x[x.size - self.object_dofs.size :]
        return dsigma

    def _reduced(self, dsigma, dref, qfrc) -> tuple[np.ndarray, dict]:
        """(generalized force on the coordinates, the actuation's deviations) for the joint-space
        forces ``qfrc`` of the contacts and the wrench."""
        f_hand = qfrc[self.hand_dofs]
        S = self.synergy.at(dsigma)
        parts, act = [], {}
        if self.sigma_free:
            deta = self.grasp.model.Ks @ (dref - dsigma)
            parts.append(S.T @ f_hand + self.eta0 + deta)
            act = {"dsigma": dsigma.copy(), "deta": deta}
        else:
            act = {"deta": -S.T @ f_hand - self.eta0}
        act["dtau"] = -f_hand - self.tau0
        parts.append(qfrc[self.object_dofs])
        return np.concatenate(parts), act

    # --- stepping: MuJoCo's integrator on free joints, graspkit's on rigid ones ----------------
    def _begin(self) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self.qpos_ref
        if self.rigid:
            self._x, self._v, self._t = np.zeros(self.ncoord), np.zeros(self.ncoord), 0.0
            self._Minv_dt = float(m.opt.timestep) * np.linalg.inv(self._M)

    def _evaluate(self, dw, dref) -> tuple[float, dict, np.ndarray, np.ndarray]:
        """(time, state, static residual, velocity) at the current state, with every model force
        in qfrc_applied."""
        m, d = self.model, self.data
        qfrc = d.qfrc_applied
        if not self.rigid:
            mujoco.mj_step1(m, d)
            qfrc[:] = 0.0
            state = self._state_forces(dw, dref, qfrc)
            return d.time, state, self._residual(qfrc), d.qvel[self.dofs]
        dsigma = self._place(self._x, dref)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        qfrc[:] = 0.0
        state = self._state_forces(dw, dref, qfrc)
        r, act = self._reduced(dsigma, dref, qfrc)
        state.update(act, residual=r)
        return self._t, state, r, self._v

    def _advance(self, r: np.ndarray, v: np.ndarray, steps: int) -> None:
        m, d = self.model, self.data
        if self.rigid:  # semi-implicit Euler on the reduced coordinates
            self._v = v + self._Minv_dt @ (r - self.C @ v)
            self._x = self._x + float(m.opt.timestep) * self._v
            self._t += float(m.opt.timestep)
            return
        d.qfrc_applied[self.dofs] -= self.C @ v
        mujoco.mj_step2(m, d)
        if d.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number:  # MuJoCo resets the state (and time)
            raise SimulationError(
                f"the replay diverged after {steps} steps (MuJoCo: bad acceleration, state reset); "
                f"time step {m.opt.timestep:.3g} s against the fastest mode's period {2 * np.pi / self.omega_max:.3g} s"
            )

    # --- running ----------------------------------------------------------------------------
    def run(
        self,
        *,
        dw=None,
        dref=None,
        progress: Callable[[str], None] | None = None,
        on_frame: Callable[[float, "SpringReplay", dict], None] | None = None,
        frame_every: float | None = None,
    ) -> Replay:
        """Apply the inputs (dw and ``dref``, the actuation's reference input) at t = 0 and
        simulate until static equilibrium.

        ``on_frame(t, replay, state)`` is called every ``frame_every`` seconds of simulated
        time (for recordings); ``progress`` receives a line about every second of wall time.
        """
        m = self.model
        dw = np.zeros_like(self.w0) if dw is None else np.asarray(dw, dtype=float)
        dref = np.zeros(self.nref) if dref is None else np.asarray(dref, dtype=float)
        self._begin()
        tol = self.tolerance * self.displacement_scale(dw, dref)
        steps, start, last_report, next_frame = 0, _time.perf_counter(), _time.perf_counter(), 0.0
        settled = False
        t, residual, velocity, ex, ev = 0.0, np.inf, np.inf, np.inf, np.inf
        state: dict = {}
        r = np.zeros(0)
        max_steps = int(np.ceil(self.max_time / m.opt.timestep)) + 1
        while t < self.max_time and steps < max_steps:
            t, state, r, v = self._evaluate(dw, dref)
            residual, velocity = float(np.max(np.abs(r))), float(np.max(np.abs(v))) if v.size else 0.0
            if not (np.isfinite(residual) and np.isfinite(velocity)):
                raise SimulationError(f"the replay diverged at t = {t:.4g} s (non-finite forces)")
            if on_frame is not None and t >= next_frame:
                on_frame(t, self, state)
                next_frame += frame_every or 0.0
            ev = velocity / self.omega_min
            if ev <= tol:
                ex = float(np.max(np.abs(scipy.linalg.lu_solve(self._Kt, r))))
                if ex <= tol and steps > 0:
                    settled = True
                    break
            self._advance(r, v, steps)
            t = self._t if self.rigid else self.data.time
            steps += 1
            now = _time.perf_counter()
            if progress is not None and now - last_report > 1.0:
                progress(f"settling: t = {t:.3g} s of at most {self.max_time:.3g} s, "
                         f"velocity x time constant {ev:.1e} (tolerance {tol:.1e})")
                last_report = now
        state = self._final_state(dw, dref, state)
        if on_frame is not None:
            on_frame(t, self, state)
        if not np.isfinite(ex) and r.size:
            ex = float(np.max(np.abs(scipy.linalg.lu_solve(self._Kt, r))))
        wall = _time.perf_counter() - start
        return Replay(self._outputs(state), Settle(settled, float(t), steps, residual, velocity, ex, ev, tol, wall))

    def _outputs(self, state: dict) -> dict:
        out = {"fc": state["fc"] - self.fc0, "u": state["u"], "q": state["q"] - self.q_ref}
        out.update({k[1:]: v for k, v in state.items() if k[0] == "d" and k[1:] not in out})
        return out
