"""MJCF scenes: find the reference configuration, put the object on its virtual chain, and
detect the hand/object contacts there (:mod:`graspkit.scene.detection`).

:class:`Scene` owns the MuJoCo models and data of one analysis:

- ``source_model``/``source_data``: the user's MJCF as written, at the reference state (used
  for settling and for measuring the preload with ``mj_contactForce``);
- ``model``/``data``: the *analysis model*, the same MJCF with the object's joints replaced by
  the virtual chain of MODEL_CONVENTIONS.md (planar: slide x, slide y, hinge z; spatial: slides
  x, y, z then hinges x, y, z, all along world axes at the reference), with the object body
  placed at its reference pose and every chain joint at zero. u and w are then literally joint
  values and efforts of a chain MuJoCo simulates.

Contacts are detected once, at the reference, with every geom margin raised to the spec's
margin (touching geoms count); afterwards only kinematics is ever evaluated.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..errors import SceneError
from .detection import DetectedContact, detect_contacts, moved_bodies
from .mjcf import compile_mjcf, load_mjspec, mjcf_notes
from .mjcf import mj_name as _name
from .mjcf import subtree as _subtree
from .spec import GraspSpec

__all__ = ["Scene", "load_scene", "CHAIN_AXES", "placement", "analysis_model", "object_body",
           "reference_qpos"]

_OBJ = mujoco.mjtObj
CHAIN_AXES = {
    True: (("x", "slide", 0), ("y", "slide", 1), ("rz", "hinge", 2)),
    False: (("x", "slide", 0), ("y", "slide", 1), ("z", "slide", 2), ("rx", "hinge", 0), ("ry", "hinge", 1), ("rz", "hinge", 2)),
}


@dataclass
class Scene:
    """The models and data of one analysis (mutable state: the one owner of MjModel/MjData)."""

    spec: GraspSpec
    source_model: mujoco.MjModel
    source_data: mujoco.MjData
    model: mujoco.MjModel
    data: mujoco.MjData
    object_body: int
    hand_joints: tuple[int, ...]  # analysis-model joint ids, q order
    chain_joints: tuple[int, ...]  # analysis-model joint ids, u order
    qpos_ref: np.ndarray
    contacts: list[DetectedContact]
    notes: list[str] = field(default_factory=list)
    mjspec: object = field(default=None, repr=False)  # the MjSpec the analysis model compiled from

    @property
    def hand_joint_names(self) -> list[str]:
        return [_name(self.model, _OBJ.mjOBJ_JOINT, j, "joint") for j in self.hand_joints]

    @property
    def hand_dofs(self) -> np.ndarray:
        return self.model.jnt_dofadr[list(self.hand_joints)]

    @property
    def object_dofs(self) -> np.ndarray:
        return self.model.jnt_dofadr[list(self.chain_joints)]

    def body_name(self, b: int) -> str:
        return _name(self.model, _OBJ.mjOBJ_BODY, b, "body")

    def geom_name(self, g: int) -> str:
        return _name(self.model, _OBJ.mjOBJ_GEOM, g, "geom")

    def reset(self) -> None:
        """Analysis data back at the reference, kinematics evaluated."""
        self.data.qpos[:] = self.qpos_ref
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)


def load_scene(spec: GraspSpec, *, progress: Callable[[str], None] | None = None, qpos=None,
               model: mujoco.MjModel | None = None, template=None) -> Scene:
    """Compile the spec's MJCF, reach the reference, build the analysis model, detect contacts.

    ``qpos`` (the MJCF's nq values) replaces the spec's reference configuration; ``model`` reuses
    an MJCF already compiled; ``template`` (a :class:`graspkit.scene.template.SceneTemplate`)
    reuses its analysis model too, moving the object in place (batches: the scene is valid
    until the template's next one)."""
    if template is not None:  # the template's structure and source data, reused (reset)
        m = template.source_model
        obj, obj_tree, other_joints, hand = _once(template, "structure", lambda: _structure(spec, m))
        d = template.source_data
        mujoco.mj_resetData(m, d)
    else:
        m = model if model is not None else compile_mjcf(spec.mjcf)
        obj, obj_tree, other_joints, hand = _structure(spec, m)
        d = mujoco.MjData(m)
    notes: list[str] = [f"MJCF: {n}" for n in mjcf_notes(spec.mjcf)]
    if qpos is None:
        _reach_reference(spec, m, d, notes, progress)
    else:
        qpos = np.asarray(qpos, dtype=float).ravel()
        if qpos.size != m.nq:
            raise SceneError(f"{spec.path}: a configuration needs {m.nq} qpos values (the MJCF's nq); got {qpos.size}")
        if not np.all(np.isfinite(qpos)):
            bad = [int(i) for i in np.flatnonzero(~np.isfinite(qpos))]
            raise SceneError(f"{spec.path}: a configuration has non-finite qpos values at {bad[:8]}; expected finite numbers")
        if spec.reference.keyframe is not None:  # its ctrl and act
            mujoco.mj_resetDataKeyframe(m, d, _keyframe(spec, m, spec.reference.keyframe))
        d.qpos[:] = qpos
        d.qvel[:] = 0.0  # at rest
        _apply_ctrl(spec, m, d)  # the actuators push as at the reference (the preload is measured here)
        notes.append("reference: given configuration" + (" with reference.ctrl" if spec.reference.ctrl else ""))
    mujoco.mj_forward(m, d)

    if template is None:
        am, chain, mjspec = analysis_model(spec, spec.object, placement(spec, m, d, obj))
        ad = mujoco.MjData(am)
    else:
        am, ad, chain, mjspec = template.place(placement(spec, m, d, obj))
    new_other = [j for j in range(am.njnt) if j not in chain]
    if len(new_other) != len(other_joints):  # pragma: no cover - MjSpec keeps the other joints
        raise SceneError(f"{spec.mjcf}: the analysis model lost joints; please report this")
    qpos = am.qpos0.copy()
    for j_src, j_new in zip(other_joints, new_other):
        n = {0: 7, 1: 4}.get(int(m.jnt_type[j_src]), 1)
        qpos[am.jnt_qposadr[j_new] : am.jnt_qposadr[j_new] + n] = d.qpos[m.jnt_qposadr[j_src] : m.jnt_qposadr[j_src] + n]
    mapping = dict(zip(other_joints, new_other))
    hand_new = tuple(mapping[j] for j in hand)
    if spec.planar:
        _check_planar(spec, am, ad, qpos, hand_new)
    moved = _once(template, "moved", lambda: moved_bodies(am, hand_new))
    contacts = detect_contacts(spec, am, ad, qpos, obj_tree, moved, notes)
    scene = Scene(spec, m, d, am, ad, obj, hand_new, tuple(chain), qpos, contacts, notes, mjspec)
    scene.reset()
    return scene


def _once(template, key: str, compute: Callable):
    """``compute()``, kept in the template (when there is one) for its next scenes."""
    if template is None:
        return compute()
    if key not in template.derived:
        template.derived[key] = compute()
    return template.derived[key]


def _structure(spec, m) -> tuple[int, set, list[int], list[int]]:
    """The object's body, its subtree, the joints outside it and the hand's joints (q order),
    checked: the object has joints and is held by its contacts alone."""
    obj = object_body(spec, m)
    obj_tree = _subtree(m, obj)
    obj_joints = [j for j in range(m.njnt) if m.jnt_bodyid[j] == obj]
    if not obj_joints:
        raise SceneError(
            f"{spec.path}: object {spec.object!r} has no degrees of freedom (no joint on its body); "
            "give it a free joint or the virtual chain (slide x, slide y, hinge z for a planar problem)"
        )
    other_joints = [j for j in range(m.njnt) if m.jnt_bodyid[j] not in obj_tree]
    joint_names = [_name(m, _OBJ.mjOBJ_JOINT, j, "joint") for j in range(m.njnt)]
    hand = _hand_joints(spec, m, other_joints, joint_names)
    _check_object_is_free(spec, m, obj, obj_tree, obj_joints, hand)
    return obj, obj_tree, other_joints, hand


def object_body(spec, m) -> int:
    """The id of the spec's object body in ``m``; a :class:`SceneError` naming the bodies if none."""
    obj = mujoco.mj_name2id(m, _OBJ.mjOBJ_BODY, spec.object)
    if obj <= 0:
        bodies = [_name(m, _OBJ.mjOBJ_BODY, b, "body") for b in range(1, m.nbody)]
        raise SceneError(f"{spec.path}: object {spec.object!r} is not a body of {spec.mjcf.name}; the bodies are {', '.join(bodies)}")
    return obj


def _check_object_is_free(spec, m, obj, obj_tree, obj_joints, hand) -> None:
    """The model has the object held by its contacts alone: refuse a scene that also ties it to
    the world or the hand (an active equality on it, or a hand link as its parent body)."""
    moved = set()
    for j in hand:
        moved |= _subtree(m, m.jnt_bodyid[j])
    parent = int(m.body_parentid[obj])
    if parent in moved:
        raise SceneError(
            f"{spec.path}: object {spec.object!r} is a child body of hand link {_name(m, _OBJ.mjOBJ_BODY, parent, 'body')!r}, "
            "so it moves with the hand; graspkit models an object held by its contacts alone: make it a child of the "
            "world (with a free joint)")
    eq = mujoco.mjtEq
    for e in range(m.neq):
        if not m.eq_active0[e]:
            continue
        kind = int(m.eq_type[e])
        if kind in (int(eq.mjEQ_CONNECT), int(eq.mjEQ_WELD)):
            if int(m.eq_objtype[e]) == int(_OBJ.mjOBJ_SITE):
                bodies = {int(m.site_bodyid[m.eq_obj1id[e]]), int(m.site_bodyid[m.eq_obj2id[e]])}
            else:
                bodies = {int(m.eq_obj1id[e]), int(m.eq_obj2id[e])}
            tied = bodies & obj_tree
        elif kind == int(eq.mjEQ_JOINT):
            tied = {int(m.eq_obj1id[e]), int(m.eq_obj2id[e])} & set(obj_joints)
        else:
            continue
        if tied:
            name = _name(m, _OBJ.mjOBJ_EQUALITY, e, "equality")
            what = eq(kind).name[5:].lower()
            raise SceneError(
                f"{spec.path}: the active {what} equality {name!r} ties object {spec.object!r} to the world or the hand; "
                "graspkit models an object held by its contacts alone: remove it or give it active=\"false\"")


def _hand_joints(spec, m, other_joints, joint_names) -> list[int]:
    if spec.hand_joints is None:
        bad = [joint_names[j] for j in other_joints if m.jnt_type[j] in (0, 1)]
        if bad:
            raise SceneError(
                f"{spec.path}: joint(s) {', '.join(bad)} are free or ball joints outside the object; "
                "list the hand's hinge and slide joints in hand_joints"
            )
        return list(other_joints)
    valid = [joint_names[j] for j in other_joints]
    out = []
    for name in spec.hand_joints:
        j = mujoco.mj_name2id(m, _OBJ.mjOBJ_JOINT, name)
        if j < 0 or j not in other_joints:
            raise SceneError(f"{spec.path}: hand_joints: {name!r} is not a joint of the hand; the joints are {', '.join(valid)}")
        if m.jnt_type[j] in (0, 1):
            raise SceneError(f"{spec.path}: hand_joints: {name!r} is a free or ball joint; hand joints are hinges or slides")
        out.append(j)
    if len(set(out)) != len(out):
        raise SceneError(f"{spec.path}: hand_joints lists a joint twice")
    return out


def _keyframe(spec, m, name) -> int:
    k = mujoco.mj_name2id(m, _OBJ.mjOBJ_KEY, name)
    if k < 0:
        keys = [_name(m, _OBJ.mjOBJ_KEY, i, "key") for i in range(m.nkey)]
        raise SceneError(
            f"{spec.path}: reference.keyframe {name!r} does not exist in {spec.mjcf.name}; "
            + (f"the keyframes are {', '.join(keys)}" if keys else "the model has no keyframes")
        )
    return k


def reference_qpos(spec: GraspSpec, m: mujoco.MjModel, progress: Callable[[str], None] | None = None) -> np.ndarray:
    """The source model's qpos at the spec's reference (its keyframe, qpos0, or settled)."""
    d = mujoco.MjData(m)
    _reach_reference(spec, m, d, [], progress)
    return d.qpos.copy()


def _apply_ctrl(spec, m, d) -> None:
    """The reference's actuator controls (``reference.ctrl``) into ``d``."""
    actuators = [_name(m, _OBJ.mjOBJ_ACTUATOR, i, "actuator") for i in range(m.nu)]
    for name, value in spec.reference.ctrl.items():
        a = mujoco.mj_name2id(m, _OBJ.mjOBJ_ACTUATOR, name)
        if a < 0:
            raise SceneError(
                f"{spec.path}: reference.ctrl: {name!r} is not an actuator; the actuators are {', '.join(actuators) or 'none'}"
            )
        d.ctrl[a] = value


def _reach_reference(spec, m, d, notes, progress) -> None:
    ref = spec.reference
    if ref.keyframe is not None:
        mujoco.mj_resetDataKeyframe(m, d, _keyframe(spec, m, ref.keyframe))
    else:
        mujoco.mj_resetData(m, d)
    if ref.source != "settle":
        notes.append(f"reference: {ref.source}" + (f" {ref.keyframe!r}" if ref.source == "keyframe" else ""))
        return
    _apply_ctrl(spec, m, d)
    report = progress or (lambda s: print(s, file=sys.stderr))
    steps = int(np.ceil(ref.duration / m.opt.timestep))
    every = max(1, steps // 10)
    vmax = np.inf
    start = time.perf_counter()
    for i in range(steps):
        if i % 256 == 0 and time.perf_counter() - start > ref.budget:
            raise SceneError(f"{spec.path}: settling ran out of its wall-clock budget of {ref.budget:g} s at t = "
                             f"{d.time:.3g} s of reference.duration = {ref.duration:g} s (raise reference.budget, or "
                             "shorten reference.duration)")
        mujoco.mj_step(m, d)
        vmax = float(np.max(np.abs(d.qvel))) if m.nv else 0.0
        if not np.all(np.isfinite(d.qpos)):
            raise SceneError(f"{spec.path}: settling diverged at t = {d.time:.3f} s (non-finite state)")
        if d.time > 0.05 and vmax < ref.velocity_tolerance:
            break
        if i % every == 0:
            report(f"settling: t = {d.time:.2f} s of {ref.duration:g} s, max |qvel| = {vmax:.2e}")
    else:
        raise SceneError(
            f"{spec.path}: the grasp did not settle within reference.duration = {ref.duration} s "
            f"(max |qvel| = {vmax:.2e} > velocity_tolerance = {ref.velocity_tolerance:g})"
        )
    report(f"settled: t = {d.time:.3f} s, max |qvel| = {vmax:.2e}")
    notes.append(f"reference: settled in {d.time:.3f} s (max |qvel| {vmax:.1e})")


def placement(spec, m, d, obj) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Where the analysis model puts the object for the state ``d`` of the source model: its
    body's position and quaternion in its parent's frame, and the chain's axes (world axes) in
    the body's frame."""
    parent = m.body_parentid[obj]
    Rp = d.xmat[parent].reshape(3, 3)
    Ro = d.xmat[obj].reshape(3, 3)
    pos = Rp.T @ (d.xpos[obj] - d.xpos[parent])
    qinv, quat = np.zeros(4), np.zeros(4)
    mujoco.mju_negQuat(qinv, d.xquat[parent])
    mujoco.mju_mulQuat(quat, qinv, d.xquat[obj])
    return pos, quat, [Ro.T @ np.eye(3)[axis] for _, _, axis in CHAIN_AXES[spec.planar]]


def analysis_model(spec, obj_name: str, place) -> tuple[mujoco.MjModel, list[int], mujoco.MjSpec]:
    """The MJCF with the object's joints replaced by the virtual chain, the object placed at
    ``place`` (:func:`placement`), compiled."""
    pos, quat, axes = place
    s = load_mjspec(spec.mjcf)
    body = s.body(obj_name)
    for joint in list(body.joints):
        s.delete(joint)
    for key in list(s.keys):
        s.delete(key)
    body.pos = pos
    body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    body.quat = quat
    names = []
    for (label, kind, _), axis in zip(CHAIN_AXES[spec.planar], axes):
        name = f"graspkit_u{label}"
        j = body.add_joint(
            name=name,
            type=mujoco.mjtJoint.mjJNT_SLIDE if kind == "slide" else mujoco.mjtJoint.mjJNT_HINGE,
            axis=axis,
            pos=[0, 0, 0],
        )
        j.stiffness = [0.0, 0.0, 0.0] if np.ndim(j.stiffness) else 0.0
        j.damping = [0.0, 0.0, 0.0] if np.ndim(j.damping) else 0.0
        j.armature = 0.0
        j.frictionloss = 0.0
        j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        j.springref = 0.0
        j.ref = 0.0
        names.append(name)
    try:
        am = s.compile()
    except ValueError as exc:
        raise SceneError(
            f"{spec.mjcf}: replacing the object's joints by the virtual chain failed: {str(exc).strip()} "
            "(do actuators, tendons or equalities refer to the object's joints?)"
        ) from None
    return am, [mujoco.mj_name2id(am, _OBJ.mjOBJ_JOINT, n) for n in names], s


def _check_planar(spec, m, d, qpos, hand) -> None:
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    z = np.array([0.0, 0.0, 1.0])
    for j in hand:
        axis = d.xaxis[j]
        hinge = m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        ok = abs(abs(axis @ z) - 1) < 1e-9 if hinge else abs(axis @ z) < 1e-9
        if not ok:
            raise SceneError(
                f"{spec.path}: planar = true, but joint {_name(m, _OBJ.mjOBJ_JOINT, j, 'joint')!r} moves out of the XY plane "
                f"(axis {np.round(axis, 4).tolist()}); planar hinges turn about z, slides move in the plane"
            )
