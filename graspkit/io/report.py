"""A report a person can send: one self-contained HTML page (images embedded, no external file)
with the grasp's picture, its contacts, the FGM summary and subspace dimensions, a strip of
pictures per subspace (each basis vector as motion and forces, as the paper's Fig. 3), the
validation's convergence plot, the quality measures and a steered path.

The plot is drawn with matplotlib (the ``report`` extra); the pictures with MuJoCo's renderer.
"""

from __future__ import annotations

import base64
import datetime
import html
import io
from pathlib import Path

import numpy as np

from ..errors import InputError
from .atomic import atomic_path, check_writable

__all__ = ["write_report", "convergence_png", "REPORT_CSS"]

REPORT_CSS = """body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1200px;color:#222}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;font-size:.9em}td,th{border:1px solid #ddd;padding:.25em .6em;text-align:left}
th{background:#f4f4f4}img{max-width:100%;border:1px solid #eee}.strip{overflow-x:auto}
pre{background:#f7f7f7;padding:.8em;overflow-x:auto;font-size:.85em}.note{color:#666;font-size:.9em}"""


def _require_matplotlib():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ModuleNotFoundError:
        raise InputError("graspkit report draws its plots with matplotlib (pip install 'graspkit[report]')") from None
    return plt


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")



def _png(image) -> bytes:
    buf = io.BytesIO()
    image.save(buf, format="PNG")
    return buf.getvalue()


def convergence_png(validation) -> bytes:
    """The convergence plot: each case's and variable's error |sim - pred| against amplitude on
    log-log axes (a colour per variable, a marker per case, both in the legend), whose slope is
    the order the text prints, and the expected slope 2 beside them."""
    plt = _require_matplotlib()
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=110)
    series = validation.error_series()
    names = sorted({v for _, v, _, _ in series})
    cases = list(dict.fromkeys(c for c, _, _, _ in series))
    colors = {v: plt.cm.tab10(i % 10) for i, v in enumerate(names)}
    markers = {c: "os^vD<>ph*"[i % 10] for i, c in enumerate(cases)}
    for case, v, a, e in series:
        ax.loglog(a, e, "-", marker=markers[case], color=colors[v], lw=1.2, ms=4, alpha=0.85)
    handles = [Line2D([], [], color=colors[v], lw=2, label=f"d{v}") for v in names]
    handles += [Line2D([], [], color="0.35", marker=markers[c], ls="none", label=c) for c in cases[:10]]
    if series:
        top = max(e.max() for *_, e in series)
        amax = max(a.max() for _, _, a, _ in series)
        amin = min(a.min() for _, _, a, _ in series)
        a = np.array([amin, amax])
        ax.loglog(a, 3 * top * (a / amax) ** 2, "k--", lw=1.4)  # above every line, not over one
        handles.append(Line2D([], [], color="k", ls="--", label="slope 2 (expected)"))
    ax.set_xlabel("amplitude of the input")
    ax.set_ylabel("error |sim - pred| (each variable in its unit)")
    ax.set_title("validation: the error's slope is the order printed (2 expected)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(handles=handles, fontsize=7, ncol=3, loc="lower right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def _table(header: list[str], rows: list[list]) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows)
    top = f"<tr>{head}</tr>" if any(header) else ""
    return f"<table>{top}{body}</table>"


def _clean(v) -> np.ndarray:
    """``v`` with its rounding noise (below 1e-12 of its largest entry) shown as 0."""
    v = np.asarray(v, float)
    big = float(np.max(np.abs(v), initial=0.0))
    return np.where(np.abs(v) <= 1e-12 * big, 0.0, v)


def _vec(v, digits: int = 4) -> str:
    return "[" + ", ".join(f"{float(x):.{digits}g}" for x in np.ravel(_clean(v))) + "]"


def _compliance_table(C: np.ndarray, planar: bool) -> str:
    """C_g = du / dw as a table, rows du and columns dw by component, with their units."""
    names = ["x", "y", "rz"] if planar else ["x", "y", "z", "rx", "ry", "rz"]
    u = [f"d{n} [{'rad' if n.startswith('r') else 'm'}]" for n in names]
    w = [f"per d{'m' if n.startswith('r') else 'f'}{n[-1]} [{'N m' if n.startswith('r') else 'N'}]" for n in names]
    C = _clean(C)
    return _table([""] + w, [[u[i]] + [f"{x:.4g}" for x in row] for i, row in enumerate(C)])


#: each quality index: SynGrasp's function and what it tells, in one line
INDICES = {
    "min_singular_value_G": ("SGminSVG", "sigma_min(G): the least wrench the contacts resist per unit contact force; "
                                         "0 where G loses rank"),
    "isotropy_index": ("SGgraspIsotropyIndex", "sigma_min(G) / sigma_max(G): 1 where the contacts resist every wrench "
                                               "direction alike"),
    "distance_singular_configuration": ("SGdistSingularConfiguration", "sigma_min(H_O): 0 where the hand loses an "
                                                                       "object motion direction"),
    "manipulability_ellipsoid_volume": ("SGmanipEllipsoidVolume", "prod sigma(H_O): how much object motion a unit "
                                                                  "joint motion makes, over all directions"),
    "uniform_transformation": ("SGunifTransf", "sigma_max(H_O) / sigma_min(H_O): 1 where joint motion maps to object "
                                               "motion alike in every direction; inf at a singular configuration"),
}

ELLIPSOIDS = {
    "kinematic": "object motion per unit reference input, over the kinematic grasp displacements",
    "force": "object wrench per unit actuation force with the object held; unbounded: wrenches the structure holds",
    "compliance": "object displacement per unit load (C_g's eigenvalues)",
}


def _quality_html(q) -> str:
    """SynGrasp's indices as a table with their meanings, the ellipsoids, the grasp wrench space
    and SoftGrasp's classes in sentences, and what could not be computed."""
    out = []
    if q.indices is not None:
        rows = []
        for name, value in q.indices.to_dict().items():
            g_only = name in ("min_singular_value_G", "isotropy_index")  # of G alone: the same with synergies
            syn = getattr(q.synergy_space, name) if q.synergy_space is not None and not g_only else None
            rows.append([name.replace("_", " "), f"{value:.4g}", "" if syn is None else f"{syn:.4g}", *INDICES[name][::-1]])
        head = ["index", "hand (G, J)", "synergies (G, J S)" if q.synergy_space is not None else "", "what it tells",
                "SynGrasp"]
        out.append(_table(head, rows))
    rows = []
    for name, e in q.ellipsoids.items():
        axes = ", ".join(f"{a:.4g}" for a in e.semi_axes) or "none"
        unbounded = e.unbounded.shape[1] if e.unbounded is not None else 0
        rows.append([name, axes, unbounded, ELLIPSOIDS.get(name, "")])
    if rows:
        out.append(_table(["ellipsoid", "semi-axes", "unbounded axes", "what it tells"], rows))
    say = []
    if q.gws is not None:
        g = q.gws
        say.append(f"Grasp wrench space ({g.norm}, {g.edges} cone edges, torque scale {g.torque_scale:.3g} m): epsilon "
                   f"{g.epsilon:.4g} (the largest wrench of any direction the unit contact forces resist), volume "
                   f"{g.volume:.4g}; {'in' if g.force_closure else 'not in'} force closure.")
    flags = q.classification.flags()
    say.append("SoftGrasp's classes: " + ", ".join(f"{k} {'yes' if v else 'no'}" for k, v in flags.items()) + ".")
    out.append("<p>" + " ".join(html.escape(x) for x in say) + "</p>")
    if q.notes:
        out.append("<ul>" + "".join(f"<li class='note'>{html.escape(n)}</li>" for n in q.notes) + "</ul>")
    return "".join(out)


def _in_short(grasp, result, validation) -> str:
    """What the grasp is and what the analysis found, in a few sentences with their reasons."""
    dec, cf, fgm = result.decomposition, result.canonical, result.fgm
    models = sorted({c.model.replace("_", " ") for c in grasp.contacts})
    dims = {name: s.dim for name, s in dec.subspaces.items()}
    say = [f"A {'planar' if grasp.spec.planar else 'spatial'} grasp of the object by {len(grasp.contacts)} contacts "
           f"({', '.join(models)}) of a hand of {len(grasp.joints)} joints, actuated through "
           f"{' -> '.join(fgm.actuation.parts).replace('_', ' ')}; its reference input is d{cf.inputs[1]}."]
    say.append(f"With the load unchanged, the inputs reach an internal subspace of dimension {dims.get('internal', 0)}: "
               f"{dims.get('pure_squeeze', 0)} pure squeeze(s) (contact forces change, the object stays), "
               f"{dims.get('spurious_squeeze', 0)} spurious squeeze(s) (forces and object change together), "
               f"{dims.get('kinematic_grasp', 0)} kinematic grasp displacement(s) (the object moves, the forces stay)"
               + (f" and {dims['redundant_motions']} redundant motion(s) (only the hand moves)"
                  if dims.get("redundant_motions") else "") + "; "
               f"{dims.get('external_structural', 0)} load direction(s) are held by the structure alone, the actuation "
               "level fixed (external structural forces).")
    gws = result.quality.gws if result.quality is not None else None
    if gws is not None and gws.force_closure is not None:
        say.append(f"By its friction cones it is {'' if gws.force_closure else 'not '}in force closure "
                   f"(grasp wrench space epsilon {gws.epsilon:.3g}).")
    if validation is not None:
        verdict = validation.report().strip().splitlines()[-1].removeprefix("verdict: ")
        verdict = verdict.replace("marked above", "marked in the validation below")
        say.append(f"Replayed in simulation ({validation.mode} mode), {verdict}.")
    return "<p>" + " ".join(html.escape(x) for x in say) + "</p>"


def analysis_html(result) -> str:
    """The analysis as the report shows it (and a notebook displays an
    :class:`~graspkit.analysis.Analysis`): the FGM's summary, what the hand controls, the grasp
    compliance with units, and the subspaces."""
    from ..algebra.properties import MEANINGS, property_table

    dec, cf, fgm = result.decomposition, result.canonical, result.fgm
    summary = [["FGM", f"{fgm.shape[0]} x {fgm.shape[1]}, rank {dec.rank}"],
               ["inputs", ", ".join(f"d{n}" for n in cf.inputs)],
               ["cond(Phi_d*)", f"{cf.condition_number:.4g} (the canonical form's condition estimate: how much "
                                "the solution can amplify the FGM's rounding)"],
               ["solution space", dec.solution_space_dim]]
    subspaces = [[name, s.dim, getattr(dec.tasks.get(name), "description", "")] for name, s in dec.subspaces.items()]
    C = np.asarray(cf.grasp_compliance, float)
    props = [[p.name.replace("_", " "), p.maps, f"{p.value.shape[0]} x {p.value.shape[1]}", p.rank, MEANINGS[p.name]]
             for p in property_table(cf, dec)]
    return "".join([_table(["", ""], summary), "<h3>What the hand controls (eq. 19, Sec. 3.2)</h3>",
                    _table(["property", "map", "size", "rank", "what it tells"], props),
                    "<h3>Grasp compliance C_g = du / dw (the object's displacement per load)</h3>",
                    _compliance_table(C, C.shape == (3, 3)) if C.shape in ((3, 3), (6, 6)) else f"<p>{_vec(C)}</p>",
                    "<h3>Subspaces (Sec. 4)</h3>", _table(["subspace", "dimension", "definition"], subspaces)])


def write_report(out: str | Path, *, grasp, result, picture, strips: dict, validation=None, path_picture=None,
                 path_summary: str = "", notes=(), force: bool = False) -> Path:
    """Write the page. ``picture`` and the ``strips`` values ({subspace name: image}) and
    ``path_picture`` are PIL images; ``result`` is the :class:`graspkit.analysis.Analysis`."""
    out = Path(out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"{out}: a report is written as .html")
    if out.exists() and not force:
        raise InputError(f"{out} exists; refusing to overwrite it (pass --force)")
    check_writable(out)
    dec, fgm = result.decomposition, result.fgm
    parts = [f"<h1>graspkit report: {html.escape(Path(grasp.spec.path).name)}</h1>",
             f"<p class='note'>{datetime.date.today().isoformat()}; MJCF {html.escape(Path(grasp.spec.mjcf).name)}; "
             f"actuation {html.escape(' -> '.join(fgm.actuation.parts))}</p>",
             "<h2>In short</h2>", _in_short(grasp, result, validation),
             "<h2>The grasp</h2>", f"<img alt='the grasp' src='{_data_uri(_png(picture))}'>",
             "<p class='note'>Hand and object are drawn see-through, so that no arrow hides behind them.</p>"]
    rows = [[c.index, c.hand_body, c.hand_geom, c.object_geom, c.model, _vec(c.point), _vec(c.normal), _vec(c.preload),
             f"{c.friction[0]:g}"] for c in grasp.contacts]
    parts += ["<h2>Contacts</h2>", _table(["#", "hand body", "hand geom", "object geom", "model", "point [m]",
                                            "normal (into the object)", "preload fc0 [N]", "friction"], rows)]
    parts += ["<h2>Fundamental Grasp Matrix</h2>", analysis_html(result)]
    if strips:
        parts.append("<h2>Basis vectors of the subspaces</h2><p class='note'>Each picture: the hand and object moved "
                     "along one basis vector, the contact forces fc0 + alpha dfc (orange, ending on the contacts).</p>")
        for name, image in strips.items():
            from .render import STRIP_MOST

            dim = dec.subspaces[name].dim
            shown = "" if dim <= STRIP_MOST else f"; the first {STRIP_MOST} of its {dim} basis vectors shown"
            parts += [f"<h3>{html.escape(name)} (dim {dim}{shown})</h3>",
                      f"<div class='strip'><img alt='{html.escape(name)} basis' src='{_data_uri(_png(image))}'></div>"]
    if validation is not None:
        parts += ["<h2>Validation</h2>", f"<img alt='convergence plot' src='{_data_uri(convergence_png(validation))}'>",
                  f"<pre>{html.escape(validation.report())}</pre>"]
    if result.quality is not None:
        parts += ["<h2>Quality</h2>", _quality_html(result.quality)]
    if path_picture is not None:
        parts += ["<h2>A steered path (Sec. 5)</h2>", f"<p>{html.escape(path_summary)}</p>",
                  f"<div class='strip'><img alt='steered path' src='{_data_uri(_png(path_picture))}'></div>"]
    if notes:
        parts += ["<h2>Notes</h2><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in notes) + "</ul>"]
    page = (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>graspkit report</title>"
            f"<style>{REPORT_CSS}</style></head><body>{''.join(parts)}</body></html>")
    with atomic_path(out) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return out
