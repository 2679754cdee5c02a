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
The verdict: the prediction disagrees where an order below :data:`~graspkit.sim.verdict.WRONG_ORDER` comes with a
relative error above :data:`~graspkit.sim.verdict.WRONG_ERROR`; the replay cannot confirm it where such an error has
no order (all within the resolution, e.g. a creep as large as the error); otherwise it agrees.

Amplitude units: the reference input in its own units (dsigma_r: the synergy's [rad]); dw in units of the grasp's force
scale (the largest preload component, 1 N without preload) for forces, times the model extent
for moments.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..algebra.canonical import canonical_form
from ..algebra.decomposition import decompose
from ..algebra.fgm import assemble_fgm
from .._progress import Step
from ..errors import GraspkitError, InputError, SimulationError
from ..scene.grasp import Grasp
from .verdict import Case, Validation

__all__ = ["VARIABLES", "DEFAULT_AMPLITUDES", "Case", "Validation", "unit_cases", "subspace_cases", "validate",
           "validated_variables", "input_cases", "MODES", "make_replay",
           "default_mode"]

#: the variables every validation compares; an actuation chain adds its own outputs
VARIABLES = ("fc", "u", "q", "tau")
ACTUATION_OUTPUTS = ("sigma", "eta", "q_r")
DEFAULT_AMPLITUDES = (1e-2, 3e-3, 1e-3)
#: a prediction below this fraction of the variable's reach (see the module doc) is negligible
NEGLIGIBLE = 1e-6
#: relative errors below this are the replay's resolution (see the module doc)
PRECISION = 1e-6
#: contacts mode: errors below this many times the creep a run's input adds (the replay's
#: resolution where a run reports none) are not resolved
CREEP = 2.0
#: how a prediction is replayed: spring-mode simulation, MuJoCo's contacts, exact statics, or MuJoCo's own hand
MODES = ("springs", "contacts", "statics", "mujoco")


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
    if mode == "mujoco":
        from .mujoco_mode import MujocoReplay

        return MujocoReplay(grasp)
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
    workers: int | None = None,
) -> Validation:
    """Replay ``cases`` (default :func:`unit_cases`) at ``amplitudes`` and compare with eq. (18).

    ``mode`` is one of :data:`MODES` (default :func:`default_mode`); ``precision`` defaults to
    the replay's own (:data:`PRECISION` for the simulations, Newton's resolution for statics).
    Simulations run on ``workers`` processes (default every core; 1: here, one after the other),
    except when ``on_frame`` or ``on_case`` watch each replay (recordings)."""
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
    compared = getattr(replay, "compared", None)  # what the replay measures (mujoco mode: not MuJoCo inputs' chain)
    if compared is not None:
        variables = tuple(v for v in variables if v in compared)
    cases = list(unit_cases(grasp) if cases is None else cases)
    rolling, extra_notes = None, ()
    if mode in ("contacts", "mujoco") and grasp.spec is not None and grasp.spec.conventions.contact == "material":
        rolling, why = rolling_canonical(grasp, progress)
        if rolling is None:
            extra_notes = (f"the rolling-contact model of this grasp cannot be built, so its difference is not shown: {why}",)
    determinate = getattr(replay, "determinate", None)
    if determinate is not None and determinate.trivial:
        determinate = None
    results, failed = [], []
    total = len(cases) * len(amplitudes)
    done = 0
    runs = None  # the simulations' replays, run in parallel where nothing watches each one (graspkit.sim.parallel)
    if mode != "statics" and on_frame is None and on_case is None and workers != 1 and total > 1:
        from .parallel import run_replays

        flat = [(a * np.asarray(dw, float), a * np.asarray(dsr, float)) for _, dw, dsr in cases for a in amplitudes]
        runs = iter(run_replays(replay, flat, workers=workers, progress=progress,
                                labels=[f"{label} at amplitude {a:g}" for label, _, _ in cases for a in amplitudes]))
    for label, dw, dsr in cases:
        dw, dsr = np.asarray(dw, float), np.asarray(dsr, float)
        sims, preds, settled, residual, undetermined, creeps, held = [], [], [], [], [], [], []
        for a in amplitudes:
            if progress is not None and runs is None:
                progress(Step(f"[{done + 1}/{total}] {label} at amplitude {a:g}", done, total, f"{label} at amplitude {a:g}"))
            pred = cf.response({"w": a * dw, ref: a * dsr})
            if on_case is not None:
                on_case(label, a, a * dw, a * dsr, pred)
            if runs is not None:
                out = next(runs)
            else:
                try:
                    out = replay.run(dw=a * dw, dref=a * dsr, progress=progress, on_frame=on_frame,
                                     frame_every=frame_every)
                except SimulationError as exc:  # the others still count; the report lists it
                    out = exc
            done += 1
            if isinstance(out, SimulationError):
                failed.append(f"{label} at amplitude {a:g}: {out}")
                continue
            held.append(a)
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
        if not held:
            continue
        rel, order, absolute, shares = {}, {}, {}, {}
        unit = np.concatenate([dw, dsr])
        for v in variables:
            reach = float(np.linalg.norm(cf.phi_i[cf.dependent.slice(v)], 2) * np.linalg.norm(unit))
            norms = [float(np.linalg.norm(p[v])) for p in preds]
            errs = [float(np.linalg.norm(s[v] - p[v])) for s, p in zip(sims, preds)]
            absolute[v] = errs
            per_unit = min(n / a for n, a in zip(norms, held))  # the first order per unit amplitude
            negligible = per_unit <= NEGLIGIBLE * reach
            shares[v] = per_unit / reach if reach > 0 else 0.0
            rel[v] = None if negligible else [e / n for e, n in zip(errs, norms)]
            # contacts mode: the creep the run's input adds by its end (graspkit.sim.track), or the
            # reference's own over the window where a run reports none
            least = getattr(replay, "resolution", {}).get(v, 0.0)
            floor = [max(precision * (reach * a if negligible else n), CREEP * c[v] if v in c else least)
                     for n, a, c in zip(norms, held, creeps)]
            resolved = [(a, e) for a, e, f in zip(held, errs, floor) if e > f]
            order[v] = fit_order(*zip(*resolved)) if len(resolved) >= 2 else None
        difference = {}
        if rolling is not None:
            other = rolling.response({"w": dw, ref: dsr})
            unit_pred = cf.response({"w": dw, ref: dsr})
            for v in variables:
                n = float(np.linalg.norm(unit_pred[v]))
                difference[v] = float(np.linalg.norm(unit_pred[v] - other[v])) / n if n > NEGLIGIBLE else None
        results.append(Case(dw, dsr, tuple(held), rel, order, tuple(settled), tuple(residual), absolute,
                            tuple(sims), tuple(preds), label, ref, difference, tuple(undetermined), shares,
                            tuple(creeps) if any(creeps) else ()))
    if failed and not results:
        raise SimulationError(f"no replay finished ({len(failed)} tried); the first: {failed[0]}")
    notes = tuple(getattr(replay, "notes", ())) + extra_notes
    if getattr(grasp, "left_out", ()):
        notes += ("left out of the model (MuJoCo applies them to the hand): " + ", ".join(e.key for e in grasp.left_out),)
    scale = float(np.max(np.abs(np.concatenate([grasp.model.J.T @ grasp.fc, grasp.model.G @ grasp.fc]))))
    return Validation(mode, tuple(results), replay.reference_residual(), notes, scale, hand, tuple(failed))


def rolling_canonical(grasp: Grasp, progress=None):
    """(canonical form of the rolling-contact model of the same spec, None) or (None, why not).
    Its settling reports through ``progress``, each line saying whose it is (else nothing: the
    reference's own settling was reported already)."""
    import dataclasses

    from ..scene.grasp import load_grasp

    spec = grasp.spec
    report = (lambda s: progress(f"rolling-contact model: {s}")) if progress is not None else (lambda s: None)
    try:
        other = load_grasp(dataclasses.replace(spec, conventions=dataclasses.replace(spec.conventions, contact="rolling")),
                           progress=report)
        return canonical_form(assemble_fgm(other.model)), None
    except GraspkitError as exc:
        return None, str(exc)
