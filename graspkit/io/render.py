"""Pictures of a grasp: MuJoCo's offscreen renderer with contact frames and forces drawn in.

``render_grasp`` draws the analysis model at the reference, each contact's frame (normal red,
t1 green, t2 blue) and its preload force (orange arrow, ``arrow_scale`` [m/N]), and writes a
PNG. Offscreen rendering needs ``MUJOCO_GL=egl`` (or osmesa) set before MuJoCo is imported;
the ``graspkit`` command sets egl when there is no display.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ..errors import GraspkitError

__all__ = ["render_grasp"]


def _arrow(scene, a, b, width, rgba, kind=mujoco.mjtGeom.mjGEOM_ARROW) -> None:
    """An arrow from ``a`` to ``b``. MuJoCo draws an arrow geom over half of its length
    parameter (shaft to size[2]/3, head to size[2]/2), so the connector gets twice the vector."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if scene.ngeom >= scene.maxgeom or np.linalg.norm(b - a) < 1e-12:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.asarray(rgba, np.float32))
    mujoco.mjv_connector(g, kind, width, a, a + 2.0 * (b - a))
    scene.ngeom += 1


def render_grasp(grasp, path: str | Path, *, width: int = 960, height: int = 720, force: bool = False) -> Path:
    """Render ``grasp`` (a :class:`~graspkit.scene.grasp.Grasp`) to a PNG at ``path``."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise GraspkitError(f"{path}: pictures are written as .png")
    if path.exists() and not force:
        raise GraspkitError(f"{path} exists; refusing to overwrite it (pass --force)")
    import copy

    scene = grasp.scene
    m = copy.deepcopy(scene.model)
    m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), width)
    m.vis.global_.offheight = max(int(m.vis.global_.offheight), height)
    d = mujoco.MjData(m)
    d.qpos[:] = scene.qpos_ref
    mujoco.mj_forward(m, d)
    try:
        renderer = mujoco.Renderer(m, height=height, width=width)
    except Exception as exc:  # no GL context: say what to set
        raise GraspkitError(
            f"offscreen rendering is unavailable ({str(exc).strip()}); MuJoCo needs MUJOCO_GL=egl (or osmesa) "
            "set before it is imported"
        ) from None
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    points = np.array([c.point for c in grasp.contacts])
    moving = [g for g in range(m.ngeom) if m.geom_bodyid[g] > 0]
    cloud = np.vstack([points, d.xpos[1:], d.geom_xpos[moving]])
    span = float(np.max(np.ptp(cloud, axis=0)))
    fmax = float(np.max(np.abs(grasp.fc))) if np.any(grasp.fc) else 1.0
    scale = 0.25 * span / fmax
    forces = [c.frame @ (c.B.T @ np.asarray(info.preload))[:3] for c, info in zip(grasp.material, grasp.contacts)]
    cloud = np.vstack([cloud, points - scale * np.array(forces)])  # the arrow tails stay in view
    cam.lookat[:] = 0.5 * (cloud.min(axis=0) + cloud.max(axis=0))
    view = float(np.max(np.ptp(cloud, axis=0)))
    if grasp.spec.planar:  # a top view of the XY plane
        cam.azimuth, cam.elevation, cam.distance = 90.0, -90.0, 1.6 * max(view, 1e-3)
    else:
        cam.azimuth, cam.elevation, cam.distance = 135.0, -25.0, 2.6 * max(view, 1e-3)
    renderer.update_scene(d, camera=cam)
    axis = 0.12 * span
    width_ = 0.01 * span
    for c, p, F in zip(grasp.material, points, forces):
        for k, rgba in enumerate(((1, 0.1, 0.1, 1), (0.1, 0.8, 0.1, 1), (0.1, 0.3, 1, 1))):
            _arrow(renderer.scene, p, p + axis * c.frame[:, k], 0.5 * width_, rgba)
        _arrow(renderer.scene, p - scale * F, p, width_, (1, 0.55, 0, 1))
    image = renderer.render()
    renderer.close()
    from PIL import Image

    Image.fromarray(image).save(path)
    return path
