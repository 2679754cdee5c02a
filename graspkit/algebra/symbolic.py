"""Symbolic GEROME-B: the blocks of the cFGM as expressions in G, J, S and the stiffnesses.

Algorithm 1 runs on the FGM of eq. (14) with non-commuting block symbols (sympy matrix
symbols of symbolic sizes c, #q, #sigma, #w): G, J, K_c, Q_j, U_j, U_g, K_q, S, Sigma and
K_sigma; or on the FGM of another actuation chain (:mod:`graspkit.model.actuation`), whose
equations are the same recipes the numeric FGM is assembled from (an adaptive synergy brings
R, K_t and K_e, with #sigma its tendons). It is the same elimination as the numeric GEROME-B (:func:`graspkit.algebra.gerome.eliminate`),
with Delta = Phi_hh^-1 kept as a symbolic inverse. A block is a valid pivot (Definition 1) when
it is square and not structurally zero; the stiffnesses, and the Schur complements the
elimination meets, are taken to be invertible, as they are for a grasp with a canonical form.
:class:`~graspkit.errors.NoPivotError` is raised when no block qualifies.

Each W and R block of eq. (19) comes back as an expression, printable as text or LaTeX, and
evaluable for given matrices (:func:`evaluate`). sympy is imported here only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.actuation import OPTIONAL_PARAMETERS, PARAMETERS, actuation, pivot_order
from .canonical import check_inputs
from .gerome import eliminate

__all__ = ["SYMBOLS", "symbols", "symbolic_fgm", "SymbolicCanonical", "symbolic_gerome_b", "evaluate"]

#: the names of the block symbols, as printed
SYMBOLS = tuple(symbol for name, (symbol, _, _) in PARAMETERS.items() if name not in OPTIONAL_PARAMETERS)


def symbols(act=None):
    """(sizes, blocks): the size symbols by variable and the block symbols by printed name
    (every parameter of :data:`graspkit.model.actuation.PARAMETERS`)."""
    import sympy as sp

    act = actuation(act) if act is not None else actuation()
    keys = _size_keys()
    sizes = {v: keys[k] for v, k in act.variables}
    blocks = {symbol: sp.MatrixSymbol(symbol, keys[r], keys[c]) for name, (symbol, (r, c), _) in PARAMETERS.items()
              if name not in OPTIONAL_PARAMETERS}
    return sizes, blocks


def _size_keys():
    import sympy as sp

    return dict(zip(("fc", "q", "sigma", "w"), sp.symbols("c n_q n_sigma n_w", integer=True, positive=True)))


def symbolic_fgm(act=None):
    """The FGM (eq. 14 by default, or that of the actuation chain ``act``) as a table
    {(equation, variable): block expression or None (zero)}."""
    import sympy as sp

    act = actuation(act) if act is not None else actuation()
    _, blocks = symbols(act)
    params = {name: blocks[symbol] for name, (symbol, _, _) in PARAMETERS.items() if name not in OPTIONAL_PARAMETERS}
    keys = _size_keys()
    eye = lambda key: sp.Identity(keys[key])  # noqa: E731
    table = {(e, v): None for e in act.equation_names for v in act.variable_names}
    for e in act.equations:
        for variable, recipe in e.terms:
            term = recipe(params, eye)
            if term is None:  # an optional parameter (rolling contacts' Q_g): not in the paper's model
                continue
            old = table[e.name, variable]
            table[e.name, variable] = term if old is None else (old + term).doit()
    return table


class SymbolicBlocks:
    """The block algebra of the symbolic GEROME-B (sympy matrix expressions)."""

    @staticmethod
    def valid_pivot(block) -> bool:
        import sympy as sp

        if block is None or isinstance(block, sp.ZeroMatrix):
            return False
        rows, cols = block.shape
        return sp.simplify(rows - cols) == 0

    @staticmethod
    def left_inverse(block):
        import sympy as sp

        if isinstance(block, sp.Identity):
            return lambda X: X
        inverse = block.I
        return lambda X: (inverse * X).doit()

    @staticmethod
    def product(L, X):
        return (L * X).doit()

    @staticmethod
    def subtract(A, B):
        return (-B).doit() if A is None else (A - B).doit()

    @staticmethod
    def identity(block):
        import sympy as sp

        return sp.Identity(block.shape[0])


@dataclass(frozen=True)
class SymbolicCanonical:
    """The blocks of eq. (19) as expressions: ``W[x]`` for the first input, ``R[x]`` for the
    second (dx = -(W[x] d(first) + R[x] d(second)))."""

    inputs: tuple[str, str]
    W: dict
    R: dict
    pivots: tuple[tuple[str, str], ...]
    actuation: tuple[str, ...] = ()

    def text(self, *, latex: bool = False) -> dict:
        """Every block written out in full: {"W": {x: text}, "R": {x: text}}."""
        import sympy as sp

        show = sp.latex if latex else sp.sstr
        return {"W": {k: show(v) for k, v in self.W.items()}, "R": {k: show(v) for k, v in self.R.items()}}

    def shared_expressions(self, *, named: bool = True) -> tuple[list, dict, dict]:
        """(definitions [(name, expression)], W, R): the blocks in terms of their common
        sub-expressions, each named once: with ``named``, those that are docs/guides/symbolic.md's K_o, V, P,
        U (:mod:`graspkit.algebra.symbolic_names`) by those names, the others X1, X2, ... (a bare
        transpose is not named)."""
        import sympy as sp

        keys = [("W", k) for k in self.W] + [("R", k) for k in self.R]
        exprs = [self.W[k] if t == "W" else self.R[k] for t, k in keys]
        pairs, reduced = sp.cse(exprs, symbols=(sp.Symbol(f"_cse{i}") for i in range(1, 10_000)))
        trivial, define = {}, []
        for sym, expr in pairs:  # a name for G.T buys nothing: put the transposes back
            expr = expr.xreplace(trivial)
            if isinstance(expr, (sp.Transpose, sp.MatrixSymbol)):
                trivial[sym] = expr
            else:
                define.append((sym, expr))
        renumber = {old: (sp.MatrixSymbol(f"X{i}", *old.shape) if isinstance(old, sp.MatrixExpr) else sp.Symbol(f"X{i}"))
                    for i, (old, _) in enumerate(define, start=1)}
        defs = [(renumber[sym], expr.xreplace(trivial).xreplace(renumber)) for sym, expr in define]
        out = {"W": {}, "R": {}}
        for (t, k), expr in zip(keys, reduced):
            out[t][k] = expr.xreplace(trivial).xreplace(renumber)
        if not named:
            return defs, out["W"], out["R"]
        from .symbolic_names import name_shared

        _, blocks = symbols(self.actuation or None)
        return name_shared(defs, out["W"], out["R"], blocks, evaluate)

    def shared(self, *, latex: bool = False) -> dict:
        """:meth:`shared_expressions` as text: {"define": {name: text}, "W": {...}, "R": {...}}."""
        import sympy as sp

        show = sp.latex if latex else sp.sstr
        defs, W, R = self.shared_expressions()
        return {"define": {str(k): show(v) for k, v in defs}, "W": {k: show(v) for k, v in W.items()},
                "R": {k: show(v) for k, v in R.items()}}

    @property
    def controllable_internal_forces(self):
        """R_f."""
        return self.R["fc"]

    @property
    def grasp_compliance(self):
        """C_g = -W_u (for the inputs dw and the reference)."""
        return (-self.W["u"]).doit()


def symbolic_gerome_b(*, inputs=None, pivots=None, actuation_parts=None, progress=None) -> SymbolicCanonical:
    """Algorithm 1 on the symbolic FGM of the actuation chain ``actuation_parts`` (default: the
    soft synergy); the pivots follow Definition 1 (see the module doc). ``progress(line)`` hears
    of each pivot as sympy works on it."""
    import sympy as sp

    act = actuation(actuation_parts) if actuation_parts is not None else actuation()
    inputs = check_inputs(inputs, act)
    sizes, _ = symbols(act)
    blocks = symbolic_fgm(act)
    dependent = tuple(v for v in act.variable_names if v not in inputs)
    prefs = tuple(pivots) if pivots is not None else pivot_order(act, inputs)
    report = None if progress is None else (lambda k, n, pv: progress(f"symbolic GEROME-B: pivot {k}/{n} ({pv[0]}/{pv[1]})"))
    used = eliminate(blocks, act.equation_names, act.variable_names, dependent, prefs, SymbolicBlocks, report)
    row_of = {v: e for e, v in used}

    def block(x, i):
        b = blocks[row_of[x], i]
        return sp.ZeroMatrix(sizes[x], sizes[i]) if b is None else b

    W = {x: block(x, inputs[0]) for x in dependent}
    R = {x: block(x, inputs[1]) for x in dependent}
    return SymbolicCanonical(inputs, W, R, tuple(used), act.parts)


def evaluate(expr, values: dict, sizes: dict | None = None) -> np.ndarray:
    """The numeric value of a block expression for matrices ``values`` (by symbol name); the
    size symbols are read off the matrices, or given in ``sizes`` (by symbol name)."""
    import sympy as sp

    known = dict(sizes or {})
    _, blocks = symbols()
    for name, sym in blocks.items():
        if name in values:
            for dim, n in zip(sym.shape, np.shape(values[name])):
                known.setdefault(str(dim), n)

    def dim(d):
        return int(d) if d.is_number else known[str(d)]

    def ev(e):
        if isinstance(e, sp.MatrixSymbol):
            return np.asarray(values[e.name], dtype=float)
        if isinstance(e, sp.Identity):
            return np.eye(dim(e.shape[0]))
        if isinstance(e, sp.ZeroMatrix):
            return np.zeros((dim(e.shape[0]), dim(e.shape[1])))
        if isinstance(e, sp.Transpose):
            return ev(e.arg).T
        if isinstance(e, sp.Inverse):
            return np.linalg.inv(ev(e.arg))
        if isinstance(e, sp.MatPow):
            return np.linalg.matrix_power(ev(e.base), int(e.exp))
        if isinstance(e, sp.MatMul):
            out = 1.0
            for a in e.args:
                out = out @ ev(a) if isinstance(out, np.ndarray) and isinstance(a, sp.MatrixExpr) else out * ev(a)
            return out
        if isinstance(e, sp.MatAdd):
            return sum(ev(a) for a in e.args)
        if e.is_number:
            return float(e)
        raise TypeError(f"cannot evaluate {type(e).__name__}: {e}")

    return ev(expr)
