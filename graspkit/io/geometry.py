"""The geometry both drawing modules (:mod:`~graspkit.io.render`, :mod:`~graspkit.io.recording`)
draw with: contact frames and forces in world coordinates, friction cones, the scale that makes a
basis vector show, and where a point lands in a rendered picture. NumPy only."""

from __future__ import annotations

import numpy as np

__all__ = ["contact_axes", "contact_geometry", "cone_mesh", "basis_scale", "project"]


def contact_axes(frame: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What a contact's picture draws: its ``normal`` reversed (out of the object: inside it,
    behind the see-through object, it would not show), and two tangents, the frame's first two
    axes across the normal (its own t1, t2 where the frame is the contact frame; world axes made
    tangent where fc is in world axes)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    tangents = []
    for a in np.asarray(frame, float).T:
        t = a - (a @ n) * n - sum((a @ u) * u for u in tangents)
        if np.linalg.norm(t) > 1e-6 and len(tangents) < 2:
            tangents.append(t / np.linalg.norm(t))
    if len(tangents) < 2:  # frame columns along n only: complete the right-handed set
        tangents.append(np.cross(n, tangents[0]))
    return -n, tangents[0], tangents[1]


def contact_geometry(grasp, cones, fc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points (n, 3), world normals (n, 3) into the object, world forces (n, 3)) of ``fc`` at the
    reference (each contact's frame rows are its axes in the world)."""
    points, normals, forces, start = [], [], [], 0
    for info, B, n in zip(grasp.contacts, cones.B, cones.normals):
        axes = np.asarray(info.frame)  # rows: the frame's axes in world coordinates
        f = (B.T @ np.asarray(fc)[start : start + B.shape[0]])[:3]
        start += B.shape[0]
        points.append(info.point)
        normals.append(axes.T @ n)
        forces.append(axes.T @ f)
    return np.array(points), np.array(normals), np.array(forces)


def cone_mesh(apex, axis, mu: float, height: float, sides: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, triangles) of a friction cone: apex at ``apex``, opening along ``axis`` with
    half-angle atan(mu), ``height`` long."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    u = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    a = 2 * np.pi * np.arange(sides) / sides
    ring = apex + height * axis + height * mu * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)
    vertices = np.vstack([apex, ring])
    triangles = np.array([[0, 1 + i, 1 + (i + 1) % sides] for i in range(sides)], dtype=np.uint32)
    return vertices, triangles


def basis_scale(grasp, v: dict, extent: float) -> float:
    """alpha that makes a basis vector ``v`` (by variable) show: its motion 5% of the scene
    ``extent``, or its force change half the largest preload, whichever comes first (1 if neither)."""
    force = float(np.max(np.abs(grasp.fc))) if np.any(grasp.fc) else 1.0
    motion = max(float(np.max(np.abs(grasp.model.J @ v["q"]))), float(np.max(np.abs(grasp.model.G.T @ v["u"]))))
    dforce = float(np.max(np.abs(v["fc"])))
    alpha = min(0.05 * extent / motion if motion > 1e-12 else np.inf, 0.5 * force / dforce if dforce > 1e-12 else np.inf)
    return 1.0 if not np.isfinite(alpha) else alpha


def project(cameras, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel (x, y) of world ``points`` (n, 3) in a picture of ``width`` x ``height`` rendered
    with the OpenGL cameras of a MuJoCo scene (``scene.camera`` after ``update_scene``: the two
    eyes, whose midpoint a mono picture is seen from; their vertical frustum and the picture's
    aspect); NaN for points behind the camera."""
    pos = 0.5 * (np.asarray(cameras[0].pos, float) + np.asarray(cameras[1].pos, float))
    camera = cameras[0]
    forward, up = np.asarray(camera.forward, float), np.asarray(camera.up, float)
    right = np.cross(forward, up)
    rel = np.atleast_2d(np.asarray(points, float)) - pos
    z = rel @ forward
    with np.errstate(divide="ignore", invalid="ignore"):
        ny = (rel @ up) / z * camera.frustum_near / camera.frustum_top
        nx = (rel @ right) / z * camera.frustum_near / (camera.frustum_top * width / height)
    pixels = np.column_stack([0.5 * width * (1 + nx), 0.5 * height * (1 - ny)])
    pixels[z <= 0] = np.nan
    return pixels
