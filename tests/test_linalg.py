"""The float RREF (with tolerance) against sympy's exact RREF, and the limited-pivot form."""

import numpy as np
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

from graspkit.algebra.linalg import equilibrate, rref, rref_exact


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

