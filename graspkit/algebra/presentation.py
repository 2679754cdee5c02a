"""How a subspace's basis is presented: recombined so that a lead block reads as a reduced
echelon form, as long as that costs no conditioning.

A basis spans its subspace whatever its form; the echelon form only makes it readable (each
vector a unit entry where the others have zeros, e.g. eq. 28's du_x = 1). Near a symmetry some
entries are genuinely tiny instead of zero, and an echelon pivot on such an entry would scale a
vector by its inverse: presenting never costs more than :data:`PRESENT_MAX_CONDITION` in the
normalized condition number.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.linalg import lapack

from .linalg import rref_transform

__all__ = ["PRESENT_RTOL", "PRESENT_MAX_CONDITION", "present", "normalized_condition"]

#: relative pivot tolerance of the presentation RREF (Subspace basis normalization)
PRESENT_RTOL = 1e-9
#: the largest normalized condition number a presented basis may have (else pivoted, orthonormal)
PRESENT_MAX_CONDITION = 1e4


def present(V: np.ndarray, idx: np.ndarray | slice) -> tuple[np.ndarray, float, str]:
    """The basis V (n, d) recombined so that its lead rows ``idx`` (indices or a slice) are in
    reduced echelon form, unless that costs conditioning: (basis, its normalized condition
    number, the form used: "echelon", "pivoted", "orthonormal" or "empty").

    Presenting never costs more than :data:`PRESENT_MAX_CONDITION` in the normalized
    condition number (columns scaled to unit norm): an echelon form whose pivot is a tiny
    entry (geometry a hair off a symmetry) is replaced by pivots chosen by column-pivoted QR
    on the lead block, and, should that fail too, by an orthonormal basis.
    """
    d = V.shape[1]
    if d == 0:
        return V, 1.0, "empty"
    if d == 1:
        return _present_vector(V, idx)
    block = V[idx].T
    # pivots at rounding-noise level would scale a vector by ~1e12: they are not pivots
    tol = PRESENT_RTOL * max(float(abs(block).max()), 1e-300)
    out, form = V @ rref_transform(block, tol=tol).T, "echelon"  # the same span: the transform is invertible
    condition = normalized_condition(out)
    if not condition <= PRESENT_MAX_CONDITION:
        out, form = _pivoted(V, block), "pivoted"
        condition = normalized_condition(out)
    if not condition <= PRESENT_MAX_CONDITION:
        out, form = np.linalg.qr(V / np.linalg.norm(V, axis=0))[0], "orthonormal"
        condition = normalized_condition(out)
    return _clean(out), condition, form


def _clean(out: np.ndarray) -> np.ndarray:
    """``out`` with entries below 1e-13 of their vector's largest set to exact zeros."""
    size = abs(out)
    out[size < 1e-13 * np.maximum(size.max(axis=0), 1e-300)] = 0.0
    return out


def _present_vector(V: np.ndarray, idx: np.ndarray | slice) -> tuple[np.ndarray, float, str]:
    """:func:`present` of one vector: the echelon form divides it by its first lead entry above
    the tolerance (none: the vector as it is); one non-zero vector is perfectly conditioned."""
    lead = V[idx, 0]
    size = abs(lead)
    top = float(size.max())
    first = int((size > PRESENT_RTOL * top).argmax()) if top > 0 else -1  # the first lead entry above it
    out = V / lead[first] if first >= 0 and top < np.inf else V.copy()
    return _clean(out), normalized_condition(out), "echelon"


def normalized_condition(B: np.ndarray) -> float:
    """cond(B) after scaling every column to unit norm (1 for an orthonormal basis)."""
    if B.shape[1] == 1:  # one column: 1 unless it is zero or not finite
        norm = float(np.sqrt(B[:, 0] @ B[:, 0]))
        return 1.0 if 0 < norm < np.inf else float("inf")
    gram = B.T @ B  # d x d, d small; its diagonal is inf or nan where a column is not finite
    sq = gram.diagonal()
    if not (sq.min() > 0 and sq.max() < np.inf):
        return float("inf")
    inv = 1.0 / np.sqrt(sq)
    lam = lapack.dsyev(gram * inv[:, None] * inv[None, :], compute_v=0)[0]  # ascending
    if lam[0] > 1e-8 * lam[-1]:  # resolved this way to ~1e-8 relative
        return float(np.sqrt(lam[-1] / lam[0]))
    s = np.linalg.svd(B * inv, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def _pivoted(V: np.ndarray, block: np.ndarray) -> np.ndarray:
    """V recombined so that lead entries chosen by column-pivoted QR of ``block`` (d, lead) are
    an identity: the best-conditioned pivots the lead block has; vectors beyond its rank have a
    zero lead block."""
    d = V.shape[1]
    _, r, perm = scipy.linalg.qr(block, pivoting=True, mode="economic")
    diag = np.abs(np.diag(r))
    rank = int(np.sum(diag > PRESENT_RTOL * max(float(diag[0]) if diag.size else 0.0, 1e-300)))
    lead = block[:, perm[:rank]].T  # (rank, d): the chosen lead entries of each vector
    X = np.linalg.pinv(lead)  # lead @ X = I
    if rank < d:  # the rest: combinations with no lead block (the same rank decision)
        X = np.hstack([X, np.linalg.svd(block.T)[2][rank:].T])
    return V @ X
