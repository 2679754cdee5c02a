"""From a grasp spec to a grasp model: the MuJoCo pipeline in one call.

:func:`load_grasp` reads the spec, builds the :class:`~graspkit.scene.scene.Scene`, turns the
detected contacts into material points with frames and contact models, sets the preload
(given, zero, or measured with ``mj_contactForce`` and rotated into graspkit's frames), extracts
G, J, Q_j, U_j, U_g, and assembles a :class:`~graspkit.model.grasp_model.GraspModel` whose stiffnesses
come from the spec or, where it is silent, from the MJCF (each source reported).

The actuation chain is the spec's ``[actuation] parts``, else the coupling the MJCF defines
(:mod:`graspkit.scene.couplings`), else the paper's soft synergy; each part's matrices come from the
spec where it gives them, else from the MJCF. A configuration-dependent synergy (a spec's
``synergy.function``, or non-linear MJCF joint couplings) gives Sigma = d(S^T tau)/dsigma at
the reference torque tau0 = J^T fc.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from .._threads import one_blas_thread
from ..errors import InputError, SceneError, SpecError
from ..model.actuation import SOFT_SYNERGY, actuation
from ..model.friction import FrictionCones, boundary_notes
from ..model.grasp_model import GraspModel
from ..model.synergy import SynergyMap
from .contact_models import ContactInfo, contact_frames
from .couplings import Coupling, mjcf_coupling, position_kps
from .detection import normal_stiffnesses, pair_wrenches
from .extraction import (
    Extraction,
    Kinematics,
    MaterialContact,
    extract,
    material_contacts,
)
from .rolling import rolling_contacts, sticking_stiffness
from .scene import Scene, load_scene
from .spec import GraspSpec, load_spec
from .user_code import call_user_code, import_user_code

__all__ = ["Grasp", "load_grasp"]


@dataclass(frozen=True)
class Grasp:
    """A grasp extracted from an MJCF scene: the model and what it was made of."""

    spec: GraspSpec
    model: GraspModel
    contacts: tuple[ContactInfo, ...]
    joints: tuple[str, ...]
    extraction: Extraction
    fc: np.ndarray
    w0: np.ndarray
    sources: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    scene: Scene | None = field(default=None, repr=False, compare=False)
    material: tuple[MaterialContact, ...] = field(default=(), repr=False, compare=False)
    #: the synergy map psi(sigma) of a hard synergy (constant S unless configuration-dependent)
    synergy: SynergyMap | None = field(default=None, repr=False, compare=False)

    @property
    def reference_qpos(self) -> np.ndarray:
        """The MJCF's qpos (its own nq, as written) at the reference configuration: a copy."""
        return np.array(self.scene.source_data.qpos, dtype=float) if self.scene is not None else np.zeros(0)

    @property
    def inputs(self) -> tuple[str, str]:
        """The spec's input choice for this grasp's actuation chain."""
        return self.spec.inputs.resolve(self.model.actuation)

    def friction_cones(self) -> FrictionCones:
        """The contacts' friction cones (:mod:`graspkit.model.friction`), in fc order."""
        return _cones(self.contacts, self.material)

    def matrices(self) -> dict[str, np.ndarray]:
        return {n: np.asarray(v) for n, v in self.model.parameters().items()}

    def report_lines(self) -> list[str]:
        lines = [f"scene: {self.spec.mjcf} (object {self.spec.object!r}, {'planar' if self.spec.planar else 'spatial'})"]
        lines.append(f"joints (q order): {', '.join(self.joints)}")
        lines.append("contacts (fc order):")
        for c in self.contacts:
            lines.append(
                f"  {c.index}: {c.hand_body} -> {c.object_body} at {np.round(c.point, 4).tolist()}, "
                f"normal {np.round(c.normal, 4).tolist()}, {c.model}, preload {np.round(c.preload, 4).tolist()}"
            )
        lines.append("stiffness: " + "; ".join(f"{k} {v}" for k, v in self.sources.items() if k != "actuation"))
        if "actuation" in self.sources:
            lines.append(f"actuation chain {self.sources['actuation']}")
        err = self.extraction.error
        if self.extraction.method == "analytic":
            lines.append("derivative terms: analytic (second derivatives of the kinematic tree), rounding bound "
                         + ", ".join(f"{k} {v:.1e}" for k, v in err.items()))
        elif err["Qj"] is not None:
            lines.append(
                "derivative terms: central differences, step halving error estimate "
                + ", ".join(f"{k} {v:.1e}" for k, v in err.items())
            )
        lines.extend(f"note: {n}" for n in self.notes)
        return lines

    def extra(self, *, matrices: bool = False) -> dict:
        """What the analysis JSON adds for a spec: contacts, joints, sources and certificates."""
        doc = {
            "spec": str(self.spec.path),
            "mjcf": str(self.spec.mjcf),
            "planar": self.spec.planar,
            "contacts": [c.to_dict() for c in self.contacts],
            "joints": list(self.joints),
            "reference_wrench": self.w0.tolist(),
            "stiffness_sources": {k: v for k, v in self.sources.items() if k != "actuation"},
            "actuation_source": self.sources.get("actuation"),
            "conventions": {"jacobian": self.spec.conventions.jacobian, "wrench": self.spec.conventions.wrench,
                            "contact": self.spec.conventions.contact},
            "extraction": self.extraction.certificate(),
            "notes": list(self.notes),
            "report_lines": self.report_lines(),
        }
        if matrices:
            doc["matrices"] = {k: v.tolist() for k, v in self.matrices().items()}
        return doc


def load_grasp(spec: GraspSpec | str | Path, *, progress: Callable[[str], None] | None = None, qpos=None,
               model=None, template=None) -> Grasp:
    """Extract the grasp model that ``spec`` (a :class:`GraspSpec` or a TOML path) describes.

    ``qpos``, ``model`` and ``template`` as in :func:`graspkit.scene.scene.load_scene`."""
    spec = spec if isinstance(spec, GraspSpec) else load_spec(spec)
    with one_blas_thread():
        return _load(spec, progress, qpos, model, template)


def _load(spec: GraspSpec, progress, qpos, model, template=None) -> Grasp:
    scene = load_scene(spec, progress=progress, qpos=qpos, model=model, template=template)
    m, d = scene.model, scene.data
    notes = list(scene.notes)
    models = _contact_models(spec, scene)
    frames = list(contact_frames([c.normal for c in scene.contacts], [c.tangent for c in scene.contacts],
                                 frames=spec.contacts.frames, planar=spec.planar))
    material = material_contacts(m, d, scene.contacts, frames, models)
    sizes = [mc.size for mc in material]
    fc_blocks = _preload(spec, scene, frames, material, notes)
    fc = np.concatenate(fc_blocks)
    shared = template is not None and m is template.model  # moved in place: reuse its work data
    kin = Kinematics(m, scene.qpos_ref, scene.hand_dofs, scene.object_dofs,
                     **({"data": template.work, "tree": template.tree} if shared else {}))
    rolling = rolling_contacts(spec, scene, kin, material)
    ex = extract(
        kin, material, fc,
        step=spec.extraction.step, error_estimate=spec.extraction.error_estimate, method=spec.extraction.method,
        point=spec.conventions.jacobian, wrench=spec.conventions.wrench, rolling=rolling,
    )
    sources: dict[str, str] = {}
    Kc = _kc(spec, scene, material, sources, notes)
    if rolling is not None:
        Kc = sticking_stiffness(spec, scene, material, Kc, sources, notes, ex.J, ex.G)
    params, synergy = _actuation(spec, scene, ex.J.T @ fc, sources, notes)
    try:
        model = GraspModel(G=ex.G, J=ex.J, Qj=ex.Qj, Uj=ex.Uj, Ug=ex.Ug, Qg=ex.Qg, Kc=Kc, contact_sizes=sizes, **params)
    except InputError as exc:
        raise SpecError(f"{spec.path}: {exc}") from None
    w0 = -ex.G @ fc
    if np.max(np.abs(w0)) > 1e-9 * max(1.0, float(np.max(np.abs(fc)))):
        notes.append(f"the preload is not self-balanced: reference external wrench w0 = -G fc = {np.round(w0, 6).tolist()}")
    infos = tuple(
        ContactInfo(
            index=i,
            hand_body=scene.body_name(c.hand_body),
            object_body=scene.body_name(c.object_body),
            hand_geom=scene.geom_name(c.hand_geom),
            object_geom=scene.geom_name(c.object_geom),
            point=tuple(np.asarray(c.point, float).tolist()),
            normal=tuple(np.asarray(c.normal, float).tolist()),
            frame=tuple(map(tuple, np.asarray(frame, float).T.tolist())),
            model=name,
            preload=tuple(np.asarray(f, float).tolist()),
            distance=c.distance,
            friction=_friction(spec, m, c),
        )
        for i, (c, frame, name, f) in enumerate(zip(scene.contacts, frames, models, fc_blocks))
    )
    notes += boundary_notes(_cones(infos, material), fc, [f"contact {c.index} ({c.hand_body}/{c.hand_geom})" for c in infos])
    return Grasp(spec, model, infos, tuple(scene.hand_joint_names), ex, fc, w0, sources, tuple(notes), scene,
                 tuple(material), synergy)


def _cones(contacts, material) -> FrictionCones:
    normals = [np.asarray(c.frame) @ np.asarray(c.normal) for c in contacts]  # frame rows: axes
    return FrictionCones(tuple(mc.B for mc in material), np.array(normals), np.array([c.friction[0] for c in contacts]),
                         np.array([c.friction[1] for c in contacts]), np.array([c.model == "complete" for c in contacts]))


def _friction(spec: GraspSpec, m, c) -> tuple[float, float]:
    """(sliding, torsional) friction of a detected contact: the spec's, else the larger of the two
    geoms' (MuJoCo's default mixing)."""
    mjcf = np.maximum(m.geom_friction[c.hand_geom], m.geom_friction[c.object_geom])
    given = spec.contacts.friction
    if given is None:
        return float(mjcf[0]), float(mjcf[1])
    return given[0], given[1] if given[1] is not None else float(mjcf[1])


def _actuation(spec: GraspSpec, scene: Scene, tau0: np.ndarray, sources: dict, notes: list) -> tuple[dict, SynergyMap | None]:
    """The actuation chain and its matrices (GraspModel keyword arguments), and the synergy map."""
    where = f"{spec.path}: "
    try:
        coupling = mjcf_coupling(scene.model, scene.hand_joints, scene.qpos_ref, where=where)
    except SceneError as exc:
        if spec.actuation.parts is None:
            raise
        coupling = None
        notes.append(f"the MJCF's couplings are not read ({exc}); the spec states the chain")
    if spec.actuation.parts is not None:
        parts = spec.actuation.parts
        sources["actuation"] = "from the spec"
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
    if "Kq" in act.parameters:
        params["Kq"] = _kq(spec, scene, sources)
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


def _contact_models(spec: GraspSpec, scene: Scene) -> list[str]:
    names = {}
    for c in scene.contacts:
        names.setdefault(scene.body_name(c.hand_body), None)
        names.setdefault(scene.geom_name(c.hand_geom), None)
    for key in spec.contacts.models:
        if key not in names:
            raise SpecError(
                f"{spec.path}: contacts.models names {key!r}, which is not a hand body or geom in contact; "
                f"valid names: {', '.join(names)}"
            )
    out = []
    for c in scene.contacts:
        geom, body = scene.geom_name(c.hand_geom), scene.body_name(c.hand_body)
        out.append(spec.contacts.models.get(geom, spec.contacts.models.get(body, spec.contacts.model)))
    return out


def _preload(spec, scene, frames, material, notes) -> list[np.ndarray]:
    sizes = [mc.size for mc in material]
    source = spec.preload.source
    if source == "zero":
        return [np.zeros(s) for s in sizes]
    if source == "given":
        values = spec.preload.values
        if len(values) != len(sizes):
            raise SpecError(
                f"{spec.path}: preload.values has {len(values)} entries; expected one per contact ({len(sizes)})"
            )
        out = []
        for i, (v, s) in enumerate(zip(values, sizes)):
            if len(v) != s:
                raise SpecError(f"{spec.path}: preload.values[{i}] has {len(v)} components; contact {i} has c_i = {s}")
            out.append(np.asarray(v, dtype=float))
        return out
    F, M = pair_wrenches(scene.source_model, scene.source_data, [(c.hand_geom, c.object_geom) for c in scene.contacts],
                         [c.point for c in scene.contacts])
    out = [mc.B @ np.concatenate([frame.T @ f, frame.T @ t]) for f, t, frame, mc in zip(F, M, frames, material)]
    notes.append("preload: measured with mj_contactForce at the reference")
    return out


def _kc(spec, scene, material, sources, notes):
    torsion = spec.stiffness.kc_torsion is not None
    if spec.stiffness.kc is not None:
        sources["Kc"] = "from the spec"
        if torsion:
            notes.append("stiffness: kc_torsion is not used (stiffness.kc gives K_c whole)")
        return spec.stiffness.kc
    moments = [np.argmax(mc.B, axis=1) >= 3 for mc in material]  # per contact: rows picking a moment component
    if torsion and not any(mm.any() for mm in moments):
        notes.append("stiffness: kc_torsion is not used (no contact has a moment component)")
    blocks = []
    stiffness = normal_stiffnesses(scene.source_model, scene.source_data, scene.contacts)
    for i, (c, mc) in enumerate(zip(scene.contacts, material)):
        if c.solref[0] >= 0:
            raise SpecError(
                f"{spec.path}: stiffness.kc is missing and contact {i} ({scene.body_name(c.hand_body)}) has solref "
                f"({c.solref[0]:g}, {c.solref[1]:g}), which states no stiffness; give stiffness.kc, or solref with "
                "negative values (-stiffness, -damping) in the MJCF"
            )
        k, _ = stiffness[i]
        if moments[i].any() and spec.stiffness.kc_torsion is None:
            raise SpecError(
                f"{spec.path}: contact {i} has moment components, and solref states only a force stiffness; "
                "give stiffness.kc_torsion [N m/rad] (or stiffness.kc)"
            )
        blocks.append(np.diag(np.where(moments[i], spec.stiffness.kc_torsion if torsion else 0.0, k)))
    sources["Kc"] = "from the MJCF contact solref (-K, -B), calibrated: K / ((1 - d) A) per contact (MuJoCo's normal stiffness)"
    return blocks


def _kq(spec, scene, sources):
    if spec.stiffness.kq is not None:
        sources["Kq"] = "from the spec"
        return spec.stiffness.kq
    m = scene.model
    values, how, missing = [], set(), []
    joint_kp = position_kps(m, mujoco.mjtTrn.mjTRN_JOINT)
    for j in scene.hand_joints:
        kp = float(joint_kp[j])
        if kp > 0:
            values.append(kp)
            how.add("position-actuator kp")
        elif m.jnt_stiffness[j] > 0:
            values.append(float(m.jnt_stiffness[j]))
            how.add("joint stiffness")
        else:
            missing.append(scene.model.joint(j).name or f"joint{j}")
    if missing:
        raise SpecError(
            f"{spec.path}: stiffness.kq is missing and joint(s) {', '.join(missing)} state no stiffness in the MJCF "
            "(no joint stiffness, no position actuator kp); give stiffness.kq"
        )
    sources["Kq"] = "from the MJCF " + " and ".join(sorted(how))
    return np.asarray(values)

