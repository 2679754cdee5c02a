"""Friction cones of a grasp's contacts, and how far a contact force is inside its cone.

Contact i transmits the components B_i of a 6-D wrench (force, moment) in its contact frame,
fc_i = B_i [f; m]. With n_i the contact normal in those frame coordinates (into the object),
the normal force is f_n = n_i . f, the tangential force f_t = f - f_n n_i and the moment about
the normal m_n = n_i . m (soft fingers). The cone is MuJoCo's elliptic one,

    sqrt(|f_t|^2 / mu^2 + m_n^2 / mu_t^2) <= f_n,

with mu the sliding friction coefficient and mu_t the torsional one [m] (a moment about the
normal of up to mu_t f_n); a coefficient of 0 is frictionless in its directions. The *friction margin* of a contact is

    margin_i = f_n - sqrt(|f_t|^2 / mu^2 + m_n^2 / mu_t^2)     [N]

positive inside the cone, zero on its boundary (about to slip), and f_n <= 0 means the contact
detaches. Welded (complete) contacts transmit any wrench: their margin is +inf.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import InputError
from .stiffness import block_diagonal

__all__ = ["FrictionCones", "cones_for", "boundary_notes", "ON_BOUNDARY"]

#: a contact whose friction margin is below this fraction of its normal force is on its cone's
#: boundary (it slides); one whose normal force is below this fraction of the largest carries none
ON_BOUNDARY = 1e-2


def _ratio(force: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """|force| / mu, with a frictionless direction (mu = 0) allowing no force at all."""
    safe = np.where(mu > 0, mu, 1.0)
    return np.where(mu > 0, np.abs(force) / safe, np.where(np.abs(force) > 0, np.inf, 0.0))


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
        if np.any(~np.isfinite(self.mu)) or np.any(self.mu < 0) or np.any(~np.isfinite(self.mu_t)) or np.any(self.mu_t < 0):
            raise InputError("friction coefficients must be finite and not negative; got sliding "
                             f"{np.round(self.mu, 6).tolist()}, torsional {np.round(self.mu_t, 6).tolist()}")

    @property
    def sizes(self) -> list[int]:
        return [b.shape[0] for b in self.B]

    @cached_property
    def _wrenches(self) -> np.ndarray:
        """(6n, c): the block-diagonal B_i^T, taking fc to every contact's 6-D frame wrench."""
        return block_diagonal([B.T for B in self.B])

    def parts(self, fc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f_n (n,), |f_t| (n,), m_n (n,)) of the contact forces ``fc`` (c,)."""
        w6 = (self._wrenches @ np.asarray(fc, dtype=float)).reshape(-1, 6)
        n = np.asarray(self.normals, dtype=float).reshape(-1, 3)
        f, m = w6[:, :3], w6[:, 3:]
        fn = np.einsum("ij,ij->i", n, f)
        tangential = f - fn[:, None] * n
        return fn, np.sqrt(np.einsum("ij,ij->i", tangential, tangential)), np.einsum("ij,ij->i", n, m)

    def margins(self, fc, parts=None) -> np.ndarray:
        """The friction margin of every contact [N] (see the module doc), shape (n,); ``parts``:
        :meth:`parts` of ``fc``, when the caller has them."""
        fn, ft, mn = self.parts(fc) if parts is None else parts
        return np.where(self.welded, np.inf, fn - np.hypot(_ratio(ft, self.mu), _ratio(mn, self.mu_t)))

    def violation(self, fc) -> tuple[int, str] | None:
        """(contact, "detaches" or "slips") of the worst contact outside its cone, or None."""
        parts = self.parts(fc)
        fn, margins = parts[0], self.margins(fc, parts)
        if np.all(margins > 0):
            return None
        i = int(np.argmin(margins))
        return i, "detaches" if fn[i] <= 0 else "slips"


#: contact components by c_i, for models without scene data (graspkit's frames: normal first)
_COMPONENTS = {(6, 3): (0, 1, 2), (6, 4): (0, 1, 2, 3), (6, 6): (0, 1, 2, 3, 4, 5), (3, 2): (0, 1), (3, 3): (0, 1, 5)}


def cones_for(w_size: int, contact_sizes, mu: float, mu_t: float = 0.0) -> FrictionCones:
    """Cones for a grasp model known only by its matrices: every contact frame normal first
    (graspkit's and SynGrasp's convention), the contact model from c_i and #w (3 hard finger,
    4 soft finger, 6 complete; planar 2 hard, 3 soft finger), one friction coefficient for all."""
    Bs = []
    for c in contact_sizes:
        rows = _COMPONENTS.get((w_size, int(c)))
        if rows is None:
            raise InputError(f"a contact with {c} components has no contact model for #w = {w_size}; expected "
                             f"{', '.join(str(k[1]) for k in _COMPONENTS if k[0] == w_size)}")
        Bs.append(np.eye(6)[list(rows)])
    n = len(Bs)
    return FrictionCones(tuple(Bs), np.tile([1.0, 0.0, 0.0], (n, 1)), np.full(n, float(mu)), np.full(n, float(mu_t)),
                         np.array([B.shape[0] == 6 for B in Bs]))


def boundary_notes(cones: FrictionCones, fc, labels) -> list[str]:
    """Notes on the contacts whose reference force ``fc`` the linear model cannot follow in every
    direction: on their cone's boundary (sliding: sticking holds only for loads inward) or carrying
    no normal force (touching: the bilateral contact holds only for loads that press it).
    ``labels`` name the contacts in fc order."""
    parts = cones.parts(fc)
    fn, margins = parts[0], cones.margins(fc, parts)
    largest = float(np.max(fn, initial=0.0))
    unloaded = [i for i in range(fn.size) if not cones.welded[i] and fn[i] <= ON_BOUNDARY * largest]
    sliding = [i for i in range(fn.size) if i not in unloaded and margins[i] <= ON_BOUNDARY * fn[i]]
    notes = []
    if sliding:
        notes.append("contacts: on their friction cone's boundary at the reference (sliding): "
                     + "; ".join(f"{labels[i]}: margin {margins[i]:.2g} N of its normal force {fn[i]:.3g} N" for i in sliding)
                     + ". The model holds them sticking; under a load outward they slide, so predictions hold only "
                     "for inputs that load them inward")
    if unloaded:
        notes.append("contacts: touching with no normal force at the reference (below "
                     f"{ON_BOUNDARY:g} of the largest, {largest:.3g} N): "
                     + "; ".join(f"{labels[i]}: {fn[i]:.2g} N" for i in unloaded)
                     + ". The model holds them bilateral; under a load that pulls them away they separate, so "
                     "predictions hold only for inputs that press them")
    return notes
