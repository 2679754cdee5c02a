"""The whole quasi-static analysis of one grasp model, and its report.

:func:`analyze` chains the stages (FGM -> canonical form -> decomposition -> response);
:class:`Analysis` holds every result with its certificates and renders them as text
(:meth:`Analysis.report`) or as a JSON-ready document (:meth:`Analysis.to_dict`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ._threads import one_blas_thread
from .algebra.canonical import CanonicalForm, canonical_form, check_inputs
from .algebra.properties import _properties, property_table
from .algebra.decomposition import Decomposition, decompose
from .algebra.fgm import FGM, assemble_fgm
from .algebra.gerome import gerome_b
from .algebra.linalg import DEFAULT_RTOL
from .errors import InputError
from .model.grasp_model import GraspModel

if TYPE_CHECKING:  # the quality stage (scipy.spatial's qhull) is imported only when asked for
    from .quality.summary import GraspQuality

__all__ = ["Analysis", "analyze", "METHODS"]

METHODS = ("lu", "gerome-b")


@dataclass(frozen=True)
class Analysis:
    """Results of :func:`analyze`. ``response`` is None when no input was given."""

    model: GraspModel
    fgm: FGM
    canonical: CanonicalForm
    decomposition: Decomposition
    given: dict[str, np.ndarray] = field(default_factory=dict)
    response: dict[str, np.ndarray] | None = None
    source: str | None = None
    extra: dict = field(default_factory=dict)
    #: quality indices, ellipsoids, grasp wrench space and classification (graspkit.quality)
    quality: GraspQuality | None = None

    # --- JSON ------------------------------------------------------------------------------
    def _repr_html_(self) -> str:
        """In a notebook: the analysis as the report's section shows it."""
        from .io.report import analysis_html

        return "<h3>graspkit analysis</h3>" + analysis_html(self)

    def to_dict(self) -> dict:
        cf, dec = self.canonical, self.decomposition
        doc: dict = {"source": self.source, "actuation": list(self.fgm.actuation.parts), "sizes": dict(self.model.sizes)}
        doc["n_contacts"] = self.model.n_contacts
        doc["contact_sizes"] = list(self.model.contact_sizes)
        doc.update({k: v for k, v in self.extra.items() if k != "report_lines"})
        doc["fgm"] = {
            "rows": self.fgm.shape[0],
            "cols": self.fgm.shape[1],
            "rank": dec.rank,
            "full_row_rank": dec.rank == self.fgm.shape[0],
            "row_blocks": dict(zip(self.fgm.rows.names, self.fgm.rows.sizes)),
            "col_blocks": dict(zip(self.fgm.cols.names, self.fgm.cols.sizes)),
        }
        doc["tolerances"] = dec.tolerances
        doc["solution_space_dim"] = dec.solution_space_dim
        doc["subspaces"] = {
            name: {
                "dim": s.dim,
                "condition_number": s.condition,
                "basis_form": s.form,
                "zero": list(s.zero),
                "nonzero": list(s.nonzero),
                "basis": {k: _rows(v) for k, v in s.blocks().items()},
            }
            for name, s in dec.subspaces.items()
        }
        doc["canonical"] = {
            "inputs": list(cf.inputs),
            "method": cf.method,
            "condition_number": cf.condition_number,
            "residual": cf.residual,
            "W": {k: _rows(v) for k, v in cf.W.items()},
            "R": {k: _rows(v) for k, v in cf.R.items()},
        }
        doc["grasp_compliance"] = _rows(cf.grasp_compliance) if cf.inputs[0] == "w" else None
        doc["properties"] = {name: _rows(value) for name, value in _properties(cf).items()}
        if self.quality is not None:
            doc["quality"] = self.quality.to_dict()
            doc["classification"] = self.quality.classification.to_dict()
        if self.response is not None:
            doc["input"] = {k: v.tolist() for k, v in self.given.items()}
            doc["response"] = {k: v.tolist() for k, v in self.response.items()}
        return doc

    # --- text ------------------------------------------------------------------------------
    def report(self) -> str:
        cf, dec, sz = self.canonical, self.decomposition, self.model.sizes
        out: list[str] = []
        add = out.append
        add(f"graspkit analysis{f' of {self.source}' if self.source else ''}")
        act = self.fgm.actuation
        add("sizes: " + "  ".join(f"#{k}={v}" for k, v in sz.items()) + f"  ({self.model.n_contacts} contacts)")
        add(f"actuation: {act.describe()} (reference input d{act.reference}, actuation force d{act.force})")
        for line in self.extra.get("report_lines", []):
            add(line)
        r, c = self.fgm.shape
        rank_note = "full row rank" if dec.rank == r else f"RANK DEFICIENT by {r - dec.rank}"
        tol = dec.tolerances
        add(f"FGM (eq. 14): {r} x {c}, rank {dec.rank} ({rank_note})")
        if tol["nullspace"] == "SVD":
            rank_how = (f"rank {tol['rank_tolerance']:.2e} on the equilibrated FGM (smallest kept singular value "
                        f"{_g(tol['sigma_min_kept'])})")
        elif tol["nullspace"] == "exact":
            rank_how = "nullspace in exact rational arithmetic (sympy)"
        else:
            rank_how = f"nullspace from the {tol['nullspace']}"
        add(f"  tolerances: rtol {tol['rtol']:.1e}, {rank_how}, RREF pivots {tol['rref_tolerance']:.2e} [{tol['method']}]")
        add(f"solution space: dim {dec.solution_space_dim} (#w + #{act.reference} = {sz['w'] + sz[act.reference]})")
        add("subspaces (Sec. 4.1):")
        for name, s in dec.subspaces.items():
            desc = dec.tasks[name].description if name in dec.tasks else ""
            add(f"  {name.replace('_', ' '):22s} {s.dim:3d}   {desc}")
        inputs = ", ".join("d" + i for i in cf.inputs)
        cond = f"cond(Phi_d*) {cf.condition_number:.3g}, " if cf.condition_number is not None else ""
        add(f"canonical form (eq. 19), inputs {inputs} [{cf.method}]: {cond}residual {cf.residual:.1e}")
        add("  (each property as the physical map: the output per unit input, at the other input held; the raw W and "
            "R blocks of eq. 19 are in --json under canonical)")
        for p in property_table(cf, dec):
            add(f"  {p.name.replace('_', ' ')}: {p.maps}, {p.value.shape[0]}x{p.value.shape[1]}, "
                f"rank {p.rank} (tolerance {p.tolerance:.1e}):")
            add(_indent(_fmt(p.value)))
        if self.quality is not None:
            out.extend(self.quality.report_lines())
        if self.response is not None:
            given = ", ".join(f"d{k} = {_fmt(v)}" for k, v in self.given.items()) or "zero"
            add(f"response (eq. 18) to {given}:")
            floor = dec.tolerances["rtol"] * max((float(np.max(np.abs(v))) for v in self.response.values() if v.size), default=0.0)
            for k, v in self.response.items():
                lead = f"  d{k:8s}= "
                add(lead + _fmt(np.where(np.abs(v) <= floor, 0.0, v), lead))
        return "\n".join(out)


def _rows(a: np.ndarray) -> list:
    return np.asarray(a, dtype=float).tolist()


def _g(x) -> str:
    return "n/a" if x is None else f"{x:.3g}"


def _fmt(a: np.ndarray, prefix: str = "") -> str:
    """Four significant digits per entry, columns aligned; entries below 1e-12 of the largest
    (rounding) as 0; a long vector wrapped with its lines indented under the first (``prefix``
    is what stands before it)."""
    a = np.asarray(a, dtype=float)
    a = np.where(np.abs(a) < 1e-12 * max(float(np.max(np.abs(a))) if a.size else 0.0, 1e-300), 0.0, a) + 0.0
    cells = np.vectorize(lambda x: "0" if x == 0 else f"{x:.4g}", otypes=[object])(a) if a.size else np.array([])
    width = max((len(c) for c in cells.ravel()), default=1)
    if a.ndim == 2:
        return "\n".join("[" + " ".join(c.rjust(width) for c in row) + "]" for row in cells)
    items, lines, line = [c.rjust(width) for c in cells.ravel()], [], "["
    for k, item in enumerate(items):
        if len(prefix) + len(line) + len(item) + 1 > 110 and line != "[":
            lines.append(line)
            line = " "
        line += ("" if line in ("[", " ") else " ") + item
    lines.append(line + "]")
    return ("\n" + " " * len(prefix)).join(lines)


def _indent(text: str, pad: str = "    ") -> str:
    return "\n".join(pad + line for line in text.splitlines())


def analyze(
    model: GraspModel,
    *,
    inputs=None,
    values: Mapping[str, object] | None = None,
    rtol: float = DEFAULT_RTOL,
    exact: bool = False,
    method: str = "lu",
    source: str | None = None,
    extra: dict | None = None,
    quality: bool = False,
    cones=None,
    length: float | None = None,
) -> Analysis:
    """Run FGM, canonical form (``method`` "lu" or "gerome-b") and decomposition on ``model``.

    ``inputs`` defaults to dw and the actuation's reference (dsigma_r for the soft synergy).
    ``values`` maps input names (``w``/``u`` and the reference or the actuation force, e.g.
    ``sigma_r``/``eta``, with or without a leading ``d``) to vectors; when given, the response
    of eq. (18) is computed and an input choice that includes them is used (e.g. ``du`` makes u
    an input). A missing input is zero. With ``quality`` the result carries the quality measures
    (:func:`graspkit.quality.assess`); ``cones`` (the contacts'
    :class:`~graspkit.model.friction.FrictionCones`) and ``length`` (the torque scale [m]) feed
    their grasp wrench space.
    """
    if method not in METHODS:
        raise InputError(f"method {method!r} is unknown; expected one of {', '.join(METHODS)}")
    with one_blas_thread():  # small dense algebra: one BLAS thread is fastest (graspkit._threads)
        return _analyze(model, inputs, values, rtol, exact, method, source, extra, quality, cones, length)


def _analyze(model, inputs, values, rtol, exact, method, source, extra, quality, cones, length) -> Analysis:
    act = model.actuation
    firsts, seconds = act.input_choices
    names = (*firsts, *seconds)
    given = {(key[1:] if key[:1] == "d" and key[1:] in names else key): v for key, v in (values or {}).items()}
    inputs = list(check_inputs(inputs, act))
    for name in given:
        if name in firsts:
            inputs[0] = name
        elif name in seconds:
            inputs[1] = name
        else:
            shown = name if name[:1] == "d" else f"d{name}"
            raise InputError(
                f"{shown} cannot be an input; the inputs are d{firsts[0]} or d{firsts[1]}, and d{seconds[0]} or "
                f"d{seconds[1]} (actuation {act.describe()})"
            )
    if all(n in given for n in firsts) or all(n in given for n in seconds):
        raise InputError(
            f"give d{firsts[0]} or d{firsts[1]}, and d{seconds[0]} or d{seconds[1]}, not both of a pair (footnote 5)"
        )
    fgm = assemble_fgm(model)
    solve = canonical_form if method == "lu" else gerome_b
    cf = solve(fgm, inputs=tuple(inputs))
    dec = decompose(fgm, rtol=rtol, exact=exact, canonical=cf if cf.condition_number is not None else None)
    response = None
    vectors = {}
    if given:
        for name, value in given.items():
            v = np.asarray(value, dtype=float).ravel()
            if v.size != model.sizes[name]:
                raise InputError(f"d{name} has {v.size} entries; expected #{name} = {model.sizes[name]}")
            if not np.all(np.isfinite(v)):
                raise InputError(f"d{name} has non-finite entries; expected finite values")
            vectors[name] = v
        response = cf.response(vectors)
    if quality:
        from .quality.summary import assess

        measures = assess(model, cf, dec, cones=cones, length=length)
    else:
        measures = None
    return Analysis(model, fgm, cf, dec, vectors, response, source, dict(extra or {}), measures)
