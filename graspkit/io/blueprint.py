"""What a person sees first when a recording opens: a Rerun blueprint per kind of recording, the
3D camera framed on the hand and object, a legend of the arrows' colours, and the validation's
convergence plot drawn as a log-log chart (a 2D view that needs no timeline choosing).

- validate: the 3D view large and first; beside it the convergence plot (the error |sim - pred|
  against amplitude, one line per variable and case, the expected slope 2 drawn beside them), the
  residual of every replay in tabs per case, the text log and the legend;
- animate: the 3D view and the pattern's amplitude side by side;
- steer: the 3D view and the friction margins along the path (timeline ``step``);
- optimize: the 3D view with the cones and the forces, and the text log.
"""

from __future__ import annotations

import numpy as np

__all__ = ["camera", "LEGEND", "validation_blueprint", "subspace_blueprint", "path_blueprint", "forces_blueprint",
           "log_convergence"]

LEGEND = """### Arrows
Every force arrow **ends at its contact** and starts outside the object (the force the hand puts
on the object), scaled to the scene. The contacts are numbered as in the printed tables. Arrows
that would overlay are drawn **side by side**: preload, predicted and simulated (or before and
after) each shifted three arrow radii across the force, so that each shows even where they agree.

| colour | force |
|---|---|
| grey | preload fc0 at the reference |
| blue | predicted fc0 + dfc of the current case (eq. 18) |
| orange | simulated (the replay), or the pattern / path shown |
| purple / green | a force optimization: before / after |
"""

#: one colour per variable of the convergence plot
PALETTE = [(230, 90, 40), (60, 130, 255), (40, 170, 90), (170, 80, 200), (200, 160, 30), (30, 170, 190),
           (220, 60, 140), (120, 120, 120)]


def camera(points: np.ndarray, planar: bool):
    """Eye controls that frame ``points`` (the object and the contacts): a top view for planar
    grasps, else a three-quarter view."""
    import rerun.blueprint as rrb

    points = np.atleast_2d(np.asarray(points, dtype=float))
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    span = max(float(np.max(np.ptp(points, axis=0))), 1e-3)
    if planar:
        return rrb.EyeControls3D(position=centre + [0.0, 0.0, 2.2 * span], look_target=centre, eye_up=[0.0, 1.0, 0.0])
    direction = np.array([1.0, -1.3, 0.9]) / np.linalg.norm([1.0, -1.3, 0.9])
    return rrb.EyeControls3D(position=centre + 2.0 * span * direction, look_target=centre, eye_up=[0.0, 0.0, 1.0])


def _scene_view(eye, name: str = "grasp"):
    import rerun.blueprint as rrb

    return rrb.Spatial3DView(origin="/", contents=["world/**", "contacts/**", "cones/**", "forces/**"], name=name,
                             eye_controls=eye)


def validation_blueprint(cases: list[str], eye):
    """The validation: the scene, the convergence chart, the residual of every replay of
    ``cases`` (none where each replay is one static solve: the log lists them), log and legend."""
    import rerun.blueprint as rrb

    residuals = [rrb.TimeSeriesView(origin=f"residual/{_escape(c)}", name=f"log10 residual {c}") for c in cases]
    side = rrb.Vertical(
        rrb.Spatial2DView(origin="convergence", name="convergence: log10 |sim - pred| vs log10 amplitude (slope 2 expected)"),
        *([rrb.Tabs(*residuals, name="residual per case")] if residuals else []),
        rrb.Tabs(rrb.TextLogView(origin="log", name="log"), rrb.TextDocumentView(origin="legend", name="legend")),
        row_shares=[3, 2, 2] if residuals else [3, 2],
    )
    return rrb.Blueprint(rrb.Horizontal(_scene_view(eye), side, column_shares=[3, 2]),
                         rrb.TimePanel(timeline="sim_time", state="collapsed"), collapse_panels=True)


def subspace_blueprint(name: str, eye):
    import rerun.blueprint as rrb

    side = rrb.Vertical(rrb.TimeSeriesView(origin="pattern", name=f"{name}: amplitude s alpha"),
                        rrb.Tabs(rrb.TextLogView(origin="log", name="log"),
                                 rrb.TextDocumentView(origin="legend", name="legend")))
    return rrb.Blueprint(rrb.Horizontal(_scene_view(eye, name), side, column_shares=[3, 2]),
                         rrb.TimePanel(timeline="sim_time", state="collapsed"), collapse_panels=True)


def path_blueprint(eye, margin_top: float = 1.0):
    """The steered path: the scene, the friction margins on an axis from 0 (a contact at its cone)
    to ``margin_top`` [N] (so that rounding noise does not fill the plot), the path parameter s
    on 0..1, and the log10 of the equilibrium residual on an axis of its own."""
    import rerun.blueprint as rrb

    side = rrb.Vertical(rrb.TimeSeriesView(origin="margins", name="friction margin per contact [N] (0: at the cone)",
                                           axis_y=rrb.ScalarAxis(range=(0.0, margin_top))),
                        rrb.Horizontal(rrb.TimeSeriesView(origin="path/s", name="path parameter s",
                                                          axis_y=rrb.ScalarAxis(range=(0.0, 1.0))),
                                       rrb.TimeSeriesView(origin="path/log10_residual",
                                                          name="log10 equilibrium residual")),
                        rrb.Tabs(rrb.TextLogView(origin="log", name="log"),
                                 rrb.TextDocumentView(origin="legend", name="legend")))
    return rrb.Blueprint(rrb.Horizontal(_scene_view(eye, "steered path"), side, column_shares=[3, 2]),
                         rrb.TimePanel(timeline="step", state="collapsed"), collapse_panels=True)


def forces_blueprint(eye):
    import rerun.blueprint as rrb

    side = rrb.Vertical(rrb.TextLogView(origin="log", name="log"), rrb.TextDocumentView(origin="legend", name="legend"))
    return rrb.Blueprint(rrb.Horizontal(_scene_view(eye, "force optimization"), side, column_shares=[3, 1]),
                         collapse_panels=True)


def _escape(label: str) -> str:
    import rerun as rr

    return rr.escape_entity_path_part(label)


def log_convergence(rec, validation) -> None:
    """The convergence plot as static 2D geometry under ``convergence``: a box of 160 x 100 units
    spanning log10 amplitude (x) and log10 |sim - pred| (y, up; the printed order is its slope), a
    line per case and variable, the slope-2 line through the largest error at the largest
    amplitude, and labelled ticks."""
    import rerun as rr

    series = validation.error_series()
    if not series:
        rec.log("convergence/note", rr.TextDocument("no errors to plot (every replay matched its prediction exactly)"),
                static=True)
        return
    la = np.log10(np.concatenate([a for *_, a, _ in series]))
    le = np.log10(np.concatenate([e for *_, e in series]))
    a0, a1 = la.min(), la.max()
    if a1 - a0 < 1e-9:
        a0, a1 = a0 - 0.5, a1 + 0.5
    # the slope-2 line half a decade above the largest error: a correct validation's lines run
    # parallel to it, and it lies over none of them
    top = max(le.max(), le.min() + 1e-9) + 0.5
    e0, e1 = np.floor(min(le.min(), top - 2 * (a1 - a0))), np.ceil(top)  # room for the slope-2 line

    def xy(lx, ly):
        return np.column_stack([160 * (np.asarray(lx) - a0) / (a1 - a0), 100 - 100 * (np.asarray(ly) - e0) / (e1 - e0)])

    box = [[0, 0], [160, 0], [160, 100], [0, 100], [0, 0]]
    rec.log("convergence/axes", rr.LineStrips2D([box], colors=[(160, 160, 160)], radii=0.3), static=True)
    ticks_x = np.arange(np.ceil(a0), np.floor(a1) + 1)
    ticks_y = np.arange(e0, e1 + 1)
    rec.log("convergence/ticks", rr.Points2D(
        np.vstack([xy(ticks_x, np.full(ticks_x.size, e0)) + [0, 4], xy(np.full(ticks_y.size, a0), ticks_y) - [6, 0]]),
        labels=[f"a=1e{int(t)}" for t in ticks_x] + [f"1e{int(t)}" for t in ticks_y], radii=0.5, show_labels=True,
        colors=[(160, 160, 160)]), static=True)
    names = sorted({v for _, v, _, _ in series})
    labelled = set()
    for case, v, a, e in series:  # a colour per variable, named once (on its largest-error line)
        color = PALETTE[names.index(v) % len(PALETTE)]
        worst = max((s for s in series if s[1] == v), key=lambda s: s[3].max())
        show = v not in labelled and worst[0] == case
        if show:
            labelled.add(v)
        rec.log(f"convergence/{_escape(case)}/{_escape(v)}", rr.LineStrips2D(
            [xy(np.log10(a), np.log10(e))], colors=[color], radii=0.6, labels=[v if show else f"{v} ({case})"],
            show_labels=show), static=True)
    ref_x = np.array([a1, max(a0, a1 - 0.5 * (top - e0))])
    rec.log("convergence/slope_2", rr.LineStrips2D([xy(ref_x, top + 2 * (ref_x - a1))], colors=[(0, 0, 0)], radii=0.4,
                                                   labels=["slope 2 (expected)"], show_labels=True), static=True)
