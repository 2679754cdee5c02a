"""The float RREF (with tolerance) against sympy's exact RREF and against plain Gauss-Jordan
elimination, the limited-pivot form, and the small LAPACK helpers against their definitions."""

import numpy as np
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

from graspkit.algebra.linalg import (
    column_scaling,
    equilibrate,
    orthogonal_complement,
    orthonormal_basis,
    rref,
    rref_exact,
    rref_null_rows,
    rref_pivots,
    rref_transform,
)
from graspkit.algebra.presentation import normalized_condition


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 7), st.integers(1, 9), st.integers(0, 4))
def test_float_rref_equals_exact_rref(seed, m, n, rank_drop):
    rng = np.random.default_rng(seed)
    A = rng.integers(-4, 5, size=(m, n)).astype(float)
    if rank_drop and m > 1:  # make some rows combinations of others: a rank-deficient matrix
        for i in range(min(rank_drop, m - 1)):
            A[-1 - i] = A[0] * rng.integers(-2, 3) + A[min(1, m - 1)] * rng.integers(-2, 3)
    R, piv = rref(A, tol=1e-9 * max(1.0, np.abs(A).max()))
    E, epiv = sympy.Matrix(A.astype(int)).rref()
    assert piv == tuple(epiv)
    np.testing.assert_allclose(R, np.array(E.tolist(), dtype=float), atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 6), st.integers(1, 8))
def test_limited_pivots_return_the_row_operations(seed, k, r):
    """rref([X | I], ncols) = [E X | E]: the right block is the invertible row-operation matrix."""
    rng = np.random.default_rng(seed)
    X = rng.integers(-3, 4, size=(k, r)).astype(float)
    R, piv = rref(np.hstack([X, np.eye(k)]), tol=1e-9, ncols=r)
    E = R[:, r:]
    np.testing.assert_allclose(E @ X, R[:, :r], atol=1e-9)
    assert abs(np.linalg.det(E)) > 1e-12 and all(p < r for p in piv)
    Re, epiv = rref_exact(sympy.Matrix(np.hstack([X, np.eye(k)]).astype(int)), ncols=r)
    assert tuple(epiv) == piv
    np.testing.assert_allclose(np.array(Re.tolist(), dtype=float)[:, :r], R[:, :r], atol=1e-9)


def test_graspkit_runs_on_one_blas_thread_and_restores_the_callers(monkeypatch):
    import graspkit.analysis as analysis
    from graspkit import GraspModel
    from graspkit._threads import blas_threads, one_blas_thread

    before = [t["num_threads"] for t in blas_threads()]
    seen = []
    original = analysis.assemble_fgm

    def spy(model):
        seen.extend(t["num_threads"] for t in blas_threads())
        return original(model)

    monkeypatch.setattr(analysis, "assemble_fgm", spy)
    rng = np.random.default_rng(0)
    analysis.analyze(GraspModel(G=rng.normal(size=(3, 6)), J=rng.normal(size=(6, 4)), Kc=10.0, Kq=1.0, Ks=1.0))
    assert seen and set(seen) == {1}
    assert [t["num_threads"] for t in blas_threads()] == before
    with one_blas_thread():
        assert {t["num_threads"] for t in blas_threads()} == {1}


@settings(max_examples=50, deadline=None)
@given(st.integers(2, 8), st.integers(2, 8), st.integers(0, 2**31 - 1))
def test_ruiz_equilibration_balances_every_row_and_column_by_powers_of_two(m, n, seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((m, n)) * 10.0 ** rng.integers(-9, 9, size=(m, n))
    r, c = equilibrate(A, iterations=60)
    assert np.all(np.log2(r) == np.round(np.log2(r))) and np.all(np.log2(c) == np.round(np.log2(c)))
    B = np.abs(A) * r[:, None] * c[None, :]
    assert np.all((B.max(axis=1) >= 0.5) & (B.max(axis=1) <= 2)) and np.all((B.max(axis=0) >= 0.5) & (B.max(axis=0) <= 2))



def _gauss_jordan(A: np.ndarray, tol: float, ncols: int):
    """Textbook Gauss-Jordan elimination with partial pivoting, one column at a time (the
    reference for rref's LU path)."""
    R = np.array(A, dtype=float)
    pivots, row = [], 0
    for col in range(ncols):
        if row == R.shape[0]:
            break
        k = row + int(np.abs(R[row:, col]).argmax())
        if abs(R[k, col]) <= tol:
            R[row:, col] = 0.0
            continue
        R[[row, k]] = R[[k, row]]
        R[row] /= R[row, col]
        for i in range(R.shape[0]):
            if i != row:
                R[i] -= R[i, col] * R[row]
        pivots.append(col)
        row += 1
    return R, tuple(pivots)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 8), st.integers(1, 12),
       st.sampled_from(["generic", "dependent rows", "zero columns", "zero row", "integers"]))
def test_rref_matches_gauss_jordan_elimination(seed, m, b, kind):
    """rref([X | I], ncols) pivots where elimination column by column does, with the same rows
    (the LU path for the leading pivots, the column loop for the rest)."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(m, b)) * 10.0 ** rng.uniform(-3, 3)
    if kind == "dependent rows" and m > 1:
        X[-1] = 2.0 * X[0] - X[m // 2]
    elif kind == "zero columns":
        X[:, rng.integers(0, b, size=max(1, b // 2))] = 0.0
    elif kind == "zero row":
        X[rng.integers(0, m)] = 0.0
    elif kind == "integers":
        X = np.round(X / np.abs(X).max() * 3)
    A = np.hstack([X, np.eye(m)])
    tol = 1e-9 * max(float(np.abs(X).max()), 1e-300)
    R, piv = rref(A, tol=tol, ncols=b)
    Rg, pg = _gauss_jordan(A, tol, b)
    assert piv == pg
    scale = max(1.0, float(np.abs(Rg).max()))
    # rref(X) is unique; the row operations of its pivot rows are too unless rows without a pivot
    # remain and the pivot magnitudes tie (integer entries), where elimination order picks them
    unique = kind != "integers" or len(piv) == m
    cols = slice(None) if unique else slice(0, b)
    np.testing.assert_allclose(R[: len(piv), cols], Rg[: len(piv), cols], atol=1e-10 * scale)
    size = max(1.0, float(np.abs(X).max()))
    np.testing.assert_allclose(R[: len(piv), b:] @ X, R[: len(piv), :b], atol=1e-10 * scale * size)
    assert np.all(R[len(piv) :, :b] == 0.0)
    E = R[len(piv) :, b:]  # the rows without a pivot: row operations that annihilate X
    np.testing.assert_allclose(E @ X, 0.0, atol=1e-10 * scale * max(1.0, float(np.abs(X).max())))
    assert np.linalg.matrix_rank(R[:, b:]) == m  # the row operations stay invertible


def _test_matrix(rng, m, b, kind):
    X = rng.normal(size=(m, b)) * 10.0 ** rng.uniform(-3, 3)
    if kind == "dependent rows" and m > 1:
        X[-1] = 2.0 * X[0] - X[m // 2]
    elif kind == "low rank":
        X = rng.normal(size=(m, 1)) @ rng.normal(size=(1, b))
    elif kind == "zero columns":
        X[:, rng.integers(0, b, size=max(1, b // 2))] = 0.0
    elif kind == "zero leading columns":
        X[:, : max(1, b // 2)] = 0.0
    elif kind == "zero":
        X[:] = 0.0
    return X


KINDS = ["generic", "dependent rows", "low rank", "zero columns", "zero leading columns", "zero"]


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 8), st.integers(1, 12), st.sampled_from(KINDS))
def test_rref_null_rows_are_the_rows_without_a_pivot(seed, m, b, kind):
    """The row operations of Gauss-Jordan elimination's rows without a pivot, formed without the
    pivot rows: as many as X's rows beyond its rank, annihilating X, the same rows."""
    rng = np.random.default_rng(seed)
    X = _test_matrix(rng, m, b, kind)
    tol = 1e-9 * max(float(np.abs(X).max()), 1e-300)
    Rg, pg = _gauss_jordan(np.hstack([X, np.eye(m)]), tol, b)
    E = rref_null_rows(X, tol=tol)
    assert E.shape == (m - len(pg), m)
    assert tuple(rref_pivots(X, tol=tol)) == pg
    scale = max(1.0, float(np.abs(Rg).max()))
    np.testing.assert_allclose(E, Rg[len(pg) :, b:], atol=1e-10 * scale)
    np.testing.assert_allclose(E @ X, 0.0, atol=1e-10 * scale * max(1.0, float(np.abs(X).max())))


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 8), st.integers(1, 12), st.sampled_from(KINDS))
def test_rref_transform_is_the_row_operations_of_gauss_jordan(seed, m, b, kind):
    """E with E X = rref(X), E invertible: Gauss-Jordan's row operations (right block of
    rref([X | I])), also where X's first columns are not its pivots."""
    rng = np.random.default_rng(seed)
    X = _test_matrix(rng, m, b, kind)
    tol = 1e-9 * max(float(np.abs(X).max()), 1e-300)
    Rg, pg = _gauss_jordan(np.hstack([X, np.eye(m)]), tol, b)
    E = rref_transform(X, tol=tol)
    scale = max(1.0, float(np.abs(Rg).max()))
    np.testing.assert_allclose(E @ X, Rg[:, :b], atol=1e-9 * scale * max(1.0, float(np.abs(X).max())))
    np.testing.assert_allclose(E, Rg[:, b:], atol=1e-10 * scale)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_column_scaling_is_the_nearest_power_of_two(seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(4, 6)) * 10.0 ** rng.uniform(-200, 200, size=(4, 6))
    A[:, 0] = 0.0
    c = column_scaling(A)
    size = np.abs(A).max(axis=0)
    assert c[0] == 1.0
    assert np.all(np.log2(c) == np.round(np.log2(c)))
    np.testing.assert_array_equal(c[1:], 2.0 ** -np.round(np.log2(size[1:])))


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 30), st.integers(0, 6))
def test_orthonormal_basis_spans_the_columns(seed, n, k):
    rng = np.random.default_rng(seed)
    k = min(k, n)
    A = rng.normal(size=(n, k)) * 10.0 ** rng.uniform(-5, 5, size=k)
    Q = orthonormal_basis(A)
    assert Q.shape == (n, k)
    np.testing.assert_allclose(Q.T @ Q, np.eye(k), atol=1e-12)
    np.testing.assert_allclose(Q @ (Q.T @ A), A, atol=1e-10 * max(1.0, float(np.abs(A).max(initial=0.0))))


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 12), st.integers(0, 12))
def test_orthogonal_complement_completes_the_span_to_an_orthonormal_basis(seed, n, m):
    """[Q_C, complement] is an orthogonal n x n matrix, Q_C spanning C: the complement is
    orthonormal, orthogonal to C and of dimension n - m."""
    rng = np.random.default_rng(seed)
    m = min(m, n)
    C = rng.normal(size=(n, m)) * 10.0 ** rng.uniform(-3, 3, size=m)
    K = orthogonal_complement(C)
    assert K.shape == (n, n - m)
    full = np.hstack([orthonormal_basis(C), K])
    np.testing.assert_allclose(full.T @ full, np.eye(n), atol=1e-12)
    np.testing.assert_allclose(K.T @ (C / np.linalg.norm(C, axis=0)), 0.0, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 5), st.floats(-9, -1))
def test_normalized_condition_is_cond_of_the_unit_columns(seed, d, gap):
    rng = np.random.default_rng(seed)
    B = rng.normal(size=(12, d)) * 10.0 ** rng.uniform(-6, 6, size=d)
    if d > 1:  # two nearly parallel columns
        B[:, 1] = B[:, 0] * 3.0 + 10.0**gap * np.abs(B[:, 0]).max() * rng.normal(size=12)
    s = np.linalg.svd(B / np.linalg.norm(B, axis=0), compute_uv=False)
    assert np.isclose(normalized_condition(B), s[0] / s[-1], rtol=1e-5)
    B[0, -1] = np.nan
    assert normalized_condition(B) == np.inf
    B[:, -1] = 0.0
    assert normalized_condition(B) == np.inf
