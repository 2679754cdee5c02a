"""The symbolic blocks in the notation of docs/guides/symbolic.md (and of the derivation of eq. 23):

    K_o = G K_c G^T - U_g                       object stiffness through the contacts
    V   = K_o^-1 G K_c J                        object motion per joint motion (dw = 0)
    P   = K_c (J - G^T V)                       contact force per joint motion
    U   = Q_j + J^T K_c J - (J^T K_c G^T - U_j) V   joint stiffness the grasp adds

:func:`name_shared` takes the common sub-expressions sympy's cse found and renames those that
*are* one of these (or its inverse, its negative, (U + K_q)^-1 or S^T U), deciding by value on random
matrices of a fixed size (two sets of them, so that a coincidence cannot pass); inside products
the run K_o^-1 G K_c J becomes V. The sub-expressions that are none of them keep their X names,
renumbered. sympy is imported here only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NAMES", "name_shared"]

NAMES = ("K_o", "V", "P", "U")
_SIZES = {"c": 7, "n_q": 5, "n_sigma": 2, "n_w": 3}  # generic sizes for deciding by value


def _named(blocks):
    """{name: (symbol, definition)} in terms of the block symbols and the names before it."""
    import sympy as sp

    G, Kc, J, Ug, Qj, Uj = (blocks[k] for k in ("G", "K_c", "J", "U_g", "Q_j", "U_j"))
    nw, nq, c = G.shape[0], J.shape[1], J.shape[0]
    Ko, V, P, U = (sp.MatrixSymbol("K_o", nw, nw), sp.MatrixSymbol("V", nw, nq), sp.MatrixSymbol("P", c, nq),
                   sp.MatrixSymbol("U", nq, nq))
    return {"K_o": (Ko, G * Kc * G.T - Ug), "V": (V, sp.Inverse(Ko) * G * Kc * J),
            "P": (P, Kc * (J - G.T * V)), "U": (U, Qj + J.T * Kc * J - (J.T * Kc * G.T - Uj) * V)}


def _fold(expr, run, V):
    """``expr`` with every product that holds the factors ``run`` in a row holding V there."""
    import sympy as sp

    def fold(e):
        args = list(e.args)
        for i in range(len(args) - len(run) + 1):
            if tuple(args[i : i + len(run)]) == run:
                return sp.MatMul(*args[:i], V, *args[i + len(run):]).doit()
        return e

    return expr.replace(lambda e: isinstance(e, sp.MatMul), fold)


def name_shared(defs: list, W: dict, R: dict, blocks: dict, evaluate) -> tuple[list, dict, dict]:
    """(definitions, W, R) of :meth:`SymbolicCanonical.shared_expressions` in the names of the
    module doc: the names used come first, defined, then the X's that are none of them."""
    import sympy as sp

    if any(k not in blocks for k in ("G", "K_c", "J", "U_g", "Q_j", "U_j")):
        return defs, W, R
    named = _named(blocks)
    Ko, V = named["K_o"][0], named["V"][0]
    run = (sp.Inverse(Ko), blocks["G"], blocks["K_c"], blocks["J"])
    trials = []
    for seed in (1, 2):  # two random points: an identity by value holds at both
        rng = np.random.default_rng(seed)
        values = {}
        for name, sym in blocks.items():
            shape = [_SIZES[str(d)] if not d.is_number else int(d) for d in sym.shape]
            values[name] = rng.normal(size=shape) + (3.0 * np.eye(shape[0]) if shape[0] == shape[1] else 0.0)
        for name, (sym, definition) in named.items():
            values[name] = evaluate(definition, values, _SIZES)
        trials.append(values)
    candidates = [(sp.Inverse(Ko), "K_o"), (Ko, "K_o"), (V, "V"), (named["P"][0], "P"), (named["U"][0], "U")]
    if "K_q" in blocks:
        candidates.append((sp.Inverse(named["U"][0] + blocks["K_q"]), "U"))
    if "S" in blocks:
        candidates.append((blocks["S"].T * named["U"][0], "U"))
    subs, kept, used = {}, [], set()
    for sym, expr in defs:
        expr = _fold(expr.xreplace(subs).doit(), run, V)
        got = [evaluate(expr, values, _SIZES) for values in trials]
        for cand, name in candidates:
            ref = [evaluate(cand, values, _SIZES) for values in trials]
            sign = next((s for s in (1.0, -1.0) if all(np.shape(r) == np.shape(g) and
                                                      np.allclose(g, s * r, rtol=1e-9, atol=1e-12) for g, r in zip(got, ref))), None)
            if sign is not None:
                subs[sym] = cand if sign > 0 else -cand
                used.add(name)
                break
        else:
            kept.append((sym, expr))
            for values, g in zip(trials, got):
                values[str(sym)] = g
    if not used:
        return defs, W, R
    used |= {"V", "K_o"} if used & {"P", "U", "V"} else set()
    renumber = {old: (sp.MatrixSymbol(f"X{i}", *old.shape) if isinstance(old, sp.MatrixExpr) else sp.Symbol(f"X{i}"))
                for i, (old, _) in enumerate(kept, start=1)}

    def final(e):
        return _fold(e.xreplace(subs).doit(), run, V).xreplace(renumber)

    W, R = {k: final(v) for k, v in W.items()}, {k: final(v) for k, v in R.items()}
    kept = [(renumber[sym], expr.xreplace(renumber)) for sym, expr in kept]
    needed = set().union(*(e.free_symbols for e in (*W.values(), *R.values())))
    for sym, expr in reversed(kept):  # a definition that only a replaced one used goes too
        if sym in needed:
            needed |= expr.free_symbols
    kept = [(sym, expr) for sym, expr in kept if sym in needed]
    again = {old: (sp.MatrixSymbol(f"X{i}", *old.shape) if isinstance(old, sp.MatrixExpr) else sp.Symbol(f"X{i}"))
             for i, (old, _) in enumerate(kept, start=1)}
    out = [(named[n][0], named[n][1]) for n in NAMES if n in used]
    out += [(again[sym], expr.xreplace(again)) for sym, expr in kept]
    return out, {k: v.xreplace(again) for k, v in W.items()}, {k: v.xreplace(again) for k, v in R.items()}
