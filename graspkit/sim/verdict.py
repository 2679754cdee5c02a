"""What a validation found: its cases (errors and orders per variable and amplitude) and the
verdict on them (:class:`Validation`'s report). :mod:`graspkit.sim.validation` runs the replays
and fills these in; the module doc there says how errors, orders and the replay's resolution
are defined."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..scene.hand_check import THRESHOLD as HAND_THRESHOLD

__all__ = ["Case", "Validation", "WRONG_ORDER", "WRONG_ERROR", "SMALL_SHARE"]

#: a first-order prediction below this share of the variable's reach is nearly zero: its relative
#: error measures the second order (the report says so)
SMALL_SHARE = 1e-3
#: the verdict "wrong" (Validation.disagreements): order below this and relative error above that
WRONG_ORDER, WRONG_ERROR = 1.5, 1e-3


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
    #: the replays that did not finish, as "case at amplitude a: why" (the object left the hand,
    #: the run diverged or ran out of its budget); their cases are fitted on the other amplitudes
    failed: tuple[str, ...] = ()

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
            "failed": list(self.failed),
        }

    @property
    def all_settled(self) -> bool:
        return not self.failed and all(all(c.settled) for c in self.cases)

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
                if (errs is not None and order is None and errs[-1] > WRONG_ERROR
                        and c.share.get(v, 1.0) >= SMALL_SHARE):
                    why = "within the replay's resolution" if len(c.amplitudes) > 1 else "one amplitude: no order to fit"
                    out.append(f"{c.label} d{v}: relative error {errs[-1]:.2e} at amplitude {c.amplitudes[-1]:g}, {why}")
        return out

    def error_series(self) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
        """(case, variable, amplitudes, |sim - pred|) of every variable whose errors are positive:
        what the convergence plots draw; the slope of log error against log amplitude is the
        printed order (2 for a correct linearization)."""
        out = []
        for c in self.cases:
            for v, errs in c.absolute_error.items():
                e = np.asarray(errs, float)
                if e.size and np.all(e > 0) and np.all(np.isfinite(e)):
                    out.append((c.label, v, np.asarray(c.amplitudes, float), e))
        return out

    def worst_order(self) -> float | None:
        orders = [o for c in self.cases for o in c.order.values() if o is not None]
        return min(orders) if orders else None

    def _repr_html_(self) -> str:
        """In a notebook: the report's section, the verdict first."""
        import html

        text = self.report()
        last = text.strip().splitlines()[-1] if text.strip() else ""
        return (f"<h3>graspkit validation</h3><p><b>{html.escape(last)}</b></p>"
                f"<pre>{html.escape(text)}</pre>")

    def report(self) -> str:
        how = "statics (Newton on the equilibrium manifold)" if self.mode == "statics" else f"simulation ({self.mode} mode)"
        lines = [f"validation by {how}, reference residual {self.reference_residual:.1e}"
                 + (f" ({self.reference_residual / self.preload_scale:.1e} of the preload's generalized forces)"
                    if self.preload_scale > 0 else "")]
        lines += [f"note: {n}" for n in self.notes]
        if self.hand is not None:
            lines += [line for line in self.hand.lines() if not line.startswith("  note:")]
        replayed = "solved" if self.mode == "statics" else "simulated"
        dominated = []  # large relative errors of a tiny first order that still converge (explained in the verdict)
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
                        if order is not None:
                            dominated.append((f"d{v}", max(err)))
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
        for line in self.failed:
            lines.append(f"did not finish: {line}")
        wrong, unconfirmed = self.disagreements(), self.unconfirmed()
        if wrong:
            lines.append(f"verdict: the prediction disagrees with the replay ({len(wrong)} variable(s) converge with "
                         f"order < {WRONG_ORDER:g} at errors above {WRONG_ERROR:g})")
        elif unconfirmed and all(c.amplitudes and len(c.amplitudes) < 2 for c in self.cases):
            lines.append(f"verdict: one amplitude cannot confirm the prediction ({len(unconfirmed)} variable(s) with errors "
                         f"above {WRONG_ERROR:g}, and no convergence order to tell a linearization's second-order error "
                         "from a wrong model: give two or more --amplitudes)")
        elif unconfirmed:
            lines.append(f"verdict: the replay cannot confirm the prediction ({len(unconfirmed)} variable(s) with errors "
                         f"above {WRONG_ERROR:g} within its resolution or at one amplitude"
                         + (": the creep their inputs add in MuJoCo" if self.mode in ("contacts", "mujoco") else "") + ")")
        else:
            lines.append("verdict: the prediction agrees with the replay (no variable converges with order < "
                         f"{WRONG_ORDER:g} at errors above {WRONG_ERROR:g}, none is unresolved above it)")
            if dominated:
                names = sorted({name for name, _ in dominated})
                lines[-1] += (f"; {len(dominated)} variable(s) with relative errors up to {max(e for _, e in dominated):.3g} "
                              f"({', '.join(names)}, marked above) agree too: there the first-order change is below "
                              f"{SMALL_SHARE:g} of what the input moves, so the second-order term is most of the "
                              "replay's change, and the error still falls as the amplitude squared (order 2): a right "
                              "linearization of a tiny first order")
        if self.failed:
            lines[-1] += (f"; {len(self.failed)} replay(s) did not finish (listed above): the prediction is checked at "
                          "the other amplitudes only")
        if self.hand is not None and not self.hand.agrees and self.mode != "mujoco":
            lines[-1] += (f"; the replay's hand is graspkit's model of it, which is not the hand MuJoCo simulates (max "
                          f"relative difference {self.hand.difference:.2g}, above {HAND_THRESHOLD:g}): this "
                          "validation cannot speak for MuJoCo's hand")
        return "\n".join(lines)
