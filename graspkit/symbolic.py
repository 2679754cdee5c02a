"""Symbolic GEROME-B: the blocks of the cFGM as expressions in G, J, S and the stiffnesses.

Algorithm 1 runs on the FGM of eq. (14) with non-commuting block symbols (sympy matrix
symbols of symbolic sizes c, #q, #sigma, #w): G, J, K_c, Q_j, U_j, U_g, K_q, S, Sigma and
K_sigma. It is the same elimination as the numeric GEROME-B (:func:`graspkit.gerome.eliminate`),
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

from .canonical import DEFAULT_INPUTS, check_inputs
from .fgm import EQUATIONS, VARIABLES
from .gerome import eliminate, pivot_preferences

__all__ = ["SYMBOLS", "symbols", "symbolic_fgm", "SymbolicCanonical", "symbolic_gerome_b", "evaluate"]

#: the names of the block symbols, as printed
SYMBOLS = ("G", "J", "K_c", "Q_j", "U_j", "U_g", "K_q", "S", "Sigma", "K_sigma")


def symbols():
    """(sizes, blocks): the size symbols by variable and the block symbols by name."""
    import sympy as sp

    c, q, s, w = sp.symbols("c n_q n_sigma n_w", integer=True, positive=True)
    sizes = {"fc": c, "tau": q, "eta": s, "u": w, "q": q, "sigma": s, "w": w, "sigma_r": s}
    M = sp.MatrixSymbol
    blocks = {
        "G": M("G", w, c), "J": M("J", c, q), "K_c": M("K_c", c, c), "Q_j": M("Q_j", q, q),
        "U_j": M("U_j", q, w), "U_g": M("U_g", w, w), "K_q": M("K_q", q, q), "S": M("S", q, s),
        "Sigma": M("Sigma", s, s), "K_sigma": M("K_sigma", s, s),
    }
    return sizes, blocks


def symbolic_fgm():
    """Eq. (14) as a table {(equation, variable): block expression or None (zero)}."""
    import sympy as sp

    sizes, b = symbols()
    I = sp.Identity  # noqa: E741 - the paper's symbol
    G, J, Kc, Kq, Ks, S = b["G"], b["J"], b["K_c"], b["K_q"], b["K_sigma"], b["S"]
    table = {(e, v): None for e in EQUATIONS for v in VARIABLES}
    entries = {
        ("object_equilibrium", "fc"): G, ("object_equilibrium", "u"): b["U_g"],
        ("object_equilibrium", "w"): I(sizes["w"]),
        ("hand_equilibrium", "fc"): -J.T, ("hand_equilibrium", "tau"): I(sizes["q"]),
        ("hand_equilibrium", "u"): -b["U_j"], ("hand_equilibrium", "q"): -b["Q_j"],
        ("contact_law", "fc"): I(sizes["fc"]), ("contact_law", "u"): Kc * G.T, ("contact_law", "q"): -Kc * J,
        ("joint_elasticity", "tau"): I(sizes["q"]), ("joint_elasticity", "q"): Kq,
        ("joint_elasticity", "sigma"): -Kq * S,
        ("synergy_equilibrium", "tau"): -S.T, ("synergy_equilibrium", "eta"): I(sizes["sigma"]),
        ("synergy_equilibrium", "sigma"): -b["Sigma"],
        ("synergy_elasticity", "eta"): I(sizes["sigma"]), ("synergy_elasticity", "sigma"): Ks,
        ("synergy_elasticity", "sigma_r"): -Ks,
    }
    table.update(entries)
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

    def text(self, *, latex: bool = False) -> dict:
        import sympy as sp

        show = sp.latex if latex else sp.sstr
        return {"W": {k: show(v) for k, v in self.W.items()}, "R": {k: show(v) for k, v in self.R.items()}}

    @property
    def controllable_internal_forces(self):
        """R_f."""
        return self.R["fc"]

    @property
    def grasp_compliance(self):
        """C_g = -W_u (for the inputs dw, dsigma_r)."""
        return (-self.W["u"]).doit()


def symbolic_gerome_b(*, inputs=DEFAULT_INPUTS, pivots=None) -> SymbolicCanonical:
    """Algorithm 1 on the symbolic FGM; the pivots follow Definition 1 (see the module doc)."""
    import sympy as sp

    inputs = check_inputs(inputs)
    sizes, _ = symbols()
    blocks = symbolic_fgm()
    dependent = tuple(v for v in VARIABLES if v not in inputs)
    prefs = tuple(pivots) if pivots is not None else pivot_preferences(inputs)
    used = eliminate(blocks, EQUATIONS, VARIABLES, dependent, prefs, SymbolicBlocks)
    row_of = {v: e for e, v in used}

    def block(x, i):
        b = blocks[row_of[x], i]
        return sp.ZeroMatrix(sizes[x], sizes[i]) if b is None else b

    W = {x: block(x, inputs[0]) for x in dependent}
    R = {x: block(x, inputs[1]) for x in dependent}
    return SymbolicCanonical(inputs, W, R, tuple(used))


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
