"""Stiffness checks: the O(n) path for diagonal matrices decides as the eigenvalues do."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from graspkit.errors import StiffnessError
from graspkit.model.stiffness import as_stiffness


def _verdict(value, **kw) -> str:
    try:
        as_stiffness(value, name="K", **kw)
    except StiffnessError as exc:
        text = str(exc)
        return next(k for k in ("non-finite", "zero", "negative", "singular", "symmetric") if k in text)
    return "ok"


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from([0.0, -1.0, 1.0, 2.5, 1e6, -3e2, np.nan, np.inf]), min_size=1, max_size=6),
       st.booleans(), st.integers(0, 2**32 - 1))
def test_a_diagonal_stiffness_is_judged_as_its_rotations(entries, allow_zero, seed):
    """diag(d) (the O(n) path) and Q diag(d) Q^T (the same spectrum, not diagonal: the eigenvalue
    path) get the same verdict."""
    d = np.array(entries)
    Q = np.linalg.qr(np.random.default_rng(seed).normal(size=(d.size, d.size)))[0]
    with np.errstate(invalid="ignore"):
        rotated = Q @ np.diag(d) @ Q.T
    rotated = 0.5 * (rotated + rotated.T)
    kw = dict(block_sizes=[1] * d.size, allow_zero=allow_zero)
    diagonal, reference = _verdict(np.diag(d), **kw), _verdict(rotated, **kw)
    if reference == "singular" and diagonal == "negative" or reference == "negative" and diagonal == "singular":
        assert 0.0 in entries  # a zero eigenvalue rounds to either side once rotated
    else:
        assert diagonal == reference


@pytest.mark.parametrize("value, words", [(-1.0, "negative"), (0.0, "zero"), (np.diag([1.0, 0.0]), "singular"),
                                          (np.diag([1.0, np.nan]), "non-finite")])
def test_diagonal_stiffnesses_are_refused_with_the_reason(value, words):
    with pytest.raises(StiffnessError, match=words):
        as_stiffness(value, name="K", block_sizes=[1, 1])
