"""What sticking friction determines (graspkit.sim.sticking): projections checked against their
definitions on random sticking systems."""

import numpy as np
import pytest
import scipy.linalg

from graspkit.sim.sticking import Determinate


def _system(seed: int, contacts: int, nq: int, dependent: int):
    """Random sticking rows over (q, u) for hard-finger contacts (normal first), with
    ``dependent`` rows made combinations of the others."""
    rng = np.random.default_rng(seed)
    normals = [np.eye(3)[0] for _ in range(contacts)]
    rows = 2 * contacts
    A = rng.standard_normal((rows, nq + 6))
    for k in range(dependent):
        A[k] = rng.standard_normal(rows - dependent) @ A[dependent:]
    return A, normals


@pytest.mark.parametrize("seed, contacts, nq, dependent", [(0, 3, 9, 0), (1, 3, 4, 1), (2, 6, 9, 5), (3, 2, 12, 0)])
def test_the_projections_keep_what_sticking_determines(seed, contacts, nq, dependent):
    A, normals = _system(seed, contacts, nq, dependent)
    d = Determinate(A, normals, nq)
    assert d.indeterminate == dependent
    for P in (d.forces, d.motions):
        np.testing.assert_allclose(P @ P, P, atol=1e-12)
        np.testing.assert_allclose(P, P.T, atol=1e-12)
    # motions: what A allows stays, what it forbids goes
    Z = scipy.linalg.null_space(A)
    x = Z @ np.arange(1.0, Z.shape[1] + 1)
    np.testing.assert_allclose(d.motions @ x, x, atol=1e-12)
    np.testing.assert_allclose(A @ d.motions, 0.0, atol=1e-10)
    # forces: normal components whole; friction combinations that load nothing (A^T y = 0) go
    # the tangent bases the rows are written in (graspkit.model.stiffness.sticking_rows)
    T = scipy.linalg.block_diag(*[scipy.linalg.null_space(n[None, :]).T for n in normals])
    fc = np.zeros(3 * contacts)
    fc[::3] = np.arange(1.0, contacts + 1)
    np.testing.assert_allclose(d.forces @ fc, fc, atol=1e-12)
    for y in scipy.linalg.null_space(A.T).T:
        np.testing.assert_allclose(d.forces @ (T.T @ y), 0.0, atol=1e-10)
    y = A @ np.ones(A.shape[1])  # a friction pattern that loads the grasp: kept whole
    np.testing.assert_allclose(d.forces @ (T.T @ y), T.T @ y, atol=1e-10)
    # locked object directions: those no allowed motion reaches
    assert d.locked == 6 - np.linalg.matrix_rank(Z[nq:], tol=1e-6)
    out = d({"fc": fc, "q": x[:nq], "u": x[nq:], "tau": np.ones(nq)})
    assert np.array_equal(out["tau"], np.ones(nq)) and np.allclose(out["q"], x[:nq])
