"""Validation of quasi-static predictions by simulation (eq. 18 against MuJoCo).

For each input direction (by default every unit direction of the actuation's reference input,
dsigma_r for the soft synergy, and of dw) and each amplitude a, the replay settles to (dfc, du,
dq, dtau and the actuation's other outputs: dsigma, deta, dq_r) and the prediction is
``a * response(direction)``. Per variable the *relative error* is ||sim - pred|| / ||pred||
(None where the prediction is negligible), and the *order* is the slope of log ||sim - pred||
against log a: 2 for a correct linearization, 1 when a derivative term is wrong.

A prediction is negligible when it is below 1e-6 of what that variable reaches for the case's
unit input (the norm of its rows of the canonical form, times the amplitude): then the relative
error is None, and the absolute error (the simulated deviation itself) still has an order, so
that e.g. replaying a kinematic grasp displacement shows dfc = O(a^2). Errors below
``precision`` times ||pred|| (times the reach, for a negligible prediction), or, in contacts
mode, below :data:`CREEP` times the creep the run's input adds by its end
(:mod:`graspkit.sim.track`; the reference's own motion over the window, the replay's
``resolution``, for a run without one), are the replay's resolution and stay out of the order fit; a
variable whose errors are all below it gets order None ("linear to the replay's precision").
The verdict: the prediction disagrees where an order below :data:`WRONG_ORDER` comes with a
relative error above :data:`WRONG_ERROR`; the replay cannot confirm it where such an error has
no order (all within the resolution, e.g. a creep as large as the error); otherwise it agrees.

Amplitude units: the reference input in its own units (dsigma_r: the synergy's [rad]); dw in units of the grasp's force
scale (the largest preload component, 1 N without preload) for forces, times the model extent
for moments.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..algebra.canonical import canonical_form
from ..algebra.decomposition import decompose
from ..algebra.fgm import assemble_fgm
from ..errors import GraspkitError, InputError
from ..scene.grasp import Grasp
from ..scene.hand_check import THRESHOLD as HAND_THRESHOLD

__all__ = ["VARIABLES", "DEFAULT_AMPLITUDES", "Case", "Validation", "unit_cases", "subspace_cases", "validate",
           "validated_variables", "input_cases", "MODES", "make_replay",
           "default_mode"]

#: the variables every validation compares; an actuation chain adds its own outputs
VARIABLES = ("fc", "u", "q", "tau")
ACTUATION_OUTPUTS = ("sigma", "eta", "q_r")
DEFAULT_AMPLITUDES = (1e-2, 3e-3, 1e-3)
#: a prediction below this fraction of the variable's reach (see the module doc) is negligible
NEGLIGIBLE = 1e-6
#: a first-order prediction below this share of the variable's reach is nearly zero: its relative
#: error measures the second order (the report says so)
SMALL_SHARE = 1e-3
#: relative errors below this are the replay's resolution (see the module doc)
PRECISION = 1e-6
#: contacts mode: errors below this many times the creep a run's input adds (the replay's
#: resolution where a run reports none) are not resolved
CREEP = 2.0
#: the verdict "wrong" (Validation.disagreements): order below this and relative error above that
WRONG_ORDER, WRONG_ERROR = 1.5, 1e-3
#: how a prediction is replayed: spring-mode simulation, MuJoCo's contacts, or exact statics
MODES = ("springs", "contacts", "statics")


@dataclass(frozen=True)
class Case:
    """One validated input direction at several amplitudes."""

    dw: np.ndarray
    dref: np.ndarray  # the actuation's reference input (dsigma_r for the soft synergy)
    amplitudes: tuple[float, ...]
    relative_error: dict  # variable -> [per amplitude] or None (negligible prediction)
    order: dict  # variable -> float or None (unresolved: linear to the replay's precision)
    settled: tuple[bool, ...]
    residual: tuple[float, ...]
    absolute_error: dict = field(default_factory=dict)  # variable -> [||sim - pred|| per amplitude]
    sim: tuple[dict, ...] = field(repr=False, default=())
    pred: tuple[dict, ...] = field(repr=False, default=())
    label: str = ""
    reference: str = "sigma_r"
    #: contacts mode on the material-point model: variable -> ||pred - pred_rolling|| / ||pred|| (the
    #: relative error the replay would show if MuJoCo followed the rolling model exactly)
    model_difference: dict = field(default_factory=dict)
    #: contacts mode on the rolling model: per amplitude, variable -> (||pred||, ||sim||) of the part
    #: sticking leaves undetermined (not compared; :mod:`graspkit.sim.sticking`)
    undetermined: tuple = ()
    #: variable -> ||pred|| / (amplitude x reach): how far the first order is from vanishing
    share: dict = field(default_factory=dict)
    #: contacts mode: per amplitude, variable -> the creep the input adds by the run's end
    #: (:mod:`graspkit.sim.track`)
    creep: tuple = ()

    def to_dict(self) -> dict:
        return {
            "label": self.label,
            "input": {"dw": self.dw.tolist(), "d" + self.reference: self.dref.tolist()},
            "amplitudes": list(self.amplitudes),
            "relative_error": self.relative_error,
            "absolute_error": self.absolute_error,
            "order": self.order,
            "settled": list(self.settled),
            "residual": list(self.residual),
            **({"model_difference": self.model_difference} if self.model_difference else {}),
            **({"undetermined": [{v: list(p) for v, p in u.items()} for u in self.undetermined]} if self.undetermined else {}),
            **({"creep": list(self.creep)} if self.creep else {}),
        }


@dataclass(frozen=True)
class Validation:
    mode: str
    cases: tuple[Case, ...]
    reference_residual: float
    notes: tuple[str, ...] = ()
    #: max |J^T fc0, G fc0|: the scale of the reference residual
    preload_scale: float = 0.0
    #: the spec's model of the hand against MuJoCo's forces (graspkit.scene.hand_check): every mode
    #: here replays graspkit's model of the hand, so its agreement says nothing of MuJoCo's hand
    hand: object = None

    def to_dict(self) -> dict:
        return {
            "mode": self.mode,
            "reference_residual": self.reference_residual,
            "preload_scale": self.preload_scale,
            "notes": list(self.notes),
            **({"hand_check": self.hand.to_dict()} if self.hand is not None else {}),
            "cases": [c.to_dict() for c in self.cases],
            "disagreements": self.disagreements(),
            "unconfirmed": self.unconfirmed(),
        }

    @property
    def all_settled(self) -> bool:
        return all(all(c.settled) for c in self.cases)

    def disagreements(self) -> list[str]:
        """The verdict "the prediction is wrong": every variable whose relative error is above
        :data:`WRONG_ERROR` at the smallest amplitude with a fitted order below :data:`WRONG_ORDER`
        (a correct linearization converges with order 2), as "case dvar: ..." lines."""
        out = []
        for c in self.cases:
            for v, order in c.order.items():
                errs = c.relative_error.get(v)
                if errs is not None and order is not None and order < WRONG_ORDER and errs[-1] > WRONG_ERROR:
                    out.append(f"{c.label} d{v}: relative error {errs[-1]:.2e} at amplitude {c.amplitudes[-1]:g}, "
                               f"order {order:.2f}")
        return out

    def unconfirmed(self) -> list[str]:
        """What the replay cannot confirm: every variable whose relative error at the smallest
        amplitude is above :data:`WRONG_ERROR` while every error is within the replay's resolution
        (in contacts mode, the creep its input adds), so that no order is fitted; a first order
        below :data:`SMALL_SHARE` of its reach is left out (its relative error measures the
        second order). As "case dvar: ..." lines."""
        out = []
        for c in self.cases:
            for v, order in c.order.items():
                errs = c.relative_error.get(v)
                if (errs is not None and order is None and len(c.amplitudes) > 1 and errs[-1] > WRONG_ERROR
                        and c.share.get(v, 1.0) >= SMALL_SHARE):
                    out.append(f"{c.label} d{v}: relative error {errs[-1]:.2e} at amplitude {c.amplitudes[-1]:g}, "
                               "within the replay's resolution")
        return out

    def worst_order(self) -> float | None:
        orders = [o for c in self.cases for o in c.order.values() if o is not None]
        return min(orders) if orders else None

    def report(self) -> str:
        how = "statics (Newton on the equilibrium manifold)" if self.mode == "statics" else f"simulation ({self.mode} mode)"
        lines = [f"validation by {how}, reference residual {self.reference_residual:.1e}"
                 + (f" ({self.reference_residual / self.preload_scale:.1e} of the preload's generalized forces)"
                    if self.preload_scale > 0 else "")]
        lines += [f"note: {n}" for n in self.notes]
        if self.hand is not None:
            lines += [line for line in self.hand.lines() if not line.startswith("  note:")]
        replayed = "solved" if self.mode == "statics" else "simulated"
        for c in self.cases:
            lines.append(f"{c.label}: amplitudes {', '.join(f'{a:g}' for a in c.amplitudes)}"
                         + ("" if all(c.settled) else "  NOT SETTLED"))
            for v in c.order:
                err, order = c.relative_error[v], c.order[v]
                if err is None:
                    absolute = ", ".join(f"{e:.2e}" for e in c.absolute_error[v])
                    lines.append(f"  d{v:6s} prediction negligible; {replayed} {absolute}"
                                 + (f"   order {order:.2f}" if order is not None else ""))
                else:
                    errs = ", ".join(f"{e:.2e}" for e in err)
                    unresolved = ("(one amplitude: no order can be fitted)" if len(c.amplitudes) < 2
                                  else "(linear to the replay's precision)")
                    lines.append(f"  d{v:6s} relative error {errs}   order {order:.2f}" if order is not None
                                 else f"  d{v:6s} relative error {errs}   {unresolved}")
                    share = c.share.get(v, 1.0)
                    if err[-1] > WRONG_ERROR and share < SMALL_SHARE and (order is None or order >= WRONG_ORDER):
                        lines[-1] += f"   (its first order is {share:.0e} of its reach" + (
                            ": the second order dominates)" if order is not None else ")")
                if v in c.model_difference and c.model_difference[v] is not None:
                    lines[-1] += f"   (rolling model: {c.model_difference[v]:.1e} apart)"
            if c.undetermined:
                parts = [f"d{v} {p:.1e} predicted, {s:.1e} {replayed}" for v, (p, s) in c.undetermined[-1].items() if max(p, s) > 0]
                lines.append(f"  not determined by sticking (not compared, amplitude {c.amplitudes[-1]:g}): " + "; ".join(parts))
            if c.creep:
                lines.append(f"  creep the input adds by the run's end (amplitude {c.amplitudes[-1]:g}): "
                             + ", ".join(f"d{v} {e:.1e}" for v, e in c.creep[-1].items() if v in c.order))
        pairs = [(d, c.relative_error[v][-1]) for c in self.cases for v, d in c.model_difference.items()
                 if v != "fc" and d is not None and c.relative_error.get(v) is not None]
        if pairs:
            explained = all(abs(e - d) <= 0.1 * d + 10 * WRONG_ERROR for d, e in pairs)
            lines.append(("model difference: the replay's errors are the models' difference (the linearization is right, spring "
                          "mode checks it): " if explained else "model difference: ")
                         + f"the material-point model's displacements and torques differ from the rolling-contact model's "
                         f"(MuJoCo's contact mechanics: re-detected points, sticking friction) by up to "
                         f"{max(d for d, _ in pairs):.1e} here, relative (dfc are in different frames); set conventions.contact "
                         "= 'rolling' to validate that model against MuJoCo")
        wrong, unconfirmed = self.disagreements(), self.unconfirmed()
        if wrong:
            lines.append(f"verdict: the prediction disagrees with the replay ({len(wrong)} variable(s) converge with "
                         f"order < {WRONG_ORDER:g} at errors above {WRONG_ERROR:g})")
        elif unconfirmed:
            lines.append(f"verdict: the replay cannot confirm the prediction ({len(unconfirmed)} variable(s) with errors "
                         f"above {WRONG_ERROR:g} within its resolution"
                         + (": the creep their inputs add in MuJoCo" if self.mode == "contacts" else "") + ")")
        else:
            lines.append("verdict: the prediction agrees with the replay (no variable converges with order < "
                         f"{WRONG_ORDER:g} at errors above {WRONG_ERROR:g}, none is unresolved above it)")
        if self.hand is not None and not self.hand.agrees:
            lines[-1] += (f"; the replay's hand is graspkit's model of it, which is not the hand MuJoCo simulates (max "
                          f"relative difference {self.hand.difference:.2g}, above {HAND_THRESHOLD:g}): this "
                          "validation cannot speak for MuJoCo's hand")
        return "\n".join(lines)



def input_scales(grasp: Grasp) -> np.ndarray:
    """Per wrench component, the unit of a dw amplitude (see the module doc)."""
    force = float(np.max(np.abs(grasp.fc))) if grasp.fc.size and np.any(grasp.fc) else 1.0
    extent = float(grasp.scene.model.stat.extent) if grasp.scene is not None else 1.0
    nw = grasp.model.sizes["w"]
    moment = np.arange(nw) >= (2 if nw == 3 else 3)
    return np.where(moment, force * extent, force)


def validated_variables(cf) -> tuple[str, ...]:
    """The outputs a validation compares for a canonical form: :data:`VARIABLES` and the
    actuation's own outputs among sigma, eta, q_r."""
    return VARIABLES + tuple(v for v in ACTUATION_OUTPUTS if v in cf.dependent)


def unit_cases(grasp: Grasp) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(label, dw, dref) for every unit direction of the reference input and of dw."""
    ref = grasp.model.actuation.reference
    nw, ns = grasp.model.sizes["w"], grasp.model.sizes[ref]
    scales = input_scales(grasp)
    out = [(f"d{ref}[{i}]", np.zeros(nw), np.eye(ns)[i]) for i in range(ns)]
    out += [(f"dw[{i}]", np.eye(nw)[i] * scales[i], np.zeros(ns)) for i in range(nw)]
    return out


def input_cases(grasp: Grasp, *, dw=None, dref=None, names=("dw", "dref")) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The one case (label "input", dw, dref) of a given input direction; a missing part is
    zero. ``names`` are what the two inputs are called in error messages."""
    ref = grasp.model.actuation.reference
    nw, ns = grasp.model.sizes["w"], grasp.model.sizes[ref]
    dw = np.zeros(nw) if dw is None else np.asarray(dw, dtype=float).ravel()
    dref = np.zeros(ns) if dref is None else np.asarray(dref, dtype=float).ravel()
    for name, vec, n in ((names[0], dw, nw), (f"{names[1]} (d{ref})", dref, ns)):
        if vec.size != n:
            raise InputError(f"{name} has {vec.size} entries; expected {n}")
    return [("input", dw, dref)]


def subspace_cases(grasp: Grasp, name: str) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(label, dw, dref) of every basis vector of a subspace (e.g. ``kinematic_grasp``): a
    solution of eq. (14) is fixed by its inputs, so replaying them replays the basis vector."""
    fgm = assemble_fgm(grasp.model)
    sub = decompose(fgm, canonical=canonical_form(fgm))[name]
    if sub.dim == 0:
        raise InputError(f"subspace {name!r} is empty (dim 0) for this grasp: nothing to replay")
    ref = grasp.model.actuation.reference
    return [(f"{name}[{k}]", sub.vector(k)["w"], sub.vector(k)[ref]) for k in range(sub.dim)]


def default_mode(grasp: Grasp) -> str:
    """The replay a validation runs unless told: the exact statics of the material-point model
    (milliseconds a replay), or MuJoCo's own contacts for the rolling model, which only
    contacts mode replays."""
    spec = grasp.spec
    return "contacts" if spec is not None and spec.conventions.contact == "rolling" else "statics"


def make_replay(grasp: Grasp, mode: str):
    """The replay of ``mode`` (one of :data:`MODES`) for ``grasp``."""
    if mode == "springs":
        from .springs import SpringReplay

        return SpringReplay(grasp)
    if mode == "contacts":
        from .contacts import ContactReplay

        return ContactReplay(grasp)
    if mode == "statics":
        from .statics import StaticReplay

        return StaticReplay(grasp)
    raise InputError(f"mode {mode!r} is unknown; expected one of {', '.join(MODES)}")


def fit_order(amplitudes: Sequence[float], errors: Sequence[float]) -> float | None:
    a, e = np.asarray(amplitudes, float), np.asarray(errors, float)
    if a.size < 2 or np.any(e <= 0) or np.ptp(np.log(a)) == 0:
        return None
    return float(np.polyfit(np.log(a), np.log(e), 1)[0])


def validate(
    grasp: Grasp,
    *,
    mode: str | None = None,
    cases: Sequence[tuple[str, np.ndarray, np.ndarray]] | None = None,
    amplitudes: Sequence[float] = DEFAULT_AMPLITUDES,
    progress: Callable[[str], None] | None = None,
    on_frame=None,
    frame_every: float | None = None,
    replay=None,
    precision: float | None = None,
    on_case=None,
) -> Validation:
    """Replay ``cases`` (default :func:`unit_cases`) at ``amplitudes`` and compare with eq. (18).

    ``mode`` is one of :data:`MODES` (default :func:`default_mode`); ``precision`` defaults to
    the replay's own (:data:`PRECISION` for the simulations, Newton's resolution for statics)."""
    mode = default_mode(grasp) if mode is None else mode
    if mode not in MODES:
        raise InputError(f"mode {mode!r} is unknown; expected one of {', '.join(MODES)}")
    amplitudes = tuple(float(a) for a in amplitudes)
    if not amplitudes or any(not np.isfinite(a) or a <= 0 for a in amplitudes):
        raise InputError(f"amplitudes must be positive numbers, got {list(amplitudes)}")
    cf = canonical_form(assemble_fgm(grasp.model))
    ref = grasp.model.actuation.reference
    variables = validated_variables(cf)
    hand = grasp.hand_check() if grasp.scene is not None and grasp.spec is not None else None  # before any replay
    if replay is None:
        replay = make_replay(grasp, mode)
    if precision is None:
        precision = getattr(replay, "precision", PRECISION)
    cases = list(unit_cases(grasp) if cases is None else cases)
    rolling, extra_notes = None, ()
    if mode == "contacts" and grasp.spec is not None and grasp.spec.conventions.contact == "material":
        rolling, why = rolling_canonical(grasp)
        if rolling is None:
            extra_notes = (f"the rolling-contact model of this grasp cannot be built, so its difference is not shown: {why}",)
    determinate = getattr(replay, "determinate", None)
    if determinate is not None and determinate.trivial:
        determinate = None
    results = []
    total = len(cases) * len(amplitudes)
    done = 0
    for label, dw, dsr in cases:
        dw, dsr = np.asarray(dw, float), np.asarray(dsr, float)
        sims, preds, settled, residual, undetermined, creeps = [], [], [], [], [], []
        for a in amplitudes:
            if progress is not None:
                progress(f"[{done + 1}/{total}] {label} at amplitude {a:g}")
            pred = cf.response({"w": a * dw, ref: a * dsr})
            if on_case is not None:
                on_case(label, a, a * dw, a * dsr, pred)
            out = replay.run(dw=a * dw, dref=a * dsr, progress=progress, on_frame=on_frame, frame_every=frame_every)
            sim = out.outputs
            creep = out.creep or {}
            if determinate is not None:  # compare what sticking determines; report the rest beside
                parts = determinate(sim), determinate(pred)
                undetermined.append({v: (float(np.linalg.norm(pred[v] - parts[1][v])),
                                         float(np.linalg.norm(sim[v] - parts[0][v]))) for v in ("fc", "q", "u")})
                sim, pred = parts
                creep = determinate(creep) if creep else creep
            creeps.append({k: float(np.linalg.norm(v)) for k, v in creep.items()})
            sims.append(sim)
            preds.append(pred)
            settled.append(out.settle.settled)
            residual.append(out.settle.residual)
            done += 1
        rel, order, absolute, shares = {}, {}, {}, {}
        unit = np.concatenate([dw, dsr])
        for v in variables:
            reach = float(np.linalg.norm(cf.phi_i[cf.dependent.slice(v)], 2) * np.linalg.norm(unit))
            norms = [float(np.linalg.norm(p[v])) for p in preds]
            errs = [float(np.linalg.norm(s[v] - p[v])) for s, p in zip(sims, preds)]
            absolute[v] = errs
            per_unit = min(n / a for n, a in zip(norms, amplitudes))  # the first order per unit amplitude
            negligible = per_unit <= NEGLIGIBLE * reach
            shares[v] = per_unit / reach if reach > 0 else 0.0
            rel[v] = None if negligible else [e / n for e, n in zip(errs, norms)]
            # contacts mode: the creep the run's input adds by its end (graspkit.sim.track), or the
            # reference's own over the window where a run reports none
            least = getattr(replay, "resolution", {}).get(v, 0.0)
            floor = [max(precision * (reach * a if negligible else n), CREEP * c[v] if v in c else least)
                     for n, a, c in zip(norms, amplitudes, creeps)]
            resolved = [(a, e) for a, e, f in zip(amplitudes, errs, floor) if e > f]
            order[v] = fit_order(*zip(*resolved)) if len(resolved) >= 2 else None
        difference = {}
        if rolling is not None:
            other = rolling.response({"w": dw, ref: dsr})
            unit_pred = cf.response({"w": dw, ref: dsr})
            for v in variables:
                n = float(np.linalg.norm(unit_pred[v]))
                difference[v] = float(np.linalg.norm(unit_pred[v] - other[v])) / n if n > NEGLIGIBLE else None
        results.append(Case(dw, dsr, amplitudes, rel, order, tuple(settled), tuple(residual), absolute,
                            tuple(sims), tuple(preds), label, ref, difference, tuple(undetermined), shares,
                            tuple(creeps) if any(creeps) else ()))
    notes = tuple(getattr(replay, "notes", ())) + extra_notes
    if getattr(grasp, "left_out", ()):
        notes += ("left out of the model (MuJoCo applies them to the hand): " + ", ".join(e.key for e in grasp.left_out),)
    scale = float(np.max(np.abs(np.concatenate([grasp.model.J.T @ grasp.fc, grasp.model.G @ grasp.fc]))))
    return Validation(mode, tuple(results), replay.reference_residual(), notes, scale, hand)


def rolling_canonical(grasp: Grasp):
    """(canonical form of the rolling-contact model of the same spec, None) or (None, why not)."""
    import dataclasses

    from ..scene.grasp import load_grasp

    spec = grasp.spec
    try:
        other = load_grasp(dataclasses.replace(spec, conventions=dataclasses.replace(spec.conventions, contact="rolling")))
        return canonical_form(assemble_fgm(other.model)), None
    except GraspkitError as exc:
        return None, str(exc)
