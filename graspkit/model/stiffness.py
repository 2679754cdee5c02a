"""Stiffness matrices in every form a user writes them.

K_c is block diagonal with one c_i x c_i block per contact; K_q is #q x #q; K_sigma is
#sigma x #sigma (MODEL_CONVENTIONS.md). :func:`as_stiffness` accepts

- a scalar k                      -> k I
- a vector of length n            -> its diagonal
- a vector of one value a block   -> k_i I_{c_i} per block (per-contact stiffness)
- a sequence of c_i x c_i blocks, or an array (nblocks, c, c) -> block diagonal
- a full n x n matrix

and checks that the result is finite, symmetric and positive definite. Units: [N/m] or
[N m/rad] (whatever the model's lengths and angles are).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg

from ..errors import StiffnessError

__all__ = ["as_stiffness", "sticking", "sticking_rows", "sticking_structure", "STICKING_RATIO", "DEPENDENT"]

#: the rolling-contact model's sticking directions: this many times the stiffest normal spring
STICKING_RATIO = 1e6
#: singular values of the sticking rows below this (relative) count as dependent
DEPENDENT = 1e-6

_SYMMETRY_RTOL = 1e-9
_DEFINITENESS_RTOL = 1e-12


def as_stiffness(value, *, name: str, block_sizes: Sequence[int], allow_zero: bool = False) -> np.ndarray:
    """Return the n x n stiffness matrix described by ``value``.

    ``block_sizes`` partitions n = sum(block_sizes) (per-contact sizes c_i for K_c; all ones
    for K_q and K_sigma). ``name`` is used in error messages. ``allow_zero`` accepts positive
    semidefinite matrices (springs that may be absent, like an adaptive synergy's K_e).
    """
    sizes = [int(s) for s in block_sizes]
    n = sum(sizes)
    matrix = _to_matrix(value, name=name, sizes=sizes)
    if not np.isfinite(matrix).all():
        raise StiffnessError(f"{name} has non-finite entries (nan or inf); expected finite values")
    scale = float(abs(matrix).max()) if matrix.size else 0.0
    if n and scale == 0.0 and not allow_zero:
        raise StiffnessError(f"{name} is zero; a stiffness must be positive definite")
    if n and scale > 0.0:
        symmetric = matrix
        if np.count_nonzero(matrix) != np.count_nonzero(np.diagonal(matrix)):  # not diagonal: check symmetry
            if float(abs(matrix - matrix.T).max()) > _SYMMETRY_RTOL * scale:
                raise StiffnessError(f"{name} is not symmetric; a stiffness matrix must be symmetric positive definite")
            symmetric = 0.5 * (matrix + matrix.T)
        _check_definite(name, *_extreme_eigenvalues(symmetric, sizes), allow_zero)
    matrix = np.ascontiguousarray(matrix, dtype=float)
    matrix.setflags(write=False)
    return matrix


def _check_definite(name: str, low: float, high: float, allow_zero: bool) -> None:
    """Refuse a stiffness whose extreme eigenvalues (low, high) make it not positive definite
    (semidefinite with ``allow_zero``)."""
    floor = -_DEFINITENESS_RTOL * high if allow_zero else _DEFINITENESS_RTOL * max(high, 0.0)
    if low < floor or (not allow_zero and low == floor):
        kind = "negative" if low < 0 else "singular"
        raise StiffnessError(
            f"{name} is {kind} (smallest eigenvalue {low:.3g}); a stiffness must be positive "
            + ("semidefinite (no spring has a negative stiffness)" if allow_zero
               else "definite (every spring has a positive stiffness)")
        )


def _extreme_eigenvalues(M: np.ndarray, sizes: list[int]) -> tuple[float, float]:
    """(smallest, largest) eigenvalue of the symmetric ``M``: from the diagonal when M is
    diagonal, from the blocks (batched by size) when it is block diagonal by ``sizes``, else from
    the whole matrix; the same spectrum each way, without an O(n^3) decomposition where the
    structure allows."""
    d = np.diagonal(M)
    if np.count_nonzero(M) == np.count_nonzero(d):
        return float(d.min()), float(d.max())
    owner = np.repeat(np.arange(len(sizes)), sizes)
    if len(sizes) > 1 and not np.any(M[owner[:, None] != owner[None, :]]):
        starts = np.concatenate([[0], np.cumsum(sizes)])
        low, high = np.inf, -np.inf
        for size in set(sizes):
            blocks = np.array([M[a : a + size, a : a + size] for a, s in zip(starts[:-1], sizes) if s == size])
            eig = np.linalg.eigvalsh(blocks)
            low, high = min(low, float(eig[:, 0].min())), max(high, float(eig[:, -1].max()))
        return low, high
    eig = np.linalg.eigvalsh(M)
    return float(eig[0]), float(eig[-1])


def block_diagonal(blocks: Sequence[np.ndarray]) -> np.ndarray:
    """The block-diagonal matrix of square or rectangular ``blocks``."""
    shapes = [np.shape(b) for b in blocks]
    out = np.zeros((sum(h for h, _ in shapes), sum(w for _, w in shapes)))
    r = c = 0
    for b, (h, w) in zip(blocks, shapes):
        out[r : r + h, c : c + w] = b
        r, c = r + h, c + w
    return out


def _forms(sizes: list[int]) -> str:
    """The accepted forms of a stiffness of these block sizes, for error messages."""
    n = sum(sizes)
    per = f", a vector of length {len(sizes)} (one value per contact)" if len(sizes) not in (n, 1) else ""
    return f"a scalar, a vector of length {n} (diagonal){per}, a list of per-block matrices, or a full {n}x{n} matrix"


def _to_matrix(value, *, name: str, sizes: list[int]) -> np.ndarray:
    n = sum(sizes)
    if isinstance(value, (list, tuple)) and value and all(np.ndim(v) == 2 for v in value):
        return _block_diag(value, name=name, sizes=sizes)
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise StiffnessError(f"{name} must be numeric: {_forms(sizes)}") from None
    if array.ndim == 0:
        return float(array) * np.eye(n)
    if array.ndim == 1:
        if array.size == n:
            return np.diag(array)
        if array.size == len(sizes):
            return np.diag(np.repeat(array, sizes))
        raise StiffnessError(f"{name} has {array.size} entries; expected {_forms(sizes)}")
    if array.ndim == 2:
        if array.shape == (n, n):
            return array
        raise StiffnessError(f"{name} has shape {array.shape}; expected {_forms(sizes)}")
    if array.ndim == 3:
        return _block_diag(list(array), name=name, sizes=sizes)
    raise StiffnessError(f"{name} has {array.ndim} dimensions; expected {_forms(sizes)}")


def _block_diag(blocks, *, name: str, sizes: list[int]) -> np.ndarray:
    if len(blocks) != len(sizes):
        raise StiffnessError(f"{name} has {len(blocks)} blocks; expected one per contact ({len(sizes)})")
    arrays = []
    for i, (block, size) in enumerate(zip(blocks, sizes)):
        block = np.asarray(block, dtype=float)
        if block.shape != (size, size):
            raise StiffnessError(f"{name} block {i} has shape {block.shape}; expected ({size}, {size})")
        arrays.append(block)
    return block_diagonal(arrays)


def sticking(Kc: np.ndarray, normals: Sequence[np.ndarray], block_sizes: Sequence[int], moments: Sequence[np.ndarray],
             length: float, ratio: float = STICKING_RATIO) -> tuple[np.ndarray, np.ndarray]:
    """K_c of a contact model whose friction sticks: per contact the normal stiffness
    k_i = n_i^T K_i n_i of ``Kc``'s block, every other component rigid.

    ``normals`` are the unit normals in each block's components (zero where a component is not
    a force), ``moments`` per block the mask of its moment components. A rigid direction is a
    spring ``ratio`` times the stiffest normal one (times ``length``^2 for a moment, [N m/rad]):
    the predictions then differ from the rigid limit by O(1 / ratio) of the normal compliance's
    share. Returns (K_c, the normal stiffnesses)."""
    sizes = [int(s) for s in block_sizes]
    Kc = np.asarray(Kc, dtype=float)
    starts = np.concatenate([[0], np.cumsum(sizes)])
    k = np.array([float(n @ Kc[a:b, a:b] @ n) for n, a, b in zip(normals, starts[:-1], starts[1:])])
    if k.size and np.min(k) <= 0:
        raise StiffnessError(f"K_c has no normal stiffness at contact {int(np.argmin(k))} (n^T K_c n = {np.min(k):g})")
    rigid = ratio * (float(np.max(k)) if k.size else 1.0)
    blocks = []
    for n, ki, size, moment in zip(normals, k, sizes, moments):
        P = np.outer(n, n)
        scale = np.where(np.asarray(moment, bool), length, 1.0)
        blocks.append(ki * P + rigid * np.outer(scale, scale) * (np.eye(size) - P))
    out = block_diagonal(blocks)
    return out, k


def sticking_rows(J: np.ndarray, G: np.ndarray, normals: Sequence[np.ndarray], block_sizes: Sequence[int]) -> np.ndarray:
    """The rows A over (q, u) of the directions sticking friction holds: per contact
    T_i (J_i dq - G_i^T du) = 0, T_i the components orthogonal to its normal ``normals[i]``."""
    rows, start = [], 0
    for n, size in zip(normals, block_sizes):
        sl = slice(start, start + int(size))
        start += int(size)
        T = scipy.linalg.null_space(np.asarray(n, float)[None, :]).T
        rows.append(T @ np.hstack([J[sl], -G.T[sl]]))
    return np.vstack(rows) if rows else np.zeros((0, J.shape[1] + G.shape[0]))


def sticking_structure(A: np.ndarray, nu: int) -> tuple[np.ndarray, np.ndarray, int]:
    """What the sticking rows A (over (q, u), the last ``nu`` columns the object's) leave:
    (an orthonormal basis of A's range, one of its null space (the motions sticking allows),
    the number of object directions no allowed motion reaches: those friction alone locks).
    Singular values below :data:`DEPENDENT` of the largest count as zero."""
    rows, n = A.shape
    if rows == 0:
        return np.zeros((0, 0)), np.eye(n), 0
    U, s, Vt = np.linalg.svd(A)
    rank = int(np.sum(s > DEPENDENT * s[0])) if s.size else 0
    Z = Vt[rank:].T
    movable = int(np.linalg.matrix_rank(Z[n - nu:], tol=DEPENDENT)) if Z.size else 0
    return U[:, :rank], Z, nu - movable
