"""Friction cones of a grasp's contacts, and how far a contact force is inside its cone.

Contact i transmits the components B_i of a 6-D wrench (force, moment) in its contact frame,
fc_i = B_i [f; m]. With n_i the contact normal in those frame coordinates (into the object),
the normal force is f_n = n_i . f, the tangential force f_t = f - f_n n_i and the moment about
the normal m_n = n_i . m (soft fingers). The cone is MuJoCo's elliptic one,

    sqrt(|f_t|^2 / mu^2 + m_n^2 / mu_t^2) <= f_n,

with mu the sliding friction coefficient and mu_t the torsional one [m] (a moment about the
normal of up to mu_t f_n). The *friction margin* of a contact is

    margin_i = f_n - sqrt(|f_t|^2 / mu^2 + m_n^2 / mu_t^2)     [N]

positive inside the cone, zero on its boundary (about to slip), and f_n <= 0 means the contact
detaches. Welded (complete) contacts transmit any wrench: their margin is +inf.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["FrictionCones"]


@dataclass(frozen=True)
class FrictionCones:
    """Cones of every contact, in fc order. ``B`` (c_i, 6) per contact; ``normals`` (n, 3) in
    the contact frames' coordinates; ``mu`` (n,) sliding and ``mu_t`` (n,) torsional [m]
    coefficients; ``welded`` (n,) marks complete contacts (no friction limit)."""

    B: tuple[np.ndarray, ...]
    normals: np.ndarray
    mu: np.ndarray
    mu_t: np.ndarray
    welded: np.ndarray

    def __post_init__(self):
        if np.any(~np.isfinite(self.mu)) or np.any(self.mu <= 0):
            raise InputError(f"friction coefficients must be positive numbers; got {np.round(self.mu, 6).tolist()}")

    @property
    def sizes(self) -> list[int]:
        return [b.shape[0] for b in self.B]

    def parts(self, fc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f_n (n,), |f_t| (n,), m_n (n,)) of the contact forces ``fc`` (c,)."""
        fc = np.asarray(fc, dtype=float)
        fn, ft, mn, start = [], [], [], 0
        for B, n in zip(self.B, self.normals):
            w6 = B.T @ fc[start : start + B.shape[0]]
            start += B.shape[0]
            f, m = w6[:3], w6[3:]
            normal = float(n @ f)
            fn.append(normal)
            ft.append(float(np.linalg.norm(f - normal * n)))
            mn.append(float(n @ m))
        return np.array(fn), np.array(ft), np.array(mn)

    def margins(self, fc) -> np.ndarray:
        """The friction margin of every contact [N] (see the module doc), shape (n,)."""
        fn, ft, mn = self.parts(fc)
        tangential = np.sqrt((ft / self.mu) ** 2 + np.where(self.mu_t > 0, mn / np.where(self.mu_t > 0, self.mu_t, 1), 0) ** 2)
        return np.where(self.welded, np.inf, fn - tangential)

    def violation(self, fc) -> tuple[int, str] | None:
        """(contact, "detaches" or "slips") of the worst contact outside its cone, or None."""
        fn, _, _ = self.parts(fc)
        margins = self.margins(fc)
        if np.all(margins > 0):
            return None
        i = int(np.argmin(margins))
        return i, "detaches" if fn[i] <= 0 else "slips"
