"""Linear algebra for the solution space: nullspaces and reduced row echelon forms.

Floating-point RREF decides "zero" with a tolerance; every function here takes it explicitly
(or derives it from a relative tolerance and the matrix scale) and returns what it used. The
exact counterparts use rational arithmetic (sympy) and are meant for small problems.
"""

from __future__ import annotations

import functools
from fractions import Fraction

import numpy as np
from scipy.linalg import blas, lapack

__all__ = [
    "DEFAULT_RTOL",
    "rref",
    "rref_null_rows",
    "rref_pivots",
    "rref_transform",
    "rref_exact",
    "equilibrate",
    "column_scaling",
    "orthonormal_basis",
    "orthogonal_complement",
    "identity",
    "nullspace",
    "rationalize",
    "nullspace_exact",
]

#: default relative tolerance for ranks (singular values) and RREF pivots
DEFAULT_RTOL = 1e-8


def rref(A: np.ndarray, *, tol: float, ncols: int | None = None) -> tuple[np.ndarray, tuple[int, ...]]:
    """Reduced row echelon form of ``A`` by Gauss-Jordan elimination with partial pivoting.

    Pivots are searched only in the first ``ncols`` columns (all by default), so that
    ``rref([X | I], ncols=X.shape[1])`` also returns the row operations applied to X. An entry
    of magnitude <= ``tol`` cannot be a pivot, and a column without a pivot is zeroed below the
    pivot rows. Returns (R, pivot columns).

    The leading columns that each have a pivot (all of them, in the common case) are eliminated
    at once by an LU factorization with the same partial pivoting (LAPACK getrf: the same
    pivots, the same rows) and two triangular solves; the rest column by column.
    """
    R = np.array(A, dtype=float)
    m, n = R.shape
    ncols = n if ncols is None else ncols
    if m == 1 and ncols:  # one row: its first entry above tol is the pivot
        above = np.flatnonzero(np.abs(R[0, :ncols]) > tol)
        if not above.size:
            R[0, :ncols] = 0.0
            return R, ()
        col = int(above[0])
        R[0] /= R[0, col]
        R[0, :col], R[0, col] = 0.0, 1.0
        return R, (col,)
    done = _eliminate_by_lu(R, min(m, ncols), ncols, tol) if min(m, ncols) else 0
    return _rref_by_columns(R, tol, ncols, done)


def _eliminate_by_lu(R: np.ndarray, r: int, ncols: int, tol: float) -> int:
    """Gauss-Jordan elimination of R (in place) in its first j columns, j the number of leading
    pivots above ``tol`` of P R[:, :ncols] = L U (partial pivoting picks the same pivots the
    elimination would); returns j. With P R = [T; S] split after j rows and L's first j columns
    [L1; L2]: the pivot rows become U11^-1 L1^-1 T and the rows below S - L2 L1^-1 T."""
    lu, ipiv, _ = lapack.dgetrf(R[:, :ncols])
    j = _leading_pivots(lu, r, tol)
    if j == 0:
        return 0
    perm, L2 = _leading_rows(lu, ipiv, j, r)
    PR = R if perm is None else R[perm]  # unpermuted: R itself (its rows j: are read before written)
    Y = blas.dtrsm(1.0, lu[:j, :j], PR[:j], lower=1, diag=1)  # L1^-1 T (BLAS: no LAPACK checks)
    R[:j] = blas.dtrsm(1.0, lu[:j, :j], Y, lower=0)
    R[:j, :j] = identity(j)  # the pivot columns exactly, as the elimination clears them
    if R.shape[0] > j:
        R[j:] = PR[j:] - L2 @ Y
        R[j:, :j] = 0.0
    return j


def _leading_pivots(lu: np.ndarray, r: int, tol: float) -> int:
    """How many of the first ``r`` pivots of an LU factorization lead above ``tol``."""
    j = 0
    for pivot in lu.diagonal()[:r].tolist():  # r is small: a loop on Python floats is cheapest
        if not abs(pivot) > tol:
            break
        j += 1
    return j


def _leading_rows(lu: np.ndarray, ipiv: np.ndarray, j: int, r: int) -> tuple[list[int] | None, np.ndarray]:
    """The row order P after the first ``j`` of LAPACK's ``r`` row interchanges (None when
    there are none), and the rows of L below j in that order (the multipliers L2): the order
    Gauss-Jordan elimination leaves after j pivots. Interchanges at later steps, whose pivots
    fell below the tolerance, are undone in L2."""
    m = lu.shape[0]
    pivots = ipiv[:r].tolist()
    perm = list(range(m))
    for i, p in enumerate(pivots[:j]):  # in order
        if p != i:
            perm[i], perm[p] = perm[p], perm[i]
    later = [(i, p) for i, p in enumerate(pivots[j:], j) if p != i]
    if later:  # undo them (in reverse order): L2's row for the i-th row of P is lu's pos[i]
        pos = list(range(m))
        for i, p in reversed(later):
            pos[i], pos[p] = pos[p], pos[i]
        L2 = lu[pos[j:], :j]
    else:
        L2 = lu[j:, :j]
    return (None if perm == list(range(m)) else perm), L2


def rref_null_rows(X: np.ndarray, *, tol: float) -> np.ndarray:
    """The rows of rref([X | I]) (pivots in X's columns, as :func:`rref` with ``ncols`` X's)
    that have no pivot, right part only: E of shape (k - rank, k), X of shape (k, n), with
    E X = 0 to the tolerance (eqs. 24-26's Pi_b rows that zero Gamma_b^T). See
    :func:`_reduce`."""
    return _reduce(X, tol)[0]


def rref_pivots(X: np.ndarray, *, tol: float) -> list[int]:
    """The pivot columns of rref(X) with tolerance ``tol`` (see :func:`_reduce`)."""
    return _reduce(X, tol)[1]


def rref_transform(X: np.ndarray, *, tol: float) -> np.ndarray:
    """The right part E of rref([X | I]) (pivots in X's columns, tolerance ``tol``): the
    invertible E with E X = rref(X), X of shape (k, n). When X has full row rank, E is the
    inverse of X's pivot columns (E X[:, pivots] = I defines it): from their LU factors,
    U^-1 L^-1 P; otherwise by :func:`rref`."""
    k, n = X.shape
    pivots = _reduce(X, tol)[1] if k else []
    if k and len(pivots) == k:
        A = X if pivots == list(range(k)) else X[:, pivots]
        lu, ipiv, _ = lapack.dgetrf(A[:, :k] if A.shape[1] > k else A)
        perm, _ = _leading_rows(lu, ipiv, k, k)
        P = identity(k) if perm is None else identity(k)[perm]
        Y = blas.dtrsm(1.0, lu, P, lower=1, diag=1)
        return blas.dtrsm(1.0, lu, Y, lower=0)
    R, _ = rref(np.hstack([X, identity(k)]), tol=tol, ncols=n)
    return R[:, n:]


def _reduce(X: np.ndarray, tol: float, offset: int = 0) -> tuple[np.ndarray, list[int]]:
    """(E, pivots): the right part of the rows of rref([X | I]) without a pivot, and rref(X)'s
    pivot columns (plus ``offset``), as Gauss-Jordan elimination with partial pivoting decides
    them, without forming the pivot rows (the rows below never depend on them).

    Columns with no entry above ``tol`` before the first that has one are passed over. From it,
    with P X = L U and j leading pivots above ``tol``, the rows below are P [X | I]'s last
    k - j rows minus L2 L1^-1 times its first j: E = [-L2 L1^-1, I] P. Where rows and
    columns both remain, E X's remaining columns are reduced the same way (recursively) and the
    row operations compose."""
    k, n = X.shape
    if k == 0 or n == 0:
        return identity(k).copy(), []
    if k == 1:  # one row: its first entry above tol is its pivot
        above = abs(X[0]) > tol
        return (np.zeros((0, 1)), [offset + int(above.argmax())]) if above.any() else (identity(1).copy(), [])
    c = 0
    lu, ipiv, _ = lapack.dgetrf(X)
    j = _leading_pivots(lu, min(k, n), tol)
    if j == 0:  # column 0 has no pivot: pass over the columns without one
        above = abs(X).max(axis=0) > tol
        if not above.any():  # no pivot: every row is null
            return identity(k).copy(), []
        c = int(above.argmax())
        X, n = X[:, c:], n - c
        lu, ipiv, _ = lapack.dgetrf(X)
        j = max(_leading_pivots(lu, min(k, n), tol), 1)  # partial pivoting puts column 0's largest entry first
    r = min(k, n)
    pivots = list(range(offset + c, offset + c + j))
    perm, L2 = _leading_rows(lu, ipiv, j, r)
    M = blas.dtrsm(1.0, lu[:j, :j], L2, side=1, lower=1, diag=1)  # L2 L1^-1
    E = np.concatenate((-M, identity(k - j)), axis=1)  # [-L2 L1^-1, I] P, before P
    if perm is not None:
        inverse = [0] * k
        for col, row in enumerate(perm):
            inverse[row] = col
        E = E[:, inverse]
    if j == r:  # no row (j == k) or no column (j == n) left to reduce
        return E, pivots
    E2, more = _reduce(E @ X[:, j:], tol, offset + c + j)  # the rows' remaining columns
    return E2 @ E, pivots + more


@functools.lru_cache(maxsize=64)
def identity(n: int) -> np.ndarray:
    """A shared read-only n x n identity (copy it to write into it)."""
    eye = np.eye(n)
    eye.setflags(write=False)
    return eye


def _rref_by_columns(R: np.ndarray, tol: float, ncols: int, start: int = 0) -> tuple[np.ndarray, tuple[int, ...]]:
    """Gauss-Jordan elimination of R in place, one pivot column at a time, from its first
    ``start`` columns already eliminated (pivots on the diagonal)."""
    m = R.shape[0]
    pivots: list[int] = list(range(start))
    row, col = start, start
    while row < m and col < ncols:
        # jump to the next column with a pivot: the columns passed over are zero below ``row``
        # (to tol) and are zeroed there, as a column-by-column sweep would; one scan per pivot
        rest = np.abs(R[row:, col:ncols])
        above = rest.max(axis=0) > tol
        skip = int(above.argmax()) if above.any() else ncols - col
        R[row:, col : col + skip] = 0.0
        col += skip
        if col >= ncols:
            break
        k = int(rest[:, skip].argmax())
        if k:
            R[[row, row + k]] = R[[row + k, row]]
        R[row] /= R[row, col]  # the pivot is now exactly 1
        factor = R[:, col].copy()
        factor[row] = 0.0
        R -= factor[:, None] * R[row]  # clears the column exactly: x - x * 1
        pivots.append(col)
        row, col = row + 1, col + 1
    return R, tuple(pivots)


def rref_exact(A, *, ncols: int | None = None):
    """Exact RREF of a sympy matrix; pivots limited to the first ``ncols`` columns.

    Returns (R, pivot columns) with R a sympy Matrix.
    """
    import sympy

    A = sympy.Matrix(A)
    ncols = A.cols if ncols is None else ncols
    if ncols == 0 or A.rows == 0:
        return A, ()
    # rref([A_left | I]) = [E A_left | E] with E the (invertible) product of the row operations
    full, pivots = A[:, :ncols].row_join(sympy.eye(A.rows)).rref(pivots=True)
    E = full[:, ncols:]
    return E * A, tuple(p for p in pivots if p < ncols)


def _power_of_two(x: np.ndarray) -> np.ndarray:
    """2^-round(log2 x) where x > 0, else 1: with x = m 2^e, m in [0.5, 1), round(log2 x) is e
    when m >= 2^-1/2 and e - 1 below."""
    m, e = np.frexp(x)
    return np.where(x > 0, np.ldexp(1.0, np.where(m >= _HALF_OCTAVE, -e, 1 - e)), 1.0)


_HALF_OCTAVE = 2.0**-0.5


def column_scaling(A: np.ndarray) -> np.ndarray:
    """The column half of :func:`equilibrate` with one iteration: powers of two giving each
    column of A unit max-norm (1 for a zero column)."""
    return _power_of_two(np.abs(A).max(axis=0))


def orthonormal_basis(A: np.ndarray) -> np.ndarray:
    """Q of A = Q R (A of shape (n, k), n >= k): orthonormal columns spanning A's when A has
    full column rank (LAPACK geqrf and orgqr, without numpy.linalg.qr's per-call checks)."""
    n, k = A.shape
    if k == 0:
        return np.zeros((n, 0))
    qr, tau, _, _ = lapack.dgeqrf(A)
    return lapack.dorgqr(qr[:, :k], tau)[0]


def orthogonal_complement(C: np.ndarray) -> np.ndarray:
    """(k, k - m): an orthonormal basis of the orthogonal complement of the span of C (k, m), C of
    full column rank: the last columns of the full Q of C = Q R (geqrf and orgqr, as
    :func:`orthonormal_basis`)."""
    k, m = C.shape
    if m == 0:
        return np.eye(k)
    qr, tau, _, _ = lapack.dgeqrf(C)
    if m < k:
        qr = np.concatenate([qr, np.zeros((k, k - m))], axis=1)
    return lapack.dorgqr(qr, tau)[0][:, m:]


def equilibrate(A: np.ndarray, *, iterations: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Power-of-two row and column scalings (r, c) so that diag(r) A diag(c) has unit max-norm
    rows and columns. One iteration scales the columns, then the rows; more run Ruiz's
    iteration (each row and column divided by the square root of its max-norm, until every one
    is within a factor 2 of 1), which also balances rows that mix a stiff and a soft block (a
    rolling grasp's sticking springs beside its joint springs). Scaling columns keeps every
    (non-)nullity pattern of the nullspace: a solution y of the scaled system is dphi = c * y."""
    absA = np.abs(A)
    if iterations <= 1:
        c = column_scaling(A)
        return _power_of_two((absA * c).max(axis=1)), c
    r, c = np.ones(absA.shape[0]), np.ones(absA.shape[1])
    for _ in range(iterations):
        B = absA * r[:, None] * c[None, :]
        rows, cols = B.max(axis=1), B.max(axis=0)
        if np.all((rows == 0) | ((rows >= 0.5) & (rows <= 2))) and np.all((cols == 0) | ((cols >= 0.5) & (cols <= 2))):
            break
        r, c = r * _power_of_two(np.sqrt(rows)), c * _power_of_two(np.sqrt(cols))
    return r, c


def nullspace(A: np.ndarray, *, rtol: float = DEFAULT_RTOL) -> tuple[np.ndarray, int, dict]:
    """Orthonormal nullspace basis of ``A`` by SVD, rank decided by ``rtol * sigma_max``.

    Returns (basis of shape (ncols, nullity), rank, certificate) where the certificate holds
    the absolute tolerance, the smallest kept and the largest dropped singular value.
    """
    A = np.asarray(A, dtype=float)
    m, n = A.shape
    if m == 0:
        return np.eye(n), 0, {"tolerance": 0.0, "sigma_min_kept": None, "sigma_max_dropped": None}
    _, s, Vt = np.linalg.svd(A, full_matrices=True)
    tol = rtol * (s[0] if s.size else 0.0)
    rank = int(np.sum(s > tol))
    dropped = s[rank:]
    cert = {
        "tolerance": float(tol),
        "sigma_max": float(s[0]) if s.size else 0.0,
        "sigma_min_kept": float(s[rank - 1]) if rank else None,
        "sigma_max_dropped": float(dropped[0]) if dropped.size else None,
    }
    return Vt[rank:].T.copy(), rank, cert


def rationalize(A: np.ndarray, *, max_denominator: int = 10**6):
    """``A`` as a sympy matrix of rationals, each entry the closest fraction with a denominator
    of at most ``max_denominator``."""
    import sympy

    A = np.asarray(A, dtype=float)
    return sympy.Matrix(
        A.shape[0],
        A.shape[1],
        [sympy.Rational(*_pair(Fraction(float(x)).limit_denominator(max_denominator))) for x in A.ravel()],
    )


def _pair(f: Fraction) -> tuple[int, int]:
    return f.numerator, f.denominator


def nullspace_exact(A):
    """Exact nullspace basis (columns) of a sympy matrix, and its rank."""
    import sympy

    vectors = A.nullspace()
    basis = sympy.Matrix.hstack(*vectors) if vectors else sympy.zeros(A.cols, 0)
    return basis, A.cols - len(vectors)
