"""The grasp wrench space (GraspIt!'s measures; Ferrari and Canny 1992).

Each contact's friction cone (:class:`~graspkit.model.friction.FrictionCones`) is linearized by
generators of unit normal force: ``edges`` forces n + mu (cos a t1 + sin a t2) on its boundary
(a = 2 pi j / edges) for a spatial hard finger, the two n +- mu t for a planar one, and for a
soft finger also the two pure normal forces with the moment +-mu_t about the normal. A generator
g in the contact frame's components becomes the wrench G_i B_i g on the object, with the moment
rows divided by the torque scale L [m] so that the wrench has force units throughout; L
defaults to the largest distance of a contact point from the object origin (read from G's moment
rows, :func:`torque_scale`).

- ``L1``: the convex hull of every contact's generators (the sum of the normal forces at most 1);
- ``Linf``: the Minkowski sum of the contacts' hulls (each normal force at most 1), built pairwise
  and pruned to hull vertices.

``epsilon`` is the radius of the largest ball about the origin inside the hull (the distance to
its nearest facet, 0 when the origin is not inside), ``volume`` the hull's volume; the grasp is
in force closure when epsilon > 0. Welded (complete) contacts transmit any wrench: force
closure, epsilon = inf. Hulls by scipy's qhull.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.spatial

from ..errors import InputError

__all__ = ["WrenchSpace", "wrench_space", "torque_scale", "generators"]

#: a Minkowski sum is not built past this many candidate points (qhull's cost grows steeply with
#: the dimension: 6-D hulls of a few thousand points take seconds); say so instead
MAX_POINTS = {3: 100_000, 6: 3_000}


@dataclass(frozen=True)
class WrenchSpace:
    """``epsilon`` and ``volume`` of the hull in the ``norm`` ("L1" or "Linf"), ``force_closure``,
    the linearization (``edges``), the torque scale [m], and ``note`` why a value is missing."""

    norm: str
    epsilon: float | None
    volume: float | None
    force_closure: bool | None
    edges: int
    torque_scale: float
    note: str | None = None

    def to_dict(self) -> dict:
        return {"norm": self.norm, "epsilon": self.epsilon, "volume": self.volume, "force_closure": self.force_closure,
                "edges": self.edges, "torque_scale": self.torque_scale, "note": self.note}


def torque_scale(G: np.ndarray, sizes) -> float:
    """max_i |r_i|: each contact's distance from the object origin, as the largest singular value
    of the moment rows of G over its force components (r x is a rotation's worth of |r|)."""
    G = np.asarray(G, dtype=float)
    moment = slice(2, 3) if G.shape[0] == 3 else slice(3, 6)
    force = slice(0, 2) if G.shape[0] == 3 else slice(0, 3)
    best, start = 0.0, 0
    for n in sizes:
        block = G[:, start : start + n]
        start += n
        # the columns that carry force: those with a force part
        cols = np.linalg.norm(block[force], axis=0) > 1e-12
        if np.any(cols):
            best = max(best, float(np.linalg.svd(block[moment][:, cols], compute_uv=False)[0]))
    return best if best > 0 else 1.0


def _tangents(B: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Orthonormal tangent directions (columns, frame coordinates) in the span of the contact's
    force components, perpendicular to the normal n."""
    rows = B[:, :3]
    span = rows[np.linalg.norm(rows, axis=1) > 0]
    basis = np.linalg.svd(span, full_matrices=False)[2] if span.size else np.zeros((0, 3))
    t = basis.T - np.outer(n, n @ basis.T)
    u, s, _ = np.linalg.svd(t, full_matrices=False)
    return u[:, s > 1e-9]


def generators(cones, i: int, edges: int) -> np.ndarray:
    """Contact i's cone generators as 6-D frame wrenches (force, moment), one per row."""
    n, mu, mut = cones.normals[i], cones.mu[i], cones.mu_t[i]
    T = _tangents(cones.B[i], n)
    out = []
    if T.shape[1] == 1:
        out += [np.concatenate([n + s * mu * T[:, 0], np.zeros(3)]) for s in (1.0, -1.0)]
    elif T.shape[1] >= 2:
        for a in 2 * np.pi * np.arange(edges) / edges:
            out.append(np.concatenate([n + mu * (np.cos(a) * T[:, 0] + np.sin(a) * T[:, 1]), np.zeros(3)]))
    else:
        out.append(np.concatenate([n, np.zeros(3)]))
    moment_rows = cones.B[i][:, 3:]
    if np.any(np.abs(moment_rows @ n) > 1e-12) and mut > 0:  # torsional friction (soft finger)
        out += [np.concatenate([n, s * mut * n]) for s in (1.0, -1.0)]
    return np.array(out)


def _contact_wrenches(G, cones, edges, L) -> list[np.ndarray]:
    scale = np.ones(G.shape[0])
    scale[2 if G.shape[0] == 3 else 3 :] = 1.0 / L
    out, start = [], 0
    for i, B in enumerate(cones.B):
        Gi = G[:, start : start + B.shape[0]]
        start += B.shape[0]
        out.append((generators(cones, i, edges) @ B.T @ Gi.T) * scale)
    return out


#: one tolerance, relative to the largest wrench, for both what the wrenches span (a flat hull) and
#: force closure (epsilon above it): a hull the rank test calls full is not then called flat by epsilon
FLAT = 1e-10


def _hull_measures(points: np.ndarray, dim: int) -> tuple[float, float, str | None]:
    rank = np.linalg.matrix_rank(points - points.mean(axis=0), tol=FLAT * max(1.0, float(np.abs(points).max())))
    if rank < dim:
        return 0.0, 0.0, f"the contact wrenches span only {rank} of the {dim} wrench dimensions: no force closure"
    hull = scipy.spatial.ConvexHull(points)
    offsets = hull.equations[:, -1]  # a x + b <= 0 inside, |a| = 1
    epsilon = float(max(0.0, np.min(-offsets)))
    return epsilon, float(hull.volume), None


def wrench_space(G: np.ndarray, cones, *, norm: str = "L1", edges: int = 8, length: float | None = None) -> WrenchSpace:
    """The measures of the module doc for G (#w, c) and the contacts' ``cones``."""
    if norm not in ("L1", "Linf"):
        raise InputError(f"norm {norm!r} is unknown; expected 'L1' or 'Linf'")
    if not isinstance(edges, int) or edges < 3:
        raise InputError(f"edges is {edges!r}; expected a whole number >= 3 (the friction cone's linearization)")
    G = np.asarray(G, dtype=float)
    L = torque_scale(G, cones.sizes) if length is None else float(length)
    if not (np.isfinite(L) and L > 0):
        raise InputError(f"the torque scale must be a positive length [m]; got {length!r}")
    if np.any(cones.welded):
        return WrenchSpace(norm, float("inf"), float("inf"), True, edges, L, "a welded contact transmits any wrench")
    dim = G.shape[0]
    per_contact = _contact_wrenches(G, cones, edges, L)
    if norm == "L1":
        points = np.vstack(per_contact)
    else:
        points = np.zeros((1, dim))
        for w in per_contact:
            candidates = (points[:, None, :] + np.vstack([np.zeros(dim), w])[None, :, :]).reshape(-1, dim)
            if candidates.shape[0] > MAX_POINTS.get(dim, 3_000):
                return WrenchSpace(norm, None, None, None, edges, L,
                                   f"the Linf hull needs more than {MAX_POINTS.get(dim, 3_000)} points here (a "
                                   f"{dim}-D Minkowski sum of {len(per_contact)} cones); use the L1 measures")
            try:
                hull = scipy.spatial.ConvexHull(candidates)
                points = candidates[hull.vertices]
            except scipy.spatial.QhullError:  # still flat: keep every point
                points = candidates
    epsilon, volume, note = _hull_measures(points, dim)
    return WrenchSpace(norm, epsilon, volume, epsilon > FLAT * max(1.0, float(np.abs(points).max())), edges, L, note)
