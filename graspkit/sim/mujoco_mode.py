"""Replaying predictions with the hand as MuJoCo simulates the MJCF ("mujoco" mode).

Contacts mode's replay (:mod:`graspkit.sim.contacts`: the grasp's geom pairs as MuJoCo
contacts calibrated to K_c's normal stiffness and fc0's normal preload, sticking friction,
responses as differences to a baseline run, creep measured) with the hand as MuJoCo simulates
it in place of graspkit's model of it: gravity, actuators, joint and tendon springs and dampers,
equalities, joint and tendon limits, dry friction and the contacts between hand links or with
the world stay as the MJCF has them. Only the object is graspkit's: its own collisions are the
calibrated pairs alone, its gravity is compensated and the external wrench w0 + dw (which stands
for every load on it at the reference) is applied as in contacts mode. No preload is applied to
the hand: MuJoCo's own forces hold it at the reference (the reference residual says how well).
The settings that make the friction stick (elliptic cones, impratio, noslip iterations) are
global in MuJoCo: the hand's own contacts get them too.

The input reaches MuJoCo's hand

- as MuJoCo inputs where the chain's reference input is them (``stiffness.kq = "mujoco"``
  without a synergy: dsigma are the actuators' ctrl, or their activation act where they have
  activation dynamics; activations are held, at rest they are stationary; an adaptive synergy
  read from the MJCF's position-actuated tendons: dsigma_r are the tendon actuators' ctrl over
  their gear, the motor positions);
- else as the torque the chain's reference motion exerts on joints of its stiffness, K_q dq_r,
  with dq_r from the chain's own equations at the simulated q (a soft synergy's sigma in its
  equilibrium, :mod:`graspkit.sim.network`): MuJoCo supplies the hand's restoring force,
  graspkit the chain's push. A hand MuJoCo holds differently from K_q shows as an error.

Compared: dfc, du, dq, and dtau measured as the hand's own generalized force (everything MuJoCo
applies to the hand but the object's contacts, with graspkit's push) less J^T fc0; a chain's
internal variables (sigma, eta, q_r) where graspkit's push carries them, not for MuJoCo inputs.
The linear model has no dry friction: where MuJoCo's holds part of the hand at rest (after the
baseline's window), a note says how much, since a push below it does not move a joint.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import SimulationError
from ..scene.chain import input_gears, mujoco_inputs
from ..scene.grasp import Grasp
from ..scene.hand_forces import hand_forces
from ..scene.hand_terms import dry_friction_rows, object_contact_rows
from .contacts import STEP_FRACTION, ContactReplay
from .modes import ConstrainedModes, tangent_stiffness
from .pairs import contact_pairs_model

__all__ = ["MujocoReplay", "LIMITATIONS"]

LIMITATIONS = ("mujoco mode: the MJCF's hand as MuJoCo simulates it (gravity, actuators, springs, equalities, limits, "
               "dry friction, contacts between hand links) against the object's calibrated contact pairs; what MuJoCo "
               "does that the linear model does not (dry friction's creep, limits switching, its soft constraints' "
               "compliance) shows as error")


class _Stiffness:
    """What :func:`graspkit.sim.modes.tangent_stiffness` reads of a chain: d tau/dq."""

    def __init__(self, K: np.ndarray):
        self.joint_stiffness = K


class MujocoReplay(ContactReplay):
    """Mujoco-mode replay (see the module doc); options as :class:`ContactReplay`'s."""

    mode = "mujoco"

    def __init__(self, grasp: Grasp, **kwargs):
        act = grasp.model.actuation
        self.inputs = mujoco_inputs(grasp)
        if act.rigid and self.inputs is None:
            raise SimulationError(
                f"mujoco mode replays chains on free joints; the actuation {act.describe()} ties the joints to the "
                "synergy rigidly, which MuJoCo's hand does not (its equalities are soft), and its inputs are not MuJoCo's: "
                "model the hand as MuJoCo applies it (stiffness.kq = \"mujoco\") or validate graspkit's model in spring mode")
        if self.inputs is None and grasp.model.Kq is None:
            raise SimulationError(
                f"mujoco mode pushes MuJoCo's hand with the chain's K_q dq_r, and the actuation {act.describe()} has "
                "no joint stiffness K_q, and its inputs are not MuJoCo's (they are for stiffness.kq = \"mujoco\" "
                "without a synergy, and for an adaptive synergy read from the MJCF's tendon actuators, with no "
                "tendon.R or stiffness.kt in the spec): validate graspkit's model in contacts or spring mode")
        self._hand = grasp.forces if grasp.forces is not None else hand_forces(grasp.scene, parts=False)
        source = grasp.scene.source_data
        self.ctrl0, self.act0 = np.array(source.ctrl), np.array(source.act)
        super().__init__(grasp, **kwargs)
        m = self.model
        self._ctrl_in, self._act_in = [], []  # (position in dsigma, ctrl or act address, ctrl per unit input)
        for k, (a, gear) in enumerate(zip(self.inputs or (), input_gears(m, self.inputs or [], grasp))):
            if m.actuator_actnum[a] > 0:
                self._act_in.append((k, int(m.actuator_actadr[a] + m.actuator_actnum[a] - 1), gear))
            else:
                self._ctrl_in.append((k, int(a), gear))
        self._Kq = None if self.inputs is not None else np.asarray(grasp.model.Kq, float)
        self._push_q = None if self._Kq is None else self.network.joint_stiffness + self._Kq  # d(K_q dq_r)/dq
        #: the variables MuJoCo's run measures: a chain's own only where graspkit's push carries them
        self.compared = ("fc", "u", "q", "tau") if self.inputs is not None else None
        self.notes.insert(0, LIMITATIONS)
        how = ("the input as the actuators' " + ("ctrl" if not self._act_in else "ctrl and activations")
               if self.inputs is not None else "the input as the chain's push K_q dq_r on MuJoCo's hand")
        self.notes.insert(1, how)

    def input_torque(self, dref) -> np.ndarray:
        """MuJoCo's: the actuators' d tau / d ctrl (B of its hand forces) times the ctrl the input gives."""
        if self.inputs is None:
            return super().input_torque(dref)
        ctrl = np.zeros(self._hand.B.shape[1])
        for k, a, gear in self._ctrl_in + self._act_in:
            ctrl[self.inputs[k]] += gear * dref[k]
        return self._hand.B @ ctrl

    # --- the model: MuJoCo's hand kept, the object graspkit's ----------------------------------------
    def _build_model(self, grasp: Grasp) -> mujoco.MjModel:
        m, self._pairs, notes = contact_pairs_model(grasp, impedance=self.impedance, friction=self.friction,
                                                    noslip=self.noslip, keep_hand=True)
        self.notes.extend(notes)
        return m

    def _strip(self, m: mujoco.MjModel) -> None:
        """Nothing of MuJoCo's hand is switched off (the object's gravity is compensated in the pairs model)."""

    def _damping_and_step(self) -> None:
        """Modes of MuJoCo's hand stiffness (K of :mod:`graspkit.scene.hand_forces`, with the chain's
        push's share where graspkit applies one) with sticking contacts."""
        self._M = self._mass()
        dtau = -0.5 * (self._hand.K + self._hand.K.T)  # d tau / dq of MuJoCo's hand
        if self.inputs is None:  # and of the chain's push, K_q dq_r(q)
            dtau = dtau + self.network.joint_stiffness + np.asarray(self.grasp.model.Kq, float)
        Kn, A = self._sticking
        full = tangent_stiffness(self.grasp.model, _Stiffness(dtau), Kc=Kn)
        self.modes = ConstrainedModes(full, self._M, A)
        self.omega_min, self.omega_max, self.C = self.modes.omega_min, self.modes.omega_max, self.modes.C
        self.model.opt.timestep = STEP_FRACTION / self.omega_max

    # --- forces: MuJoCo's on the hand, the input as MuJoCo inputs or graspkit's push -----------------
    def _state_forces(self, dw, dref, qfrc: np.ndarray) -> dict:
        d = self.data
        fc = self._contact_forces(qfrc)
        q = d.qpos[self.hand_qpos]
        state = {"fc": fc, "q": q.copy(), "u": d.qpos[self.chain_qpos].copy()}
        self._set_inputs(dref)
        if self.inputs is None:
            dq = q - self.q_ref
            if self._stepping and not self._watched and self.network.synergy is None:  # a linear chain: one product
                qfrc[self.hand_dofs] += self._push_q @ dq + self.network.input_torque @ dref
            else:
                act = self.network.solve(dq, dref)
                qfrc[self.hand_dofs] += act["tau"] + self._Kq @ dq  # K_q dq_r: the chain's push
                state.update({f"d{k}": v for k, v in act.items() if k != "tau"})
        self.forces.wrench(self.w0 + dw, qfrc, self.object_dofs)
        return state

    def _set_inputs(self, dref) -> None:
        """The MuJoCo inputs of the run: the reference's ctrl and act, plus dref where they are the input."""
        d = self.data
        d.ctrl[:] = self.ctrl0
        d.act[:] = self.act0  # held: stationary at rest
        for k, a, gear in self._ctrl_in:
            d.ctrl[a] += gear * dref[k]
        for k, a, gear in self._act_in:
            d.act[a] += gear * dref[k]

    def _residual(self, qfrc: np.ndarray) -> np.ndarray:
        d = self.data
        mujoco.mj_fwdActuation(self.model, d)  # the actuators' force at this step's inputs (MuJoCo's comes later)
        total = qfrc + d.qfrc_constraint + d.qfrc_actuator + d.qfrc_passive - d.qfrc_bias
        return total[self.dofs]

    def final_state(self, dw, dref, state: dict) -> dict:
        """Contacts mode's final state, with dtau: the hand's own generalized force less J^T fc0.
        The inputs are set first: MuJoCo's contact forces there depend on them (a restored track
        state holds qfrc_applied, not ctrl)."""
        self._set_inputs(dref)
        state = super().final_state(dw, dref, state)
        d = self.data
        qfrc = np.zeros(self.model.nv)
        self._state_forces(dw, dref, qfrc)
        own = qfrc + d.qfrc_actuator + d.qfrc_passive - d.qfrc_bias + d.qfrc_constraint - self._object_force()
        state["dtau"] = own[self.hand_dofs] - self.tau0
        return state

    def _object_force(self) -> np.ndarray:
        """The generalized force of the object's contacts (their constraint rows' J^T f)."""
        m, d = self.model, self.data
        f = np.where(object_contact_rows(m, d, self._object_bodies), d.efc_force, 0.0)
        out = np.zeros(m.nv)
        if f.size:
            mujoco.mj_mulJacTVec(m, d, out, f)
        return out

    def _baseline_at(self, step: float, progress):
        first = not self._baselines
        base = super()._baseline_at(step, progress)
        if first:  # the data holds the baseline's last state: what dry friction carries there
            note = self._dry_friction_note()
            if note:
                self.notes.append(note)
        return base

    def _dry_friction_note(self) -> str | None:
        """How much of the hand's rest MuJoCo's dry friction (frictionloss) holds: the linear
        model has none, so an input that pushes a joint by less does not move it in MuJoCo."""
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)
        rows = dry_friction_rows(d)
        if not np.any(rows):
            return None
        f = np.where(rows, d.efc_force, 0.0)
        held = np.zeros(m.nv)
        mujoco.mj_mulJacTVec(m, d, held, f)
        held = np.abs(held[self.hand_dofs])
        k = int(np.argmax(held))
        if held[k] == 0.0:
            return None
        dof = int(self.hand_dofs[k])
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[dof])) or f"dof {dof}"
        return (f"MuJoCo's dry friction holds the hand at rest with up to {held[k]:.2g} N m (joint {name}, frictionloss "
                f"{m.dof_frictionloss[dof]:g}; {int(np.sum(held > 0.5 * m.dof_frictionloss[self.hand_dofs]))} joint(s) "
                "above half their bound): the linear model has no dry friction, so an input that pushes a joint by less "
                "than its frictionloss does not move it here, and such errors are dry friction's")

    def settings(self) -> str:
        return super().settings().replace("mode contacts", "mode mujoco (the MJCF's hand)", 1)

