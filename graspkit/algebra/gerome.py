"""GEROME-B: Gauss elimination on the block-partitioned FGM (Sec. 3.3, Algorithm 1).

The three elementary operations of eq. (22) act on whole row blocks: exchange, left
multiplication of a block row by a full-rank Delta, and addition of Lambda times a block row to
another. A *pivot* (Definition 1) is a square, full-rank block, the only pivot in its row and
column, and not a coefficient of an input variable. For the default inputs the pivots are those
of the reordered FGM of eq. (23)::

    contact_law/fc, hand_equilibrium/tau, synergy_equilibrium/eta,
    object_equilibrium/u, joint_elasticity/q, synergy_elasticity/sigma

For each pivot h: Delta = Phi_hh^-1 scales its row (step i), then every other row k subtracts
Phi_kh times it (step ii). The blocks met along the way are the current ones: the u pivot is
U_g - G K_c G^T after the fc step, as eq. (23) shows. When a preferred pivot is not full rank at
its turn, another block that satisfies Definition 1 is taken; when none does,
:class:`NoPivotError` names the equations left.

The result equals the direct canonical form (:func:`graspkit.algebra.canonical.canonical_form`); the
block structure is what the symbolic form of the cFGM is read from.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..errors import NoPivotError
from ..model.actuation import actuation, pivot_order
from .canonical import CanonicalForm, check_inputs, residual_of, split_columns
from .fgm import FGM

__all__ = ["DEFAULT_PIVOTS", "pivot_preferences", "eliminate", "NumericBlocks", "gerome_b"]

DEFAULT_PIVOTS: tuple[tuple[str, str], ...] = (
    ("contact_law", "fc"),
    ("hand_equilibrium", "tau"),
    ("synergy_equilibrium", "eta"),
    ("object_equilibrium", "u"),
    ("joint_elasticity", "q"),
    ("synergy_elasticity", "sigma"),
)


def pivot_preferences(inputs=None, act=None) -> tuple[tuple[str, str], ...]:
    """The pivots tried first, in order, for an input choice (footnote 5) and an actuation
    chain (default: the soft synergy, whose order is :data:`DEFAULT_PIVOTS` for dw, dsigma_r);
    see :func:`graspkit.model.actuation.pivot_order`."""
    act = actuation() if act is None else actuation(act)
    return pivot_order(act, check_inputs(inputs, act))


def _full_rank(block) -> bool:
    if block is None or block.shape[0] != block.shape[1]:
        return False
    s = np.linalg.svd(block, compute_uv=False)
    return bool(s[-1] > max(block.shape) * np.finfo(float).eps * 1e3 * s[0])


class NumericBlocks:
    """The block algebra of the numeric GEROME-B: numpy blocks, LU solves for Delta."""

    @staticmethod
    def valid_pivot(block) -> bool:
        return _full_rank(block)

    @staticmethod
    def left_inverse(block):
        factor = scipy.linalg.lu_factor(block, check_finite=False)
        return lambda X: scipy.linalg.lu_solve(factor, X, check_finite=False)

    @staticmethod
    def product(L, X):
        return L @ X

    @staticmethod
    def subtract(A, B):
        return -B if A is None else A - B

    @staticmethod
    def identity(block):
        return np.eye(block.shape[0])


def eliminate(blocks: dict, rows, cols, dependent, prefs, algebra, progress=None):
    """Algorithm 1 on a table of blocks ``{(equation, variable): block or None}`` (None: zero).

    For each pivot h (Definition 1, chosen from ``prefs`` first): step (i) multiplies its block
    row by Delta = Phi_hh^-1, step (ii) subtracts Phi_kh times it from every other block row k.
    ``algebra`` supplies the block operations (numeric or symbolic). Returns the pivots used, in
    order; ``blocks`` then holds the canonical form. ``progress(k, n, pivot)`` is told of each
    pivot before its elimination."""
    free_rows, free_cols = list(rows), list(dependent)
    used: list[tuple[str, str]] = []
    for _ in range(len(dependent)):
        pivot = _choose_pivot(blocks, prefs, free_rows, free_cols, algebra.valid_pivot)
        if pivot is None:
            raise NoPivotError(
                "GEROME-B found no valid pivot (Definition 1: a square full-rank block, alone in its row "
                f"and column, not a coefficient of an input) for equations {', '.join(free_rows)} and "
                f"variables {', '.join(free_cols)}; pivots so far: "
                + (", ".join(f"{e}/{v}" for e, v in used) or "none")
            )
        h, v = pivot
        free_rows.remove(h)
        free_cols.remove(v)
        used.append(pivot)
        if progress is not None:
            progress(len(used), len(dependent), pivot)
        apply_delta = algebra.left_inverse(blocks[h, v])  # step (i): M^2_hh(Delta)
        for j in cols:
            if blocks[h, j] is not None and j != v:
                blocks[h, j] = apply_delta(blocks[h, j])
        blocks[h, v] = algebra.identity(blocks[h, v])
        for k in rows:  # step (ii): M^3_kh(Lambda), Lambda = -Phi_kh
            lam = blocks[k, v] if k != h else None
            if lam is None:
                continue
            for j in cols:
                if j != v and blocks[h, j] is not None:
                    blocks[k, j] = algebra.subtract(blocks[k, j], algebra.product(lam, blocks[h, j]))
            blocks[k, v] = None
    return used


def gerome_b(fgm: FGM, *, inputs=None, pivots=None) -> CanonicalForm:
    """The canonical form of ``fgm`` by GEROME-B (Algorithm 1).

    ``pivots`` overrides the preferred pivot order (a sequence of (equation, variable) pairs).
    Returns a :class:`CanonicalForm` with ``method="gerome-b"`` and the pivots used.
    """
    inputs = check_inputs(inputs, fgm.actuation)
    dependent, independent = split_columns(fgm, inputs)
    rows, cols = fgm.rows.names, fgm.cols.names
    blocks: dict[tuple[str, str], np.ndarray | None] = {}
    for e in rows:
        for v in cols:
            b = np.array(fgm.block(e, v))
            blocks[e, v] = b if np.any(b) else None
    prefs = tuple(pivots) if pivots is not None else pivot_order(fgm.actuation, inputs)
    used = eliminate(blocks, rows, cols, dependent.names, prefs, NumericBlocks)
    row_of = {v: e for e, v in used}
    phi_i = np.zeros((dependent.total, independent.total))
    for x in dependent.names:
        for i in independent.names:
            b = blocks[row_of[x], i]
            if b is not None:
                phi_i[dependent.slice(x), independent.slice(i)] = b
    phi_i.setflags(write=False)
    return CanonicalForm(
        phi_i=phi_i,
        dependent=dependent,
        independent=independent,
        condition_number=None,
        residual=residual_of(fgm.columns(dependent.names), phi_i, fgm.columns(independent.names)),
        method="gerome-b",
        pivots=tuple(used),
    )


def _choose_pivot(blocks, prefs, free_rows, free_cols, valid):
    for e, v in prefs:
        if e in free_rows and v in free_cols and valid(blocks[e, v]):
            return e, v
    for e in free_rows:
        for v in free_cols:
            if valid(blocks[e, v]):
                return e, v
    return None
