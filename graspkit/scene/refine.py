"""Exact contact geometry where MuJoCo's collider is approximate.

MuJoCo computes sphere, capsule, box and plane pairs in closed form, but a cylinder against a
sphere or a capsule goes through its convex collider (CCD), whose points stay ~1e-8 off along the
surface even at a tight tolerance. For those pairs the side contact has a closed form: in the
cylinder's frame the sphere's centre, or the capsule's axis point nearest the cylinder's axis (a
quadratic in the segment parameter), lies at radial distance rho; the surfaces are then
rho - R - r apart along the radial direction. :func:`refine` returns that contact (MuJoCo's
convention: the point midway between the surfaces), or None where the closed form does not
apply (rim and cap contacts, a capsule parallel to the axis) or disagrees with MuJoCo's contact
by more than :data:`AGREE` times the model's extent (then MuJoCo's contact stands).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

__all__ = ["refine", "AGREE"]

#: how far (times the model's extent) the closed form may move MuJoCo's point and distance
AGREE = 1e-5
_G = mujoco.mjtGeom


def _segment(m, d, g) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(end a, end b, radius) of a sphere (a = b) or a capsule's axis, world coordinates."""
    centre, r = d.geom_xpos[g], float(m.geom_size[g][0])
    if m.geom_type[g] == _G.mjGEOM_SPHERE:
        return centre, centre, r
    if m.geom_type[g] == _G.mjGEOM_CAPSULE:
        half = d.geom_xmat[g].reshape(3, 3)[:, 2] * float(m.geom_size[g][1])
        return centre - half, centre + half, r
    return None


def _side_contact(m, d, cyl: int, other: int):
    """(midpoint, outward cylinder normal, distance) of the side contact, world, or None."""
    seg = _segment(m, d, other)
    if seg is None:
        return None
    a, b, r = seg
    Rc, pc = d.geom_xmat[cyl].reshape(3, 3), d.geom_xpos[cyl]
    R, H = float(m.geom_size[cyl][0]), float(m.geom_size[cyl][1])
    A, D = Rc.T @ (a - pc), Rc.T @ (b - a)
    dd = float(D[:2] @ D[:2])
    if dd > 1e-24 * max(1.0, float(D @ D)):
        t = min(1.0, max(0.0, -float(A[:2] @ D[:2]) / dd))
    elif float(D @ D) == 0.0:
        t = 0.0  # a sphere
    else:
        return None  # a capsule parallel to the axis touches along a line: no single point
    S = A + t * D
    rho = float(np.hypot(S[0], S[1]))
    if rho < 1e-12 * R or abs(S[2]) >= H or rho - R < -(H - abs(S[2])):
        return None  # on the axis, beyond the rim, or nearer a cap than the side
    n = np.array([S[0] / rho, S[1] / rho, 0.0])
    on_cylinder = np.array([R * n[0], R * n[1], S[2]])
    on_other = S - r * n
    return pc + Rc @ (0.5 * (on_cylinder + on_other)), Rc @ n, rho - R - r


def refine(m: mujoco.MjModel, d: mujoco.MjData, c):
    """The contact ``c`` (a :class:`~graspkit.scene.detection.DetectedContact`, normal from the
    hand into the object) recomputed in closed form, or None (module doc)."""
    kinds = (int(m.geom_type[c.hand_geom]), int(m.geom_type[c.object_geom]))
    if _G.mjGEOM_CYLINDER not in kinds:
        return None
    cyl, other = (c.object_geom, c.hand_geom) if kinds[1] == _G.mjGEOM_CYLINDER else (c.hand_geom, c.object_geom)
    found = _side_contact(m, d, cyl, other)
    if found is None:
        return None
    point, outward, dist = found
    normal = -outward if cyl == c.object_geom else outward  # from the hand into the object
    extent = float(m.stat.extent)
    if (np.linalg.norm(point - c.point) > AGREE * extent or abs(dist - c.distance) > AGREE * extent
            or normal @ c.normal < 1.0 - 1e-6):
        return None
    tangent = c.tangent - (c.tangent @ normal) * normal
    tangent /= np.linalg.norm(tangent)
    return dataclasses.replace(c, point=point, normal=normal, tangent=tangent, distance=float(dist))
