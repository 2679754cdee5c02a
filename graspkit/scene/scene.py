"""MJCF scenes: compile, find the reference configuration, put the object on its virtual chain,
and detect the hand/object contacts there.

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

import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from ..errors import SceneError
from .spec import GraspSpec

__all__ = ["DetectedContact", "Scene", "load_scene", "pair_wrench", "normal_stiffness", "CHAIN_AXES"]

_OBJ = mujoco.mjtObj
CHAIN_AXES = {
    True: (("x", "slide", 0), ("y", "slide", 1), ("rz", "hinge", 2)),
    False: (("x", "slide", 0), ("y", "slide", 1), ("z", "slide", 2), ("rx", "hinge", 0), ("ry", "hinge", 1), ("rz", "hinge", 2)),
}


@dataclass(frozen=True)
class DetectedContact:
    """A hand/object contact at the reference (analysis-model ids, world coordinates)."""

    hand_body: int
    object_body: int
    hand_geom: int
    object_geom: int
    point: np.ndarray
    normal: np.ndarray  # into the object
    tangent: np.ndarray
    distance: float
    solref: np.ndarray
    diag_a: float = float("nan")  # efc_diagA of the normal row in the detection pass
    impedance: float = float("nan")  # the constraint impedance d there (efc_KBIP)


def _name(m, kind, i, fallback: str) -> str:
    return mujoco.mj_id2name(m, kind, i) or f"{fallback}{i}"


def normal_stiffness(m: mujoco.MjModel, d: mujoco.MjData, c: "DetectedContact") -> tuple[float, str]:
    """MuJoCo's incremental normal stiffness of contact ``c`` [N/m]: with solref = (-K, -B) it
    pushes with K depth / ((1 - d) A) at rest (A the normal row's efc_diagA, d its impedance), so
    the stiffness is K / ((1 - d) A). A and d come from the model's own contact of the same geom
    pair in ``d`` (the reference state), else from the detection pass. Returns (k, where from)."""
    K = -float(c.solref[0])
    for k in range(d.ncon):
        con = d.contact[k]
        if {int(con.geom1), int(con.geom2)} == {c.hand_geom, c.object_geom} and con.efc_address >= 0:
            A, imp = float(d.efc_diagA[con.efc_address]), float(d.efc_KBIP[con.efc_address, 2])
            return K / ((1.0 - imp) * A), "reference contact"
    if np.isfinite(c.diag_a) and np.isfinite(c.impedance):
        return K / ((1.0 - c.impedance) * c.diag_a), "detection pass"
    return K, "solref alone"


def pair_wrench(m: mujoco.MjModel, d: mujoco.MjData, hand_geom: int, object_geom: int, point) -> tuple[np.ndarray, np.ndarray]:
    """(F, M): the world force on the object from every MuJoCo contact between the two geoms,
    and its moment about ``point`` (``mj_contactForce``; frame^T f acts on geom2)."""
    F, M, f6 = np.zeros(3), np.zeros(3), np.zeros(6)
    for k in range(d.ncon):
        con = d.contact[k]
        if {int(con.geom1), int(con.geom2)} != {hand_geom, object_geom} or con.efc_address < 0:
            continue
        mujoco.mj_contactForce(m, d, k, f6)
        axes = np.array(con.frame).reshape(3, 3)
        sign = 1.0 if con.geom2 == object_geom else -1.0
        Fk = sign * axes.T @ f6[:3]
        F += Fk
        M += sign * axes.T @ f6[3:] + np.cross(np.array(con.pos) - point, Fk)
    return F, M


PKG = re.compile(r"pkg://([A-Za-z_][A-Za-z0-9_]*)/")


def _package_root(name: str, path: Path) -> str:
    import importlib.util

    found = importlib.util.find_spec(name)
    if found is None or not found.submodule_search_locations:
        raise SceneError(
            f"{path}: the scene uses files of the Python package {name!r}, which is not installed "
            f"(pip install {name.replace('_', '-')}, or graspkit's extra for it)"
        )
    return str(Path(list(found.submodule_search_locations)[0]))


def mjcf_text(path: Path) -> str | None:
    """The MJCF with ``pkg://NAME/...`` paths expanded to the installed package's files, or None
    when it uses none. ``pkg://`` makes a scene that includes a package's assets portable."""
    text = path.read_text()
    if "pkg://" not in text:
        return None
    return PKG.sub(lambda mo: _package_root(mo.group(1), path) + "/", text)


def load_mjspec(path: Path) -> mujoco.MjSpec:
    """An MjSpec of the MJCF at ``path`` (``pkg://`` paths expanded)."""
    text = mjcf_text(path)
    if text is None:
        return mujoco.MjSpec.from_file(str(path))
    spec = mujoco.MjSpec.from_string(text)
    spec.modelfiledir = str(path.parent)
    return spec


def compile_mjcf(path: Path) -> mujoco.MjModel:
    if not path.is_file():
        raise SceneError(f"{path}: no such MJCF file")
    try:
        text = mjcf_text(path)
        if text is None:
            return mujoco.MjModel.from_xml_path(str(path))
        return load_mjspec(path).compile()
    except ValueError as exc:
        raise SceneError(f"{path}: MuJoCo could not compile it: {str(exc).strip()}") from None


def _subtree(m, root: int) -> set[int]:
    out = {root}
    for b in range(root + 1, m.nbody):
        if m.body_parentid[b] in out:
            out.add(b)
    return out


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
               model: mujoco.MjModel | None = None) -> Scene:
    """Compile the spec's MJCF, reach the reference, build the analysis model, detect contacts.

    ``qpos`` (the MJCF's nq values) replaces the spec's reference configuration; ``model`` reuses
    an MJCF already compiled (batches)."""
    m = model if model is not None else compile_mjcf(spec.mjcf)
    bodies = [_name(m, _OBJ.mjOBJ_BODY, b, "body") for b in range(1, m.nbody)]
    obj = mujoco.mj_name2id(m, _OBJ.mjOBJ_BODY, spec.object)
    if obj <= 0:
        raise SceneError(f"{spec.path}: object {spec.object!r} is not a body of {spec.mjcf.name}; the bodies are {', '.join(bodies)}")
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

    d = mujoco.MjData(m)
    notes: list[str] = []
    if qpos is None:
        _reach_reference(spec, m, d, notes, progress)
    else:
        qpos = np.asarray(qpos, dtype=float).ravel()
        if qpos.size != m.nq or not np.all(np.isfinite(qpos)):
            raise SceneError(f"{spec.path}: a configuration needs {m.nq} finite qpos values (the MJCF's nq); got {qpos.size}")
        d.qpos[:] = qpos
        notes.append("reference: given configuration")
    mujoco.mj_forward(m, d)

    am, chain, mjspec = _analysis_model(spec, m, d, obj)
    ad = mujoco.MjData(am)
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
    contacts = _detect(spec, am, ad, qpos, obj, obj_tree, hand_new, notes)
    scene = Scene(spec, m, d, am, ad, obj, hand_new, tuple(chain), qpos, contacts, notes, mjspec)
    scene.reset()
    return scene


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


def _reach_reference(spec, m, d, notes, progress) -> None:
    ref = spec.reference
    if ref.keyframe is not None:
        mujoco.mj_resetDataKeyframe(m, d, _keyframe(spec, m, ref.keyframe))
    else:
        mujoco.mj_resetData(m, d)
    if ref.source != "settle":
        notes.append(f"reference: {ref.source}" + (f" {ref.keyframe!r}" if ref.source == "keyframe" else ""))
        return
    actuators = [_name(m, _OBJ.mjOBJ_ACTUATOR, i, "actuator") for i in range(m.nu)]
    for name, value in ref.ctrl.items():
        a = mujoco.mj_name2id(m, _OBJ.mjOBJ_ACTUATOR, name)
        if a < 0:
            raise SceneError(
                f"{spec.path}: reference.ctrl: {name!r} is not an actuator; the actuators are {', '.join(actuators) or 'none'}"
            )
        d.ctrl[a] = value
    report = progress or (lambda s: print(s, file=sys.stderr))
    steps = int(np.ceil(ref.duration / m.opt.timestep))
    every = max(1, steps // 10)
    vmax = np.inf
    for i in range(steps):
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


def _analysis_model(spec, m, d, obj) -> tuple[mujoco.MjModel, list[int], mujoco.MjSpec]:
    s = load_mjspec(spec.mjcf)
    body = s.body(spec.object)
    for joint in list(body.joints):
        s.delete(joint)
    for key in list(s.keys):
        s.delete(key)
    parent = m.body_parentid[obj]
    Rp = d.xmat[parent].reshape(3, 3)
    Ro = d.xmat[obj].reshape(3, 3)
    body.pos = Rp.T @ (d.xpos[obj] - d.xpos[parent])
    qinv = np.zeros(4)
    mujoco.mju_negQuat(qinv, d.xquat[parent])
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, qinv, d.xquat[obj])
    body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    body.quat = quat
    names = []
    for label, kind, axis in CHAIN_AXES[spec.planar]:
        name = f"graspkit_u{label}"
        j = body.add_joint(
            name=name,
            type=mujoco.mjtJoint.mjJNT_SLIDE if kind == "slide" else mujoco.mjtJoint.mjJNT_HINGE,
            axis=Ro.T @ np.eye(3)[axis],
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


def _detect(spec, m, d, qpos, obj, obj_tree, hand, notes) -> list[DetectedContact]:
    moved = set()
    for j in hand:
        moved |= _subtree(m, m.jnt_bodyid[j])
    margin = m.geom_margin.copy()
    m.geom_margin[:] = np.maximum(margin, spec.contacts.margin)
    try:
        d.qpos[:] = qpos
        mujoco.mj_fwdPosition(m, d)
        found, hand_hand, environment = [], 0, 0
        for c in d.contact[: d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 < 0 or g2 < 0:
                continue
            b1, b2 = m.geom_bodyid[g1], m.geom_bodyid[g2]
            in1, in2 = b1 in obj_tree, b2 in obj_tree
            if in1 == in2:
                hand_hand += int(b1 in moved and b2 in moved)
                continue
            hand_geom, object_geom, sign = (g2, g1, -1.0) if in1 else (g1, g2, 1.0)
            if m.geom_bodyid[hand_geom] not in moved:
                environment += 1
                continue
            frame = np.array(c.frame).reshape(3, 3)
            adr = int(c.efc_address)
            found.append(
                DetectedContact(
                    int(m.geom_bodyid[hand_geom]), int(m.geom_bodyid[object_geom]), hand_geom, object_geom,
                    np.array(c.pos), sign * frame[0], sign * frame[1], float(c.dist), np.array(c.solref),
                    float(d.efc_diagA[adr]) if adr >= 0 else float("nan"),
                    float(d.efc_KBIP[adr, 2]) if adr >= 0 else float("nan"),
                )
            )
        if hand_hand:
            notes.append(f"contacts: {hand_hand} contact(s) between hand links excluded (the model has hand/object contacts only)")
        if environment:
            notes.append(f"contacts: {environment} contact(s) between the object and the environment excluded")
        if not found:
            raise SceneError(_no_contact_message(spec, m, d, obj_tree, moved))
    finally:
        m.geom_margin[:] = margin
    return _order(spec, m, found)


def _no_contact_message(spec, m, d, obj_tree, moved) -> str:
    best = (np.inf, None, None)
    fromto = np.zeros(6)
    hand_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in moved]
    object_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in obj_tree]
    for g1 in hand_geoms:
        for g2 in object_geoms:
            dist = mujoco.mj_geomDistance(m, d, g1, g2, 1e6, fromto)
            if dist < best[0]:
                best = (dist, g1, g2)
    where = (
        f"the closest hand/object pair is {_name(m, _OBJ.mjOBJ_GEOM, best[1], 'geom')!r} / "
        f"{_name(m, _OBJ.mjOBJ_GEOM, best[2], 'geom')!r} at distance {best[0]:.4g}"
        if best[1] is not None
        else "the hand or the object has no geoms"
    )
    return (
        f"{spec.path}: no hand/object contact at the reference (margin {spec.contacts.margin:g}); {where}. "
        "Close the hand (another keyframe, or reference.source = 'settle') or raise contacts.margin"
    )


def _order(spec, m, found: list[DetectedContact]) -> list[DetectedContact]:
    order = spec.contacts.order
    if order is None:
        return found
    labels = [
        (_name(m, _OBJ.mjOBJ_BODY, c.hand_body, "body"), _name(m, _OBJ.mjOBJ_GEOM, c.hand_geom, "geom")) for c in found
    ]
    rank = []
    for names in labels:
        hits = [i for i, key in enumerate(order) if key in names]
        if not hits:
            raise SceneError(
                f"{spec.path}: contacts.order does not name the contact of hand body {names[0]!r} (geom {names[1]!r}); "
                f"the contacts are on {', '.join(n[0] for n in labels)}"
            )
        rank.append(hits[0])
    unused = [key for i, key in enumerate(order) if i not in rank]
    if unused:
        raise SceneError(
            f"{spec.path}: contacts.order names {', '.join(map(repr, unused))}, which touch no object; "
            f"the contacts are on hand bodies {', '.join(n[0] for n in labels)}"
        )
    return [found[i] for i in sorted(range(len(found)), key=lambda i: (rank[i], i))]
