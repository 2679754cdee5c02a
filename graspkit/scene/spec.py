"""Grasp specs: a TOML file beside the MJCF that states the analysis problem.

Read with :func:`load_spec`; every field is optional but ``mjcf`` and ``object``, and every
field is validated with a message that names it and its valid values. The format::

    mjcf = "hand.xml"            # path relative to the spec
    object = "object"            # the grasped body
    planar = false               # planar (XY) problem: u, w = (x, y, alpha)
    hand_joints = ["j1", ...]    # default: every joint not on the object, in model order
    leave_out = ["tendon_limit:T1"]  # what MuJoCo applies to the hand that the model may leave
                                 # out (graspkit.scene.hand_check); default: nothing, and what
                                 # the model does not hold is an error that names it

    [reference]                  # the reference configuration
    source = "qpos0"             # "qpos0" | "keyframe" | "settle"
    keyframe = "grasp"           # for "keyframe", or the start of "settle"
    ctrl = { actuator = 0.5 }    # settle: actuator controls (default: the keyframe's ctrl)
    duration = 5.0               # settle: longest simulated time [s]
    velocity_tolerance = 1e-4    # settle: at rest when max |qvel| is below this
    budget = 120                 # settle: wall-clock seconds it may take

    [contacts]
    model = "hard_finger"        # default contact model (see graspkit.scene.contact_models)
    models = { link = "soft_finger" }   # per hand body or hand geom
    frames = "contact"           # "contact" (normal into the object) | "world"
    margin = 1e-4                # detection margin [m]: touching geoms count
    order = ["link_a", "link_b"] # fc order by hand body or geom (default: MuJoCo's order)
    friction = 1.0               # sliding friction, or [sliding, torsional [m]] (default: the
                                 # MJCF's geom friction, the larger of the pair as MuJoCo does)

    [preload]                    # fc at the reference, by the hand on the object
    source = "measured"          # "measured" (mj_contactForce) | "given" | "zero"
    values = [[1, 0, 0], ...]    # given: one list per contact, in fc order and frame

    [stiffness]
    kc = 1000.0                  # default: MuJoCo's normal stiffness from the contact's solref
                                 # (-K, -B): K / ((1 - d) A), d its impedance, A its efc_diagA
    kc_torsion = 0.1             # moment components, when kc comes from solref
    kq = 10.0                    # default: position-actuator kp, else joint stiffness;
                                 # "mujoco": -d tau/dq of every force MuJoCo applies to the hand
    ks = 10.0                    # synergy stiffness K_sigma (default: the kp of the position
                                 # actuators on the master joints of MJCF joint couplings)
    kt = 100.0                   # tendon series stiffness (default: tendon actuators' kp)
    ke = 0.1                     # return springs of an adaptive hand (default: joint stiffness)

    [actuation]
    parts = ["compliant_joints", "hard_synergy", "compliant_synergy"]
                                 # the chain (graspkit.model.actuation); default: what the MJCF defines
                                 # (position-actuated fixed tendons: adaptive_synergy; joint
                                 # equality couplings: hard_synergy -> compliant_synergy), else
                                 # the soft synergy

    [synergy]
    S = [[...], ...]             # (#q, #sigma), rows in hand_joints order; default identity, or
                                 # the MJCF's joint couplings
    function = "file.py:name"    # a configuration-dependent synergy S(dsigma) (a Python function
                                 # of the deviation from the reference, returning (#q, #sigma)):
                                 # S = S(0), Sigma = d(S^T tau)/dsigma by central differences

    [tendon]
    R = [[...], ...]             # (#tendons, #q) tendon coefficients; default: the MJCF's
                                 # position-actuated fixed tendons

    [inputs]
    wrench = "w"                 # "w" | "u" (footnote 5)
    actuation = "reference"      # "reference" (e.g. sigma_r) | "force" (e.g. eta) | a name
    dw = [0, 0, 0]               # input values for the response (optional)
    dsigma_r = [1.0]             # (or deta, dq_r, dtau, dsigma: the chain's inputs)

    [conventions]
    jacobian = "material"        # "material" | "coincident" (SoftGrasp)
    wrench = "world"             # "world" (U_g follows) | "object" (U_g = 0; SoftGrasp)
    contact = "material"         # "material" (the paper's material points) | "rolling" (MuJoCo's
                                 # contacts: re-detected points and normals, sticking friction)

    [extraction]
    method = "analytic"          # "analytic" (material points; the default) | "differences"
                                 # (the only method, and the default, for rolling contacts)
    step = 1e-3                  # central-difference step [rad], x model extent [m] for slides
                                 # (default 1e-3 with error_estimate, 1e-5 without)
    error_estimate = true        # repeat at step/2: Richardson-extrapolate, report the error

Stiffness values take every form :func:`graspkit.model.stiffness.as_stiffness` accepts.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, SpecError
from ..model.actuation import actuation
from .contact_models import CONTACT_MODELS, FRAMES, PLANAR_MODELS
from .spec_keys import SPEC_KEYS
from .spec_table import STEP_RANGE, Table, in_scale, read_friction  # noqa: F401 - STEP_RANGE re-exported

__all__ = [
    "GraspSpec",
    "ReferenceSpec",
    "ContactSpec",
    "PreloadSpec",
    "StiffnessSpec",
    "ActuationSpec",
    "InputSpec",
    "ConventionSpec",
    "ExtractionSpec",
    "load_spec",
    "parse_spec",
]

REFERENCE_SOURCES = ("qpos0", "keyframe", "settle")
PRELOAD_SOURCES = ("measured", "given", "zero")
JACOBIAN_POINTS = ("material", "coincident")
#: the contact model: the paper's material points, or MuJoCo's re-detected rolling contacts
CONTACT_MECHANICS = ("material", "rolling")
EXTRACTION_METHODS = ("analytic", "differences")
WRENCH_FRAMES = ("world", "object")


#: stiffness.kq = "mujoco": the hand's stiffness from MuJoCo's own forces (graspkit.scene.hand_forces)
MUJOCO = "mujoco"

MIN_SETTLE = 0.1  # seconds of simulated time a settled reference needs at least


@dataclass(frozen=True)
class ReferenceSpec:
    source: str = "qpos0"
    keyframe: str | None = None
    ctrl: dict = field(default_factory=dict)
    duration: float = 5.0
    velocity_tolerance: float = 1e-4
    budget: float = 120.0  # wall-clock seconds settling may take


@dataclass(frozen=True)
class ContactSpec:
    model: str = "hard_finger"
    models: dict = field(default_factory=dict)
    frames: str = "contact"
    margin: float = 1e-4
    order: tuple[str, ...] | None = None
    #: (sliding, torsional [m]) friction of every contact; None: MuJoCo's geom friction
    friction: tuple[float, float | None] | None = None


@dataclass(frozen=True)
class PreloadSpec:
    source: str = "measured"
    values: tuple | None = None


@dataclass(frozen=True)
class StiffnessSpec:
    kc: object = None
    kc_torsion: float | None = None
    kq: object = None
    ks: object = None
    kt: object = None
    ke: object = None


@dataclass(frozen=True)
class ActuationSpec:
    """The actuation chain (None: read from the MJCF), and the matrices the spec gives."""

    parts: tuple[str, ...] | None = None
    S: np.ndarray | None = None
    function: str | None = None
    R: np.ndarray | None = None


@dataclass(frozen=True)
class InputSpec:
    wrench: str = "w"
    #: the second input: "reference" (the chain's reference, e.g. dsigma_r), "force" (the
    #: actuation force, e.g. deta), or a variable name
    actuation: str = "reference"
    values: dict = field(default_factory=dict)

    def resolve(self, act) -> tuple[str, str]:
        """The input pair for the actuation chain ``act`` (a :class:`graspkit.model.actuation.Actuation`)."""
        second = {"reference": act.reference, "force": act.force}.get(self.actuation, self.actuation)
        return self.wrench, second


@dataclass(frozen=True)
class ConventionSpec:
    jacobian: str = "material"
    wrench: str = "world"
    contact: str = "material"


@dataclass(frozen=True)
class ExtractionSpec:
    method: str = "analytic"  # "differences" for rolling contacts
    step: float | None = None  # default: 1e-3 with error_estimate (Richardson), else 1e-5
    error_estimate: bool = True


@dataclass(frozen=True)
class GraspSpec:
    """A validated grasp spec; ``path`` is the spec file, ``mjcf`` resolved against it."""

    path: Path
    mjcf: Path
    object: str
    planar: bool = False
    hand_joints: tuple[str, ...] | None = None
    #: what MuJoCo applies to the hand that the model may leave out, by key ("tendon_limit:T1", ...)
    leave_out: tuple[str, ...] = ()
    reference: ReferenceSpec = ReferenceSpec()
    contacts: ContactSpec = ContactSpec()
    preload: PreloadSpec = PreloadSpec()
    stiffness: StiffnessSpec = StiffnessSpec()
    actuation: ActuationSpec = ActuationSpec()
    inputs: InputSpec = InputSpec()
    conventions: ConventionSpec = ConventionSpec()
    extraction: ExtractionSpec = ExtractionSpec()


def load_spec(path: str | Path) -> GraspSpec:
    """Read and validate a grasp spec TOML file."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: no such spec file")
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise SpecError(f"{path}: not a text file (TOML expected)") from None
    return parse_spec(doc, path=path)


def parse_spec(doc: dict, *, path: str | Path = "<spec>") -> GraspSpec:
    path = Path(path)
    sections = tuple(k for k in SPEC_KEYS if k)
    top = Table(path, "", doc, (*SPEC_KEYS[""], *sections))
    mjcf = Path(top.string("mjcf", required=True))
    mjcf = mjcf if mjcf.is_absolute() else (path.parent / mjcf)
    planar = top.boolean("planar", False)

    t = Table(path, "reference", doc.get("reference", {}), tuple(SPEC_KEYS["reference"]))
    source = t.choice("source", "keyframe" if "keyframe" in t.table else "qpos0", REFERENCE_SOURCES)
    ctrl = t.get("ctrl", {})
    if not isinstance(ctrl, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in ctrl.values()):
        raise SpecError(f"{t.name('ctrl')} must be a table of actuator name = number, got {ctrl!r}")
    reference = ReferenceSpec(
        source=source,
        keyframe=t.string("keyframe"),
        ctrl={k: float(v) for k, v in ctrl.items()},
        duration=t.number("duration", 5.0),
        velocity_tolerance=t.number("velocity_tolerance", 1e-4),
        budget=t.number("budget", 120.0),
    )
    if source == "settle" and reference.duration < MIN_SETTLE:
        raise SpecError(f"{t.name('duration')} is {reference.duration:g} s; settling needs at least {MIN_SETTLE:g} s of "
                        "simulated time (it counts as at rest only after 0.05 s)")
    if source == "keyframe" and reference.keyframe is None:
        raise SpecError(f"{t.name('keyframe')} is missing; reference.source = 'keyframe' needs a keyframe name")

    t = Table(path, "contacts", doc.get("contacts", {}), tuple(SPEC_KEYS["contacts"]))
    valid_models = PLANAR_MODELS if planar else tuple(m for m in CONTACT_MODELS if m not in PLANAR_MODELS)
    kind = "planar" if planar else "spatial (planar = false)"
    if t.get("model", valid_models[0]) not in valid_models:
        raise SpecError(
            f"{t.name('model')} is {t.get('model')!r}; a {kind} problem takes {', '.join(map(repr, valid_models))}"
        )
    default_model = t.get("model", valid_models[0])
    models = t.get("models", {})
    if not isinstance(models, dict):
        raise SpecError(f"{t.name('models')} must be a table of hand body or geom = model, got {models!r}")
    for key, value in models.items():
        if value not in valid_models:
            raise SpecError(
                f"{t.name('models')}.{key} is {value!r}; a {kind} problem takes {', '.join(map(repr, valid_models))}"
            )
    contacts = ContactSpec(
        model=default_model,
        models=dict(models),
        frames=t.choice("frames", "contact", FRAMES),
        margin=t.number("margin", 1e-4),
        order=t.strings("order"),
        friction=read_friction(t),
    )

    t = Table(path, "preload", doc.get("preload", {}), tuple(SPEC_KEYS["preload"]))
    psource = t.choice("source", "given" if "values" in t.table else "measured", PRELOAD_SOURCES)
    values = t.get("values")
    if psource == "given":
        if not isinstance(values, list) or not values or not all(
            isinstance(v, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v) for v in values
        ):
            raise SpecError(f"{t.name('values')} must be a list with one list of numbers per contact, got {values!r}")
        values = tuple(tuple(float(x) for x in v) for v in values)
        in_scale(t, "values", np.array([x for v in values for x in v]), "N (or N m)")
    elif values is not None:
        raise SpecError(f"{t.name('values')} is given but preload.source is {psource!r}; use source = 'given'")
    preload = PreloadSpec(psource, values)

    t = Table(path, "stiffness", doc.get("stiffness", {}), tuple(SPEC_KEYS["stiffness"]))
    kq = t.get("kq")
    if isinstance(kq, str) and kq != MUJOCO:
        raise SpecError(f"{t.name('kq')} is {kq!r}; expected a stiffness (a number, a diagonal or a matrix) or "
                        f"{MUJOCO!r} (the hand's stiffness from MuJoCo's own forces)")
    stiffness = StiffnessSpec(
        kc=t.array("kc"), kc_torsion=t.number("kc_torsion", None), kq=kq if kq == MUJOCO else t.array("kq"),
        ks=t.array("ks"), kt=t.array("kt"), ke=t.array("ke"),
    )
    for key in ("kc", "kc_torsion", "kq", "ks", "kt", "ke"):
        if getattr(stiffness, key) is not None and not (key == "kq" and kq == MUJOCO):
            in_scale(t, key, np.asarray(getattr(stiffness, key), dtype=float), "in SI units")

    t = Table(path, "actuation", doc.get("actuation", {}), tuple(SPEC_KEYS["actuation"]))
    parts = t.strings("parts")
    if parts is not None:
        try:
            parts = actuation(parts).parts
        except InputError as exc:
            raise SpecError(f"{t.name('parts')}: {exc}") from None

    t = Table(path, "synergy", doc.get("synergy", {}), tuple(SPEC_KEYS["synergy"]))
    S = t.array("S")
    if S is not None:
        S = np.asarray(S, dtype=float)
        if S.ndim == 1:
            S = S.reshape(-1, 1)
        if S.ndim != 2:
            raise SpecError(f"{t.name('S')} must be a matrix (#q rows, #sigma columns), got shape {S.shape}")
    function = t.string("function")
    if function is not None and (S is not None):
        raise SpecError(f"{t.name('function')} and synergy.S are both given; S is the function's value at the reference")
    if function is not None and function.count(":") != 1:
        raise SpecError(f"{t.name('function')} is {function!r}; expected 'file.py:function_name' (a path relative to the spec)")

    t = Table(path, "tendon", doc.get("tendon", {}), tuple(SPEC_KEYS["tendon"]))
    R = t.array("R")
    if R is not None:
        R = np.asarray(R, dtype=float)
        R = R.reshape(1, -1) if R.ndim == 1 else R
        if R.ndim != 2:
            raise SpecError(f"{t.name('R')} must be a matrix (one row of joint coefficients per tendon), got shape {R.shape}")
    act = ActuationSpec(parts, S, function, R)
    if parts is not None:
        for given, key, part in ((S is not None or function is not None, "synergy", "hard_synergy"),
                                 (R is not None, "tendon", "adaptive_synergy")):
            if given and part not in parts:
                raise SpecError(f"{path}: [{key}] is given but actuation.parts {list(parts)} has no {part}")

    t = Table(path, "inputs", doc.get("inputs", {}), tuple(SPEC_KEYS["inputs"]))
    wrench = t.choice("wrench", "u" if "du" in t.table else "w", ("w", "u"))
    second = t.get("actuation", "reference")
    if not isinstance(second, str) or second not in ("reference", "force", "sigma_r", "eta", "q_r", "tau", "sigma"):
        raise SpecError(
            f"{t.name('actuation')} is {second!r}; expected 'reference' (the chain's reference input, e.g. sigma_r), "
            "'force' (its actuation force, e.g. eta), or one of those variables by name"
        )
    ivalues = {}
    for key in ("dw", "du", "dsigma_r", "deta", "dq_r", "dtau", "dsigma"):
        if key in t.table:
            if key in ("dw", "du") and key[1:] != wrench:
                raise SpecError(f"{t.name(key)} is given but the first input is d{wrench}")
            ivalues[key] = np.atleast_1d(np.asarray(t.array(key), dtype=float)).ravel()
    inputs = InputSpec(wrench, second, ivalues)

    t = Table(path, "conventions", doc.get("conventions", {}), tuple(SPEC_KEYS["conventions"]))
    conventions = ConventionSpec(t.choice("jacobian", "material", JACOBIAN_POINTS), t.choice("wrench", "world", WRENCH_FRAMES),
                                 t.choice("contact", "material", CONTACT_MECHANICS))
    if conventions.contact == "rolling" and conventions.jacobian != "material":
        raise SpecError(f"{path}: conventions.jacobian = {conventions.jacobian!r} is a material-point convention; the rolling "
                        "contact model applies fc at the re-detected contact point (leave conventions.jacobian out)")

    t = Table(path, "extraction", doc.get("extraction", {}), tuple(SPEC_KEYS["extraction"]))
    rolling = conventions.contact == "rolling"
    method = t.choice("method", "differences" if rolling else "analytic", EXTRACTION_METHODS)
    if rolling and method == "analytic":
        raise SpecError(f"{t.name('method')} is 'analytic'; the rolling contact model re-detects the contacts at every "
                        "perturbed configuration, so its terms are differences: use method = \"differences\" (or leave it out)")
    step = t.number("step", None)
    if step is not None and not STEP_RANGE[0] <= step <= STEP_RANGE[1]:
        raise SpecError(
            f"{t.name('step')} is {step!r}; expected a step in [{STEP_RANGE[0]:g}, {STEP_RANGE[1]:g}] (rad, or times the "
            "model extent for slides): below it rounding swamps the differences, above it the kinematics' curvature does")
    extraction = ExtractionSpec(method, step, t.boolean("error_estimate", True))

    return GraspSpec(
        path=path,
        mjcf=mjcf,
        object=top.string("object", required=True),
        planar=planar,
        hand_joints=top.strings("hand_joints"),
        leave_out=top.strings("leave_out") or (),
        reference=reference,
        contacts=contacts,
        preload=preload,
        stiffness=stiffness,
        actuation=act,
        inputs=inputs,
        conventions=conventions,
        extraction=extraction,
    )
