"""Cross products and skew matrices of 3-vectors, for small arrays (numpy's ``cross`` costs
tens of microseconds a call in its axis handling)."""

from __future__ import annotations

import numpy as np

__all__ = ["cross", "skew"]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (3), broadcast: for small arrays, cheaper than ``np.cross``
    (finite inputs: arrays of one shape are combined in one matmul, where a non-finite entry
    would reach every component)."""
    if np.ndim(a) == 1 and np.ndim(b) == 1:  # two vectors: on Python floats
        (a0, a1, a2), (b0, b1, b2) = a, b
        return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    if a.shape == b.shape:  # the products a_j b_k, combined by the Levi-Civita symbol: one matmul
        return ((a[..., :, None] * b[..., None, :]).reshape(-1, 9) @ _LEVI_CIVITA).reshape(a.shape)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


#: (9, 3): row 3 j + k holds eps_ijk over i, so that (a x b)_i = sum_jk eps_ijk a_j b_k
_LEVI_CIVITA = np.zeros((9, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[3 * _j + _k, _i], _LEVI_CIVITA[3 * _k + _j, _i] = 1.0, -1.0
_LEVI_CIVITA.setflags(write=False)


#: (3, 9): row j holds eps_ijk at 3 i + k, so that [v]x = v @ _SKEW reshaped (3, 3)
_SKEW = _LEVI_CIVITA.reshape(3, 3, 3).transpose(0, 2, 1).reshape(3, 9).copy()
_SKEW.setflags(write=False)


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) matrices [v]x with [v]x w = v x w (one matmul; v finite)."""
    v = np.asarray(v, dtype=float)
    return (v.reshape(-1, 3) @ _SKEW).reshape(v.shape + (3,))
