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
from ..errors import InputError, SpecError
from ..model.friction import FrictionCones, boundary_notes
from ..model.grasp_model import GraspModel
from ..model.synergy import SynergyMap
from .chain import actuation_of
from .contact_models import ContactInfo, contact_frames
from .detection import normal_stiffnesses, pair_wrenches
from .hand_check import HandCheck, check_hand, refuse_unmodelled, unmodelled
from .hand_forces import HandElement, HandForces, hand_elements, hand_forces
from .extraction import (
    Extraction,
    Kinematics,
    MaterialContact,
    extract,
    material_contacts,
)
from .rolling import rolling_contacts, sticking_stiffness
from .scene import Scene, load_scene
from .spec import MUJOCO, GraspSpec, load_spec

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
    #: what MuJoCo applies to the hand at the reference (graspkit.scene.hand_forces), and what of
    #: it the spec's leave_out leaves out of the model
    elements: tuple[HandElement, ...] = field(default=(), repr=False, compare=False)
    left_out: tuple[HandElement, ...] = field(default=(), repr=False, compare=False)
    #: MuJoCo's hand forces linearized, where computed (stiffness.kq = "mujoco", or check_hand)
    forces: HandForces | None = field(default=None, repr=False, compare=False)

    def hand_check(self) -> HandCheck:
        """This grasp's model of the hand against MuJoCo's forces (:mod:`graspkit.scene.hand_check`)."""
        return check_hand(self, forces=self.forces)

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

    def extra(self, *, matrices: bool = False, check: bool = False) -> dict:
        """What the analysis JSON adds for a spec: contacts, joints, sources and certificates;
        with ``check``, the hand model against MuJoCo's forces (:meth:`hand_check`)."""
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
            "left_out": [e.key for e in self.left_out],
            "report_lines": self.report_lines(),
        }
        if check:
            result = self.hand_check()
            doc["hand_check"] = result.to_dict()
            doc["report_lines"] = doc["report_lines"] + result.lines()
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
    mujoco_kq = isinstance(spec.stiffness.kq, str) and spec.stiffness.kq == MUJOCO
    scratch = None
    if template is not None:  # one data to evaluate MuJoCo's forces on the hand in, for every row
        if "hand_data" not in template.derived:
            template.derived["hand_data"] = mujoco.MjData(scene.source_model)
        scratch = template.derived["hand_data"]
    forces = hand_forces(scene, parts=False, scratch=scratch) if mujoco_kq else None
    params, synergy = actuation_of(spec, scene, ex.J.T @ fc, sources, notes, forces)
    elements = forces.elements if forces is not None else hand_elements(scene, scratch=scratch)
    left = refuse_unmodelled(spec, elements, unmodelled(scene, elements, sources, params["actuation"].parts),
                             scene.source_model)
    if left:
        notes.append("left out (MuJoCo applies them to the hand, the model does not hold them): "
                     + ", ".join(e.key for e in left))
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
                 tuple(material), synergy, tuple(elements), tuple(left), forces)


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
