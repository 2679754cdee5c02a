"""Replaying quasi-static predictions in MuJoCo: spring mode.

The analysis model (the MJCF with the object on its virtual chain) is simulated by MuJoCo,
with every force of the paper's model applied by graspkit at each step and nothing else:

- the contact springs K_c between material points and the external wrench ``w0 + dw``, with
  w0 = -G fc0 (:mod:`graspkit.sim.forces`);
- the actuation chain (:mod:`graspkit.model.actuation`), massless: on free joints (a chain
  starting with compliant joints or an adaptive synergy) its equations, below the hand's in the
  FGM, are solved at every step for the joint torque and the actuation variables given q and
  the reference input (:mod:`graspkit.sim.network`; for the soft synergy: joint springs
  ``tau = K_q (q_r - q)``, ``q_r = S sigma``, the synergy in equilibrium between ``eta =
  K_sigma (sigma_r - sigma)`` and ``eta = S^T tau``). On rigid joints (a chain starting with a
  hard synergy) the hand moves in the synergy's coordinates (:mod:`graspkit.sim.rigid`).

The actuation is pre-loaded by tau0 = J^T fc0 so that the reference is an exact static
equilibrium (:meth:`SpringReplay.reference_residual` reports the residual); its variables are
reported as deviations from the reference. Gravity, MuJoCo's contacts, actuators, joint and
tendon limits, equality constraints, friction loss and passive springs and dampers are off (the
FGM models none of them): w0 stands for every external load of the reference. Damping (modal,
critical, from the tangent stiffness of eq. 14) only shapes the path to the new equilibrium;
a run stops when the equilibrium is resolved in displacement (:func:`graspkit.sim.settle.settle`).
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import mujoco
import numpy as np

from ..algebra.fgm import assemble_fgm
from ..errors import SimulationError
from ..scene.grasp import Grasp
from .forces import SpringForces, refuse_rolling
from .modes import Modes, contact_blocks, tangent_stiffness
from .network import ActuationNetwork
from .rigid import ReducedCoordinates
from .settle import Replay, Settle, deviations, settle

__all__ = ["SimulationError", "Settle", "Replay", "SpringReplay"]


#: MuJoCo features the FGM does not model (graspkit applies its own springs and damping)
_DISABLED = ("mjDSBL_ACTUATION", "mjDSBL_LIMIT", "mjDSBL_EQUALITY", "mjDSBL_FRICTIONLOSS", "mjDSBL_SPRING",
             "mjDSBL_DAMPER")


class SpringReplay:
    """Spring-mode replay of a :class:`~graspkit.scene.grasp.Grasp` (see the module doc).

    ``tolerance`` is relative to the displacement scale of the input; ``max_time`` [s] of
    simulated time bounds a run (default: 60 periods of the slowest mode). ``reference`` names
    the actuation's reference input (``sigma_r`` for the soft synergy; ``q_r``, ``sigma``
    for other chains), of size ``nref``.
    """

    mode = "springs"

    def __init__(self, grasp: Grasp, *, tolerance: float = 1e-9, max_time: float | None = None):
        if grasp.scene is None or not grasp.material:
            raise SimulationError("spring mode needs a grasp extracted from an MJCF spec (graspkit.load_grasp)")
        refuse_rolling(grasp, "spring mode") if self.mode == "springs" else None
        self.grasp, self.notes = grasp, []
        scene, gm = grasp.scene, grasp.model
        m = self._build_model(grasp)
        self._strip(m)
        self.model, self.data = m, mujoco.MjData(m)
        self.hand_dofs, self.object_dofs = scene.hand_dofs, scene.object_dofs
        self.dofs = np.concatenate([self.hand_dofs, self.object_dofs])
        self.hand_qpos = m.jnt_qposadr[list(scene.hand_joints)]
        self.chain_qpos = m.jnt_qposadr[list(scene.chain_joints)]
        self.qpos_ref = scene.qpos_ref.copy()
        self.q_ref = self.qpos_ref[self.hand_qpos].copy()
        self.forces = SpringForces(grasp, m, self.data)
        self.contacts, self.R_ref, self.fc0 = self.forces.contacts, self.forces.R_ref, self.forces.fc0
        self.w0 = grasp.w0.copy()
        self.tau0 = gm.J.T @ self.fc0
        self.fgm = assemble_fgm(gm)
        self.reference = gm.actuation.reference
        self.nref = gm.sizes[self.reference]
        self.rigid = gm.actuation.rigid and not getattr(self, "inputs", None)  # unless MuJoCo's hand moves them
        self.reduced = ReducedCoordinates(grasp, self.tau0, m.jnt_type[list(scene.hand_joints)]) if self.rigid else None
        self.network = None if gm.actuation.rigid else ActuationNetwork(self.fgm, self.tau0, grasp.synergy)
        self._damping_and_step()
        self.tolerance = tolerance
        self.max_time = max_time if max_time is not None else 60.0 * 2 * np.pi / self.omega_min

    # --- set-up ---------------------------------------------------------------------------
    def _build_model(self, grasp: Grasp) -> mujoco.MjModel:
        """The simulated model: the analysis model with MuJoCo's contacts off."""
        m = copy.deepcopy(grasp.scene.model)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        return m

    def _strip(self, m: mujoco.MjModel) -> None:
        """Spring mode simulates the paper's model alone: MuJoCo's own forces off (the module doc)."""
        strip_mujoco_forces(m)

    def _mass(self) -> np.ndarray:
        m, d = self.model, self.data
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        M = M[np.ix_(self.dofs, self.dofs)]
        if not self.rigid:
            return M
        T = self.reduced.transform()
        return T.T @ M @ T

    def _damping_and_step(self) -> None:
        self._M = self._mass()
        self.modes = Modes(tangent_stiffness(self.grasp.model, self.network, self.reduced), self._M)
        self.omega_min, self.omega_max, self.C = self.modes.omega_min, self.modes.omega_max, self.modes.C
        self.model.opt.timestep = min(float(self.model.opt.timestep), 0.5 / self.omega_max)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def frame_period(self) -> float:
        """Recordings: simulated seconds between frames (1/20 of the slowest period)."""
        return 0.05 * 2 * np.pi / self.omega_min

    def settings(self) -> str:
        return f"mode {self.mode}, settle tolerance {self.tolerance:g} of the displacement scale, time step " \
               f"{self.timestep:g} s, slowest/fastest mode {self.omega_min:.3g}/{self.omega_max:.3g} rad/s"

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
        self.forces.wrench(self.w0 + dw, qfrc, self.object_dofs)
        return state

    def _contact_forces(self, qfrc: np.ndarray) -> np.ndarray:  # contacts mode measures MuJoCo's instead
        return self.forces.springs(qfrc)
    def _residual(self, qfrc: np.ndarray) -> np.ndarray:
        """The static generalized-force residual on the hand and chain dofs."""
        return qfrc[self.dofs]

    def displacement_scale(self, dw, dref) -> float:
        """|K_t^-1 f| for the generalized force f that the input adds at the reference."""
        nu = self.object_dofs.size
        f = (self.reduced.input_force(dref, contact_blocks(self.grasp.model)[2]) if self.rigid
             else np.concatenate([self.input_torque(dref), np.zeros(nu)]))
        f[f.size - nu :] += dw
        x = self.implied_displacement(f) if f.size else 0.0
        return x if x > 0 else 1e-12 * max(float(self.model.stat.extent), 1.0)

    def input_torque(self, dref) -> np.ndarray:  # on the hand joints at the reference
        return self.network.input_torque @ dref

    def implied_displacement(self, r: np.ndarray) -> float:
        """max |K_t^-1 r|: the displacement the generalized force ``r`` implies at the reference."""
        return self.modes.implied_displacement(r)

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
            r, _ = self.reduced.reduce(np.zeros(self.reduced.ns), np.zeros(self.nref), qfrc[self.hand_dofs],
                                       qfrc[self.object_dofs])
            return float(np.max(np.abs(r)))
        return float(np.max(np.abs(qfrc[self.dofs])))

    # --- stepping (graspkit.sim.settle.Stepper): MuJoCo's integrator on free joints, ----------
    # --- graspkit's on the reduced coordinates of rigid ones ----------------------------------
    def begin(self) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self.qpos_ref
        if self.rigid:
            self.reduced.begin(self._M, self.timestep)

    def evaluate(self, dw, dref) -> tuple[float, dict, np.ndarray, np.ndarray]:
        """(time, state (with its static residual), static residual, velocity), forces in qfrc_applied."""
        m, d = self.model, self.data
        qfrc = d.qfrc_applied
        if not self.rigid:
            mujoco.mj_step1(m, d)
            qfrc[:] = 0.0
            state = self._state_forces(dw, dref, qfrc)
            state["residual"] = r = self._residual(qfrc)  # recordings plot it (contacts mode: with MuJoCo's forces)
            return d.time, state, r, d.qvel[self.dofs]
        dsigma = self.reduced.place(d.qpos, self.qpos_ref, self.hand_qpos, self.chain_qpos, dref)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        qfrc[:] = 0.0
        state = self._state_forces(dw, dref, qfrc)
        r, act = self.reduced.reduce(dsigma, dref, qfrc[self.hand_dofs], qfrc[self.object_dofs])
        state.update(act, residual=r)
        return self.reduced.t, state, r, self.reduced.v

    def advance(self, r: np.ndarray, v: np.ndarray, steps: int) -> float:
        """One time step under the residual force ``r`` and modal damping; returns the time."""
        m, d = self.model, self.data
        if self.rigid:
            return self.reduced.advance(r, v, self.C)
        d.qfrc_applied[self.dofs] -= self.C @ v
        mujoco.mj_step2(m, d)
        if d.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number:  # MuJoCo resets the state (and time)
            raise SimulationError(
                f"the replay diverged after {steps} steps (MuJoCo: bad acceleration, state reset); "
                f"time step {m.opt.timestep:.3g} s against the fastest mode's period {2 * np.pi / self.omega_max:.3g} s"
            )
        return d.time

    def final_state(self, dw, dref, state: dict) -> dict:
        """The state a run reports (spring mode: the last one evaluated)."""
        return state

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
        simulate until static equilibrium (:func:`graspkit.sim.settle.settle`).

        ``on_frame(t, replay, state)`` is called every ``frame_every`` seconds of simulated
        time (for recordings); ``progress`` receives a line about every second of wall time.
        """
        dw = np.zeros_like(self.w0) if dw is None else np.asarray(dw, dtype=float)
        dref = np.zeros(self.nref) if dref is None else np.asarray(dref, dtype=float)
        frame = None if on_frame is None else (lambda t, state: on_frame(t, self, state))
        state, how = settle(self, dw, dref, progress=progress, on_frame=frame, frame_every=frame_every)
        return Replay(deviations(state, self.fc0, self.q_ref), how)


def strip_mujoco_forces(m: mujoco.MjModel) -> None:
    """Gravity, actuators, limits, equalities, dry friction and joint springs and dampers off;
    the Euler integrator (graspkit's modal damping is explicit)."""
    m.opt.gravity[:] = 0.0
    for bit in _DISABLED:
        m.opt.disableflags |= int(getattr(mujoco.mjtDisableBit, bit))
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    m.jnt_stiffness[:] = 0.0
    m.dof_damping[:] = 0.0
