"""Actuation models: the parts between the hand's joints and its actuators (Secs. 2.6 and 6).

The joint level (displacement q, torque tau) reaches the actuators through a chain of parts
in series. Each part acts on the current *level* (a displacement and the force dual to it),
adds its variables and its equations, and hands a new level to the next part:

=================  ==========================================  ===================  ==========
part               equations (deviations from the reference)   adds                 parameters
=================  ==========================================  ===================  ==========
compliant_joints   joint_elasticity: dtau = K_q (dq_r - dq)    reference dq_r       Kq
                   (eq. 10)
hard_synergy       dq_r = S dsigma (eq. 11), substituted into  dsigma, deta         S, Sigma
                   the spring before it, or, on rigid joints,
                   synergy_kinematics: dq = S dsigma;
                   synergy_equilibrium: deta = S^T dtau +
                   Sigma dsigma (eq. 12)
compliant_synergy  synergy_elasticity: deta = K_sigma          reference dsigma_r   Ks
                   (dsigma_r - dsigma) (eq. 13)
adaptive_synergy   tendon_equilibrium: dtau = R^T deta -       tension deta,        R, Kt, Ke
                   K_e dx; tendon_elasticity: deta = K_t       motor dsigma_r
                   (dsigma_r - R dx), x the level's
                   displacement (dq, or dq_r after compliant
                   joints)
=================  ==========================================  ===================  ==========

``soft_synergy`` is the paper's model, ``compliant_joints -> hard_synergy ->
compliant_synergy``, whose FGM is eq. (14) exactly. An adaptive synergy (a tendon-driven hand:
a fixed tendon of lengths ``R q`` pulled by its motor through a series spring K_t, against
return springs K_e at the joints) has #sigma tendons; its eta are the tendon tensions.

A compliant part's reference is whatever the next part makes of it: the next part's map,
substituted (as eq. 14 substitutes eq. 11 into eq. 10), or, at the end of the chain, the
*reference input* (dq_r, dsigma_r), i.e. position-controlled actuators. When the chain ends on
a hard synergy, dsigma itself is the reference input. The *force input* (footnote 5's
alternative) is the actuation level's force: deta, or dtau for compliant joints alone.

The valid chains are ``[compliant_joints] [hard_synergy [compliant_synergy] |
adaptive_synergy]`` (at least one part); :func:`actuation` names what is wrong with any other.
Everything here is structure: the FGM (numeric, :mod:`graspkit.algebra.fgm`, and symbolic,
:mod:`graspkit.algebra.symbolic`) is assembled from the same equations.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import lru_cache

from ..errors import InputError

__all__ = [
    "PARTS",
    "SOFT_SYNERGY",
    "DEFAULT_ACTUATION",
    "PARAMETERS",
    "PART_PARAMETERS",
    "Equation",
    "Actuation",
    "actuation",
]

PARTS = ("compliant_joints", "hard_synergy", "soft_synergy", "adaptive_synergy", "compliant_synergy")
SOFT_SYNERGY = ("compliant_joints", "hard_synergy", "compliant_synergy")
DEFAULT_ACTUATION = SOFT_SYNERGY

#: model attribute -> (printed symbol, shape in size keys, meaning). Size keys: "fc" (c), "q"
#: (#q), "w" (#w), "sigma" (#sigma, the actuation level: synergies or tendons).
PARAMETERS: dict[str, tuple[str, tuple[str, str], str]] = {
    "G": ("G", ("w", "fc"), "grasp matrix (eq. 1)"),
    "J": ("J", ("fc", "q"), "hand Jacobian (eq. 7)"),
    "Kc": ("K_c", ("fc", "fc"), "contact stiffness (eq. 9)"),
    "Qj": ("Q_j", ("q", "q"), "d(J^T fc)/dq (eq. 8)"),
    "Uj": ("U_j", ("q", "w"), "d(J^T fc)/du (eq. 8)"),
    "Ug": ("U_g", ("w", "w"), "d(G fc)/du (eq. 2)"),
    "Qg": ("Q_g", ("w", "q"), "d(G fc)/dq: rolling contacts only (zero for the paper's material points)"),
    "Kq": ("K_q", ("q", "q"), "joint stiffness (eq. 10)"),
    "S": ("S", ("q", "sigma"), "synergy matrix (eq. 11)"),
    "Sigma": ("Sigma", ("sigma", "sigma"), "d(S^T tau)/dsigma (eq. 12)"),
    "Ks": ("K_sigma", ("sigma", "sigma"), "synergy stiffness (eq. 13)"),
    "R": ("R", ("sigma", "q"), "tendon matrix: tendon lengths R q"),
    "Kt": ("K_t", ("sigma", "sigma"), "tendon series stiffness"),
    "Ke": ("K_e", ("q", "q"), "return springs of the joints, in parallel with the tendons"),
}
#: parameters a model has only when it says so (the paper's eq. 14 has no such block)
OPTIONAL_PARAMETERS = ("Qg",)
PART_PARAMETERS = {
    "compliant_joints": ("Kq",),
    "hard_synergy": ("S", "Sigma"),
    "compliant_synergy": ("Ks",),
    "adaptive_synergy": ("R", "Kt", "Ke"),
}
#: the order of the FGM's columns: forces, displacements, then the inputs (w, the reference)
_COLUMN_ORDER = ("fc", "tau", "eta", "u", "q", "q_r", "sigma", "w", "sigma_r")

#: a coefficient block as a recipe: ``recipe(p, I)`` with ``p`` the parameters by model
#: attribute and ``I(key)`` an identity of size key; numeric and symbolic assembly share it
Recipe = Callable[[dict, Callable], object]


@dataclass(frozen=True)
class Equation:
    """One row block of the FGM: its name, size key, source and coefficient recipes."""

    name: str
    size: str
    number: str
    terms: tuple[tuple[str, Recipe], ...]
    #: the variable this row is eliminated on first (GEROME-B's preferred pivot)
    pivot: str
    stage: int

    @property
    def variables(self) -> tuple[str, ...]:
        return tuple(v for v, _ in self.terms)


@dataclass(frozen=True)
class Actuation:
    """A validated chain of actuation parts and the FGM structure it makes.

    ``variables`` are (name, size key) in column order; ``equations`` the row blocks (the
    three of the hand and object first); ``reference`` the reference input, ``force`` the
    force at the actuation level; ``level`` the force and displacement variables of the
    underactuation level (tau*, q* of Sec. 6, with the reference); ``rigid`` when the joints
    are tied to the synergy (the chain starts with a hard synergy).
    """

    parts: tuple[str, ...]
    variables: tuple[tuple[str, str], ...]
    equations: tuple[Equation, ...]
    reference: str
    force: str
    level: tuple[str, ...]
    parameters: tuple[str, ...]
    rigid: bool
    #: the equation whose spring ends on the reference input (None when the chain ends rigid)
    terminal: str | None

    @property
    def variable_names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.variables)

    @property
    def equation_names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.equations)

    @property
    def input_choices(self) -> tuple[tuple[str, str], tuple[str, str]]:
        """Footnote 5: (dw or du) and (the reference or the actuation force)."""
        return ("w", "u"), (self.reference, self.force)

    @property
    def default_inputs(self) -> tuple[str, str]:
        return "w", self.reference

    def describe(self) -> str:
        return " -> ".join(self.parts)


def _core() -> list[Equation]:
    return [
        Equation("object_equilibrium", "w", "(2)", (
            ("fc", lambda p, I: p["G"]), ("u", lambda p, I: p["Ug"]), ("q", lambda p, I: p.get("Qg")),
            ("w", lambda p, I: I("w"))), "u", 3),
        Equation("hand_equilibrium", "q", "(8)", (
            ("fc", lambda p, I: -p["J"].T), ("tau", lambda p, I: I("q")), ("u", lambda p, I: -p["Uj"]),
            ("q", lambda p, I: -p["Qj"])), "tau", 1),
        Equation("contact_law", "fc", "(9)", (
            ("fc", lambda p, I: I("fc")), ("u", lambda p, I: p["Kc"] @ p["G"].T),
            ("q", lambda p, I: -p["Kc"] @ p["J"])), "fc", 0),
    ]


def _expand(parts) -> tuple[str, ...]:
    if isinstance(parts, str):
        parts = (parts,)
    try:
        parts = tuple(parts)
    except TypeError:
        raise InputError(f"actuation must be a list of part names; got {parts!r}") from None
    for p in parts:
        if p not in PARTS:
            raise InputError(f"actuation part {p!r} is unknown; the parts are {', '.join(PARTS)}")
    if "soft_synergy" in parts:
        if parts != ("soft_synergy",):
            raise InputError(
                f"actuation {list(parts)}: soft_synergy is the whole chain {' -> '.join(SOFT_SYNERGY)} (the paper's "
                "model); give it alone, or give the parts"
            )
        return SOFT_SYNERGY
    return parts


def _check_chain(parts: tuple[str, ...]) -> None:
    valid = ("compliant_joints", "hard_synergy", "compliant_joints -> hard_synergy", "hard_synergy -> compliant_synergy",
             "compliant_joints -> hard_synergy -> compliant_synergy (soft_synergy)", "adaptive_synergy",
             "compliant_joints -> adaptive_synergy")
    problem = None
    if not parts:
        problem = "it is empty"
    elif len(set(parts)) != len(parts):
        problem = "a part repeats"
    elif "compliant_joints" in parts[1:]:
        problem = "compliant_joints can only come first (it acts on the joints)"
    elif "hard_synergy" in parts and "adaptive_synergy" in parts:
        problem = "it has both a hard and an adaptive synergy"
    elif "compliant_synergy" in parts and parts[parts.index("compliant_synergy") - 1] != "hard_synergy":
        problem = "compliant_synergy must follow hard_synergy (it is the synergy's spring)"
    elif "adaptive_synergy" in parts and parts[-1] != "adaptive_synergy":
        problem = "nothing can follow adaptive_synergy (it carries its own series spring)"
    if problem:
        raise InputError(f"actuation {list(parts)} is not a valid chain: {problem}; valid chains: " + "; ".join(valid))


@lru_cache(maxsize=None)
def _build(parts: tuple[str, ...]) -> Actuation:
    equations = _core()
    variables = {"fc": "fc", "tau": "q", "u": "w", "q": "q", "w": "w"}
    disp, force, key = "q", "tau", "q"  # the current level: displacement (None: pending), force, size
    pending: tuple[int, Recipe] | None = None  # (equation index, coefficient) of the unnamed reference
    terminal = None
    level_disp: list[str] = []

    def with_term(i: int, variable: str, recipe: Recipe, number: str = "") -> None:
        e = equations[i]
        equations[i] = Equation(e.name, e.size, e.number + number, e.terms + ((variable, recipe),), e.pivot, e.stage)

    def name_reference(name: str) -> None:  # the pending reference becomes a variable
        nonlocal pending, disp
        i, coef = pending
        variables[name] = key
        with_term(i, name, coef)
        pending, disp = None, name

    for part in parts:
        if part == "compliant_joints":
            equations.append(Equation("joint_elasticity", "q", "(10)", (
                ("tau", lambda p, I: I("q")), ("q", lambda p, I: p["Kq"])), "q", 4))
            pending, disp = (len(equations) - 1, lambda p, I: -p["Kq"]), None
        elif part == "hard_synergy":
            variables.update(eta="sigma", sigma="sigma")
            if pending is not None:  # eq. (11) substituted into the spring before it
                i, coef = pending
                with_term(i, "sigma", lambda p, I, coef=coef: coef(p, I) @ p["S"], "+(11)")
                pending = None
            else:  # rigid joints: the synergy is a kinematic constraint
                equations.append(Equation("synergy_kinematics", "q", "(11)", (
                    ("q", lambda p, I: I("q")), ("sigma", lambda p, I: -p["S"])), "q", 4))
            equations.append(Equation("synergy_equilibrium", "sigma", "(12)", (
                ("tau", lambda p, I: -p["S"].T), ("eta", lambda p, I: I("sigma")),
                ("sigma", lambda p, I: -p["Sigma"])), "eta", 2))
            disp, force, key = "sigma", "eta", "sigma"
        elif part == "compliant_synergy":
            equations.append(Equation("synergy_elasticity", "sigma", "(13)", (
                ("eta", lambda p, I: I("sigma")), ("sigma", lambda p, I: p["Ks"])), "sigma", 5))
            pending, disp = (len(equations) - 1, lambda p, I: -p["Ks"]), None
            level_disp = ["sigma"]
        elif part == "adaptive_synergy":
            if pending is not None:  # the tendon pulls on the joint references
                name_reference("q_r")
            x = disp
            variables["eta"] = "sigma"
            equations.append(Equation("tendon_equilibrium", "q", "Sec. 6", (
                (force, lambda p, I: I("q")), ("eta", lambda p, I: -p["R"].T), (x, lambda p, I: p["Ke"])), x, 5))
            equations.append(Equation("tendon_elasticity", "sigma", "Sec. 6", (
                ("eta", lambda p, I: I("sigma")), (x, lambda p, I: p["Kt"] @ p["R"])), "eta", 2))
            pending, disp, force, key = (len(equations) - 1, lambda p, I: -p["Kt"]), None, "eta", "sigma"
            level_disp = []
    if pending is not None:
        terminal = equations[pending[0]].name
        if parts == ("compliant_joints",):
            level_disp = ["q"]
        name_reference("q_r" if key == "q" else "sigma_r")
        reference = disp
    else:  # the chain ends on a hard synergy: dsigma is position controlled
        reference = "sigma"
    level = (force, *level_disp, reference)
    order = [v for v in _COLUMN_ORDER if v in variables and v != reference] + [reference]
    used = {"G", "J", "Kc", "Qj", "Uj", "Ug"}
    for part in parts:
        used.update(PART_PARAMETERS[part])
    return Actuation(
        parts=parts,
        variables=tuple((v, variables[v]) for v in order),
        equations=tuple(equations),
        reference=reference,
        force=force,
        level=level,
        parameters=tuple(p for p in PARAMETERS if p in used),
        rigid=parts[0] == "hard_synergy",
        terminal=terminal,
    )


def actuation(parts: Iterable[str] | str | Actuation = DEFAULT_ACTUATION) -> Actuation:
    """The :class:`Actuation` of a chain of part names (see the module doc); ``"soft_synergy"``
    stands for the paper's chain. Raises :class:`InputError` naming the valid chains."""
    if isinstance(parts, Actuation):
        return parts
    expanded = _expand(parts)
    _check_chain(expanded)
    return _build(expanded)


def pivot_order(act: Actuation, inputs: tuple[str, str]) -> tuple[tuple[str, str], ...]:
    """GEROME-B's preferred pivots (equation, variable), in elimination order, for ``inputs``.

    Each equation has a natural pivot (eq. 23's order: contact law, hand, actuation forces,
    object, elasticities). Footnote 5's inputs move them: with du as input the object
    equilibrium is eliminated on dw; with the actuation force as input, the equation whose
    pivot it was takes the pivot of the spring that ends on the reference, which takes the
    reference itself (on rigid chains the loser takes the reference directly)."""
    first, second = inputs
    prefs = {e.name: (e.pivot, e.stage) for e in act.equations}
    if first == "u":
        prefs["object_equilibrium"] = ("w", 3)
    if second == act.force:
        loser = next(e.name for e in act.equations if e.pivot == act.force)
        if act.terminal is None or act.terminal == loser:
            prefs[loser] = (act.reference, 6)
        else:
            prefs[loser] = (prefs[act.terminal][0], 6)
            prefs[act.terminal] = (act.reference, 5)
    order = sorted(act.equations, key=lambda e: prefs[e.name][1])
    return tuple((e.name, prefs[e.name][0]) for e in order)
