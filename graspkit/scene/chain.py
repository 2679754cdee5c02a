"""A spec's actuation chain and its matrices: from the spec, the MJCF's couplings, or MuJoCo's forces.

The chain is the spec's ``[actuation] parts``, else (with ``stiffness.kq = "mujoco"``) the hand
as MuJoCo applies it (:func:`mujoco_chain`), else the coupling the MJCF defines
(:mod:`graspkit.scene.couplings`), else the paper's soft synergy; each part's matrices come from
the spec where it gives them, else from the MJCF. A configuration-dependent synergy (a spec's
``synergy.function``, or non-linear MJCF joint couplings) gives Sigma = d(S^T tau)/dsigma at the
reference torque tau0 = J^T fc.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ..errors import InputError, SceneError, SpecError
from ..model.actuation import SOFT_SYNERGY, actuation
from ..model.synergy import SynergyMap
from .couplings import Coupling, actuated_tendons, mjcf_coupling, position_kps
from .hand_forces import HandForces
from .scene import Scene
from .spec import GraspSpec
from .user_code import call_user_code, import_user_code

__all__ = ["actuation_of", "mujoco_chain", "mujoco_inputs", "input_gears", "acting_actuators"]


def actuation_of(spec: GraspSpec, scene: Scene, tau0: np.ndarray, sources: dict, notes: list,
               forces: HandForces | None = None) -> tuple[dict, SynergyMap | None]:
    """The actuation chain and its matrices (GraspModel keyword arguments), and the synergy map;
    ``forces`` (MuJoCo's, linearized) with ``stiffness.kq = "mujoco"``."""
    where = f"{spec.path}: "
    coupling = None
    if forces is not None:
        coupling = mujoco_chain(spec, scene, forces)  # every coupling is in MuJoCo's K already
    else:
        try:
            coupling = mjcf_coupling(scene.model, scene.hand_joints, scene.qpos_ref, where=where)
        except SceneError as exc:
            if spec.actuation.parts is None:
                raise
            notes.append(f"the MJCF's couplings are not read ({exc}); the spec states the chain")
    if spec.actuation.parts is not None:
        parts = spec.actuation.parts
        sources["actuation"] = "from the spec"
    elif forces is not None and (spec.actuation.S is not None or spec.actuation.function or spec.stiffness.ks is not None):
        parts = SOFT_SYNERGY  # the spec's synergy over MuJoCo's joint stiffness
        sources["actuation"] = "the soft synergy (the spec's synergy, the hand's stiffness from MuJoCo's forces)"
    elif forces is not None and not coupling.names:
        parts = ("compliant_joints",)
        sources["actuation"] = ("compliant joints (no actuator moves the hand: the references are the springs' "
                                "springref)")
    elif coupling is not None:
        parts = coupling.parts
        sources["actuation"] = f"from {coupling.source}"
    else:
        parts = SOFT_SYNERGY
        sources["actuation"] = "the soft synergy (default: the MJCF defines no coupling)"
    act = actuation(parts)
    if coupling is not None and coupling.parts != act.parts:
        coupling = None  # the spec chose another chain: the MJCF's matrices do not belong to it
    if coupling is not None:
        notes.extend(coupling.notes)
    nq = len(scene.hand_joints)
    joints = ", ".join(scene.hand_joint_names)
    params: dict = {"actuation": act}
    synergy = None
    if forces is not None and "Kq" not in act.parameters:
        raise SpecError(f"{spec.path}: stiffness.kq = \"mujoco\" is the joints' stiffness, but the actuation "
                        f"{act.describe()} has no compliant_joints")
    if "Kq" in act.parameters:
        params["Kq"] = _kq(spec, scene, sources, forces)
    if "S" in act.parameters:
        synergy = _synergy(spec, coupling, nq, joints, sources)
        params["S"] = synergy.matrix()
        params["Sigma"], err = synergy.sigma_term(tau0)
        if np.any(params["Sigma"]):
            notes.append(f"configuration-dependent synergy: Sigma = d(S^T tau)/dsigma at tau0 = J^T fc "
                         f"(error estimate {err:.1e})")
    if "Ks" in act.parameters:
        if spec.stiffness.ks is not None:
            params["Ks"], sources["Ks"] = spec.stiffness.ks, "from the spec"
        elif coupling is not None and coupling.Ks is not None:
            params["Ks"] = coupling.Ks
            sources["Ks"] = f"from the MJCF position-actuator kp of the synergy joints {', '.join(coupling.names)}"
        else:
            raise SpecError(
                f"{spec.path}: stiffness.ks (the synergy stiffness K_sigma) is missing; no MJCF element states it "
                "(position actuators on the synergy joints of joint equality couplings would). Give a number, a "
                "diagonal or a matrix"
            )
    if "R" in act.parameters:
        R = spec.actuation.R if spec.actuation.R is not None else (coupling.R if coupling is not None else None)
        if R is None:
            raise SpecError(f"{spec.path}: tendon.R is missing and the MJCF has no position-actuated fixed tendons over "
                            f"the hand joints ({joints}); give [tendon] R, one row of joint coefficients per tendon")
        if R.shape[1] != nq:
            raise SpecError(f"{spec.path}: tendon.R has {R.shape[1]} columns; expected one per hand joint ({nq}: {joints})")
        params["R"] = R
        sources["R"] = "from the spec" if spec.actuation.R is not None else f"from {coupling.source}"
        for key, what in (("Kt", "kt"), ("Ke", "ke")):
            value = getattr(spec.stiffness, what)
            if value is not None:
                params[key], sources[key] = value, "from the spec"
            elif coupling is not None:
                params[key] = getattr(coupling, key)
                sources[key] = ("from the MJCF tendon actuators' kp" if key == "Kt" else "from the MJCF joint stiffness")
            elif key == "Kt":
                kp = position_kps(scene.model, mujoco.mjtTrn.mjTRN_TENDON)
                raise SpecError(f"{spec.path}: stiffness.kt (the tendon series stiffness) is missing"
                                + ("" if np.any(kp) else " and the MJCF has no position actuator on a tendon"))
            else:
                params[key] = None
                sources[key] = "zero (no return springs)"
    owners = {"kq": ("Kq", "compliant_joints"), "ks": ("Ks", "compliant_synergy"), "kt": ("Kt", "adaptive_synergy"),
              "ke": ("Ke", "adaptive_synergy")}
    unused = [key for key, (name, _) in owners.items()
              if getattr(spec.stiffness, key) is not None and name not in act.parameters]
    if unused:
        raise SpecError(
            f"{spec.path}: stiffness.{', stiffness.'.join(unused)} given, but the actuation {act.describe()} has no "
            + ", ".join(sorted({owners[u][1] for u in unused}))
        )
    return params, synergy


def _synergy(spec, coupling: Coupling | None, nq: int, joints: str, sources: dict) -> SynergyMap:
    S = spec.actuation.S
    if S is not None:
        if S.shape[0] != nq:
            raise SpecError(
                f"{spec.path}: synergy.S has {S.shape[0]} rows; expected one per hand joint ({nq}: {joints})"
            )
        sources["S"] = "from the spec"
        return SynergyMap.constant(S)
    if spec.actuation.function is not None:
        synergy = _load_function(spec, nq)
        sources["S"] = (f"from the spec's synergy.function {spec.actuation.function} at the reference "
                        f"(ran code: {(spec.path.parent / spec.actuation.function.partition(':')[0]).resolve()})")
        return synergy
    if coupling is not None and coupling.synergy is not None:
        sources["S"] = f"from {coupling.source}"
        return coupling.synergy
    sources["S"] = "identity (default)"
    return SynergyMap.constant(np.eye(nq))


def _load_function(spec, nq: int) -> SynergyMap:
    file, _, name = spec.actuation.function.partition(":")
    key = f"{spec.path}: synergy.function {spec.actuation.function!r}"
    module = import_user_code(spec, file, key)
    function = getattr(module, name, None)
    if not callable(function):
        found = [n for n in dir(module) if callable(getattr(module, n)) and not n.startswith("_")]
        raise SpecError(f"{key}: {Path(module.__file__).name} has no function {name!r}; it has {', '.join(found) or 'none'}")

    def guarded(dsigma):
        return call_user_code(key, function, dsigma)

    probe, first_error = None, None
    for n in range(1, nq + 1):  # the number of synergies: the function's columns at the reference
        try:
            probe = np.asarray(guarded(np.zeros(n)), dtype=float)
        except SpecError as exc:
            if exc.__cause__ is None:
                raise  # sys.exit, os._exit, no return in time, endless recursion: not a question of #sigma
            first_error = first_error or exc
            continue
        except (TypeError, ValueError):
            probe = None
            continue
        if probe.ndim in (1, 2) and (probe.reshape(nq, -1).shape[1] if probe.size % nq == 0 else -1) == n:
            break
        probe = None
    if probe is None:
        if first_error is not None:
            raise SpecError(f"{first_error} (with dsigma = zeros(1..{nq}))") from None
        raise SpecError(f"{key}: the function must take dsigma (#sigma,) and return S, (#q, #sigma) with #q = {nq}")
    try:
        return SynergyMap(guarded, probe.reshape(nq, -1).shape[1], name=spec.actuation.function)
    except InputError as exc:
        raise SpecError(f"{key}: {exc}") from None


def mujoco_chain(spec, scene, forces: HandForces) -> Coupling:
    """The hand as MuJoCo applies it, linearized: compliant joints of stiffness K_q (the symmetric
    part of MuJoCo's K = -d tau/dq) position-controlled by the actuators that reach the hand,
    dq_r = S dx with S = K_q^-1 B (B = d tau/dx, x their ctrl, or act with activation dynamics),
    so that K_q (dq_r - dq) = B dx - K_q dq."""
    m = scene.source_model
    Kq = 0.5 * (forces.K + forces.K.T)
    acting = acting_actuators(forces)
    names = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"actuator{a}" for a in acting)
    notes = []
    idle = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"actuator{a}" for a in range(m.nu) if a not in acting]
    if idle:
        notes.append(f"actuator(s) {', '.join(idle)} do not move the hand joints: not inputs of the chain")
    if any(forces.inputs[a] == "act" for a in acting):
        with_act = [n for a, n in zip(acting, names) if forces.inputs[a] == "act"]
        notes.append(f"actuator(s) {', '.join(with_act)} have activation dynamics: their input is the activation act "
                     "(at rest a filter's act is its ctrl; an integrator's, such as intvelocity, the integrated ctrl)")
    if forces.kinks:
        notes.append(f"{', '.join(forces.kinks)} switch on or off within the differences' step at the reference: "
                     "MuJoCo's stiffness there differs by side, and K_q holds the mean of the two")
    d = scene.source_data
    at_limit = [names[i] for i, a in enumerate(acting) if m.actuator_ctrllimited[a]
                and min(abs(d.ctrl[a] - m.actuator_ctrlrange[a, 0]), abs(d.ctrl[a] - m.actuator_ctrlrange[a, 1])) <= 2 * forces.step]
    if at_limit:
        notes.append(f"actuator(s) {', '.join(at_limit)} sit at a limit of their ctrlrange, where MuJoCo clamps ctrl: "
                     "an input beyond it does nothing, the model's S column is the mean of the two sides")
    try:
        S = np.linalg.solve(Kq, forces.B[:, acting]) if acting else np.zeros((Kq.shape[0], 0))
    except np.linalg.LinAlgError:
        raise SpecError(f"{spec.path}: stiffness.kq = \"mujoco\": MuJoCo's hand stiffness is singular at the reference "
                        "(a joint direction has no stiffness but the contacts'); give stiffness.kq") from None
    source = ("MuJoCo's forces: K_q = -d tau/dq of every force it applies to the hand at rest, the actuators "
              f"{', '.join(names) if len(names) <= 6 else f'({len(names)})'} as position-controlled inputs "
              "(S = K_q^-1 d tau/dx)")
    return Coupling(("compliant_joints", "hard_synergy"), source, names, synergy=SynergyMap.constant(S), notes=tuple(notes))


def acting_actuators(forces: HandForces) -> list[int]:
    """The actuators whose input moves the hand joints (a non-zero column of B = d tau/dx)."""
    return [a for a in range(forces.B.shape[1]) if np.any(forces.B[:, a])]


def mujoco_inputs(grasp) -> list[int] | None:
    """The actuators whose inputs are the chain's reference input, in its order: where the chain
    is :func:`mujoco_chain`'s (``stiffness.kq = "mujoco"``, no synergy in the spec: dsigma are
    their ctrl, or act with activation dynamics), or an adaptive synergy read from the MJCF's
    position-actuated fixed tendons (dsigma_r are the tendon actuators' ctrl over their gear,
    :func:`input_gears`); else None."""
    spec, forces = grasp.spec, grasp.forces
    if spec is None or spec.actuation.parts is not None:
        return None
    parts = grasp.model.actuation.parts
    if parts == ("adaptive_synergy",) and spec.actuation.R is None and spec.stiffness.kt is None:
        return _tendon_actuators(grasp.scene)
    if (parts == ("hard_synergy", "compliant_synergy") and spec.stiffness.ks is None and spec.actuation.S is None
            and not spec.actuation.function):
        return _synergy_joint_actuators(grasp.scene)
    if forces is None or parts != ("compliant_joints", "hard_synergy"):
        return None
    acting = acting_actuators(forces)
    return acting if len(acting) == grasp.model.sizes["sigma"] else None


def _tendon_actuators(scene) -> list[int] | None:
    """The position actuator of each tendon of the MJCF's adaptive synergy, in R's row order;
    None unless each tendon has exactly one."""
    m = scene.model
    col = {int(j): k for k, j in enumerate(scene.hand_joints)}
    return _one_actuator_each(m, mujoco.mjtTrn.mjTRN_TENDON, [t for t, _, _ in actuated_tendons(m, col, "")])


def _one_actuator_each(m: mujoco.MjModel, trntype, targets) -> list[int] | None:
    """The one actuator of type ``trntype`` on each of ``targets`` (joint or tendon ids), or None
    where a target has none or several."""
    out = []
    for t in targets:
        on = [a for a in range(m.nu) if m.actuator_trntype[a] == trntype and m.actuator_trnid[a, 0] == t]
        if len(on) != 1:
            return None
        out.append(on[0])
    return out


def _synergy_joint_actuators(scene) -> list[int] | None:
    """The position actuator of each synergy (master) joint of the MJCF's joint couplings, in the
    synergy's order, in the source model; None unless each has exactly one."""
    coupling = mjcf_coupling(scene.model, scene.hand_joints, scene.qpos_ref)
    if coupling is None or coupling.parts != ("hard_synergy", "compliant_synergy"):
        return None
    m = scene.source_model
    joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name) for name in coupling.names]
    return _one_actuator_each(m, mujoco.mjtTrn.mjTRN_JOINT, joints)


def input_gears(m: mujoco.MjModel, actuators: list[int], grasp) -> np.ndarray:
    """ctrl per unit of the chain's input for each of :func:`mujoco_inputs`' actuators: where the
    input is a position (a tendon motor's, a synergy joint's), the actuator's gear (its force is
    kp gear^2 (ctrl / gear - length)); where it is MuJoCo's own input (``stiffness.kq =
    "mujoco"``), 1 (dsigma is the ctrl)."""
    own = grasp.model.actuation.parts == ("compliant_joints", "hard_synergy")
    return np.array([1.0 if own else float(m.actuator_gear[a, 0]) for a in actuators])


def _kq(spec, scene, sources, forces=None):
    if forces is not None:
        sources["Kq"] = (f"from MuJoCo's forces (the symmetric part of -d tau/dq at rest: actuators, springs, gravity, "
                         f"equalities, active limits, contacts between hand links; central differences, step "
                         f"{forces.step:g}, error {forces.error:.1e}, skew part {forces.asymmetry:.1e} of it)")
        K = 0.5 * (forces.K + forces.K.T)
        return K
    if spec.stiffness.kq is not None:
        sources["Kq"] = "from the spec"
        return spec.stiffness.kq
    m = scene.model
    values, how, missing = [], set(), []
    joint_kp = position_kps(m, mujoco.mjtTrn.mjTRN_JOINT)
    for j in scene.hand_joints:
        kp, spring = float(joint_kp[j]), float(m.jnt_stiffness[j])  # in parallel where a joint has both
        if kp > 0:
            how.add("position-actuator kp")
        if spring > 0:
            how.add("joint stiffness")
        if kp + spring > 0:
            values.append(kp + spring)
        else:
            missing.append(scene.model.joint(j).name or f"joint{j}")
    if missing:
        raise SpecError(
            f"{spec.path}: stiffness.kq is missing and joint(s) {', '.join(missing)} state no stiffness in the MJCF "
            "(no joint stiffness, no position actuator kp); give stiffness.kq"
        )
    sources["Kq"] = "from the MJCF " + " and ".join(sorted(how))
    return np.asarray(values)
