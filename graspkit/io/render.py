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
from .atomic import atomic_path, check_writable
from .geometry import basis_scale, cone_mesh, contact_axes, contact_geometry, project

__all__ = ["render_grasp", "render_path", "render_forces", "forces_image"]


def _connector(scene, a, b, width, rgba, kind, reach: float) -> None:
    """A connector geom from ``a`` toward ``b`` whose length parameter is ``reach`` times the vector."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if scene.ngeom >= scene.maxgeom or np.linalg.norm(b - a) < 1e-12:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.asarray(rgba, np.float32))
    mujoco.mjv_connector(g, kind, width, a, a + reach * (b - a))
    scene.ngeom += 1


def _arrow(scene, a, b, width, rgba) -> None:
    """An arrow from ``a`` to ``b``. MuJoCo draws an arrow geom over half of its length
    parameter (shaft to size[2]/3, head to size[2]/2), so the connector gets twice the vector."""
    _connector(scene, a, b, width, rgba, mujoco.mjtGeom.mjGEOM_ARROW, 2.0)


def _line(scene, a, b, width, rgba) -> None:
    """A line from ``a`` to ``b`` (drawn over its whole length parameter, unlike an arrow)."""
    _connector(scene, a, b, width, rgba, mujoco.mjtGeom.mjGEOM_LINE, 1.0)


def _output(path: str | Path, force: bool) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise GraspkitError(f"{path}: pictures are written as .png")
    if path.exists() and not force:
        raise GraspkitError(f"{path} exists; refusing to overwrite it (pass --force)")
    check_writable(path)
    return path


def _save(image, path: Path) -> None:
    """A PIL image to ``path``, atomically (the old picture stays until the new one is complete)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        image.save(f, format="PNG")


def _offscreen(model: mujoco.MjModel, width: int, height: int) -> tuple[mujoco.MjModel, mujoco.Renderer]:
    """A copy of ``model`` whose offscreen buffer fits the picture, and its renderer."""
    import copy

    m = copy.deepcopy(model)
    m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), width)
    m.vis.global_.offheight = max(int(m.vis.global_.offheight), height)
    try:
        return m, mujoco.Renderer(m, height=height, width=width)
    except Exception as exc:  # no GL context, or a buffer the driver cannot give: say which
        text = str(exc).strip()
        if "framebuffer" in text.lower() or "buffer" in text.lower():
            raise GraspkitError(f"offscreen rendering at {width} x {height} failed ({text}): the GL driver cannot give "
                                "a buffer that large; ask for a smaller picture") from None
        raise GraspkitError(
            f"offscreen rendering is unavailable ({text}); MuJoCo needs MUJOCO_GL=egl (or osmesa) "
            "set before it is imported") from None


def _camera(cloud: np.ndarray, planar: bool, *, distance: float = 2.6) -> mujoco.MjvCamera:
    """A free camera on the box of the points ``cloud``: a top view of the XY plane for planar
    problems, else from above at an angle, ``distance`` times the box's size away."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = 0.5 * (cloud.min(axis=0) + cloud.max(axis=0))
    view = max(float(np.max(np.ptp(cloud, axis=0))), 1e-3)
    if planar:
        cam.azimuth, cam.elevation, cam.distance = 90.0, -90.0, 1.6 * view
    else:
        cam.azimuth, cam.elevation, cam.distance = 135.0, -25.0, distance * view
    return cam


def render_grasp(grasp, path: str | Path, *, width: int = 960, height: int = 720, force: bool = False) -> Path:
    """Render ``grasp`` (a :class:`~graspkit.scene.grasp.Grasp`) to a PNG at ``path``: each
    contact's normal (red, drawn out of the object) and tangents (t1 green, t2 blue;
    :func:`contact_axes`), its preload (orange, an arrow ending on the contact from outside), the
    hand and object see-through so that nothing hides them, and the camera framed on the object
    and the contacts."""
    path = _output(path, force)
    _save(grasp_image(grasp, width=width, height=height), path)
    return path


def grasp_image(grasp, *, width: int = 960, height: int = 720):
    """The picture of :func:`render_grasp` as a PIL image."""
    scene = grasp.scene
    m, renderer = _offscreen(scene.model, width, height)
    m.geom_rgba[:, 3] = np.minimum(m.geom_rgba[:, 3], 0.45)
    d = mujoco.MjData(m)
    d.qpos[:] = scene.qpos_ref
    mujoco.mj_forward(m, d)
    points = np.array([c.point for c in grasp.contacts])
    normals = np.array([c.normal for c in grasp.contacts])
    obj = [g for g in range(m.ngeom) if m.geom_bodyid[g] == scene.object_body]
    radius = max(float(np.max(m.geom_rbound[obj])) if obj else 0.0, 1e-3)
    centre = d.xpos[scene.object_body]
    # framed on the object, its contacts and their arrows (not on the hand's bodies: a palm's origin
    # may lie at the wrist, far from the grasp)
    span = max(float(np.max(np.ptp(np.vstack([points, centre - radius, centre + radius]), axis=0))), 1e-3)
    fmax = float(np.max(np.abs(grasp.fc))) if np.any(grasp.fc) else 1.0
    scale = 0.3 * span / fmax
    forces = np.array([c.frame @ (c.B.T @ np.asarray(info.preload))[:3] for c, info in zip(grasp.material, grasp.contacts)])
    axis, width_ = 0.25 * span, 0.015 * span
    tails = points - scale * forces
    axes = [contact_axes(c.frame, n) for c, n in zip(grasp.material, normals)]
    tips = [p + axis * a for p, ax_ in zip(points, axes) for a in ax_]
    cam = _camera(np.vstack([points, centre - radius, centre + radius, tails, tips]), grasp.spec.planar, distance=2.2)
    renderer.update_scene(d, camera=cam)
    for p, ax_, F in zip(points, axes, forces):
        side = 3.0 * width_ * ax_[1]  # the normal beside the preload's arrow, which a normal force runs along
        _arrow(renderer.scene, p + side, p + side + axis * ax_[0], 0.5 * width_, (1, 0.1, 0.1, 1))
        for a, rgba in zip(ax_[1:], ((0.1, 0.8, 0.1, 1), (0.1, 0.3, 1, 1))):
            _arrow(renderer.scene, p, p + axis * a, 0.5 * width_, rgba)
        _arrow(renderer.scene, p - scale * F, p, width_, (1, 0.55, 0, 1))
    spots = _inward_spots(renderer.scene.camera, points, points + 0.3 * radius * normals, width, height)
    image = renderer.render()
    renderer.close()
    big = float(np.max(np.linalg.norm(forces, axis=1))) if len(forces) else 0.0
    return _with_legend(np.asarray(_numbered(image, spots)),
                        "contact normal: red, out of the object (reversed), beside the preload; tangents t1 green, "
                        f"t2 blue;  preload: orange, ending on its contact (largest {big:.3g} N);  contacts numbered")


def _inward_spots(cameras, points, inward, width: int, height: int, least: float = 18.0) -> np.ndarray:
    """Where each contact's number goes: from the contact's pixel towards the pixel of a point a
    little inside the object (``inward``), at least ``least`` pixels away, off the arrows outside."""
    at, towards = project(cameras, points, width, height), project(cameras, inward, width, height)
    step = towards - at
    norm = np.linalg.norm(step, axis=1, keepdims=True)
    unit = np.where(norm > 1e-6, step / np.maximum(norm, 1e-6), np.sqrt(0.5))
    return at + np.maximum(norm, least) * unit


def _with_legend(pixels, text: str):
    """The picture with a white band along its bottom edge that says what its colours mean (black
    on white, wrapped to the picture's width: the band adds no coloured pixel; the picture keeps
    its size)."""
    from PIL import Image, ImageDraw, ImageFont

    picture = Image.fromarray(pixels)
    try:
        font = ImageFont.load_default(size=max(10, picture.width // 70))
    except TypeError:  # Pillow < 10.1: the bitmap font
        font = ImageFont.load_default()
    draw = ImageDraw.Draw(picture)
    lines, line = [], ""
    for word in text.split(" "):
        trial = f"{line} {word}" if line else word
        if line and draw.textlength(trial, font=font) > picture.width - 12:
            lines.append(line)
            line = word
        else:
            line = trial
    lines.append(line)
    step = int(1.3 * getattr(font, "size", 11))
    band = step * len(lines) + step // 2
    draw.rectangle([0, picture.height - band, picture.width, picture.height], fill="white")
    for k, words in enumerate(lines):
        draw.text((6, picture.height - band + step // 4 + k * step), words, fill="black", font=font)
    return picture


def render_path(manifold, path, out: str | Path, *, frames: int = 5, width: int = 480, height: int = 400,
                force: bool = False) -> Path:
    """A filmstrip PNG of a steered path (:func:`graspkit.sim.steering.steer`): the hand and the
    object at ``frames`` points evenly spread along it, each contact's force as an arrow that
    ends on its contact point (orange; red where the contact is within 1% of its cone), the
    camera fixed on all of them, and the path fraction s under each frame."""
    out = _output(out, force)
    if frames < 1 or width < 16 or height < 16:
        raise GraspkitError(f"frames, width and height must be at least 1, 16 and 16; got {frames}, {width}, {height}")
    _save(path_image(manifold, path, frames=frames, width=width, height=height), out)
    return out


def path_image(manifold, path, *, frames: int = 5, width: int = 480, height: int = 400):
    """The filmstrip of :func:`render_path` as a PIL image."""
    picks = sorted({round(k * (len(path.points) - 1) / max(frames - 1, 1)) for k in range(frames)})
    shots = [(path.points[k].values, f"s = {path.points[k].s:.3g}", path.points[k].margins) for k in picks]
    return filmstrip(manifold, shots, width, height)


#: the basis vectors a subspace's strip shows at most
STRIP_MOST = 8


def subspace_strip(manifold, subspace, *, width: int = 320, height: int = 260, most: int = STRIP_MOST):
    """A filmstrip (PIL image) of the first ``most`` basis vectors of ``subspace``, as the paper's
    Fig. 3: the hand and object moved by alpha (dq, du) and the contact forces fc0 + alpha dfc,
    alpha chosen so that the motion (5% of the scene) or the force change (half the preload) shows."""
    extent = float(manifold.model.stat.extent)
    shots = []
    for k in range(min(subspace.dim, most)):
        v = subspace.vector(k)
        alpha = basis_scale(manifold.grasp, v, extent)
        shots.append(({"q": alpha * v["q"], "u": alpha * v["u"], "fc": alpha * v["fc"]}, f"{subspace.name} {k + 1}", None))
    return filmstrip(manifold, shots, width, height)


def filmstrip(manifold, shots, width: int, height: int):
    """PIL image: one picture per ``(values, caption, margins)`` (deviations q, u, fc from the
    reference; margins None or per contact), the camera fixed on all of them."""
    from PIL import Image, ImageDraw, ImageFont

    m, renderer = _offscreen(manifold.model, width, height)
    m.geom_rgba[:, 3] = np.minimum(m.geom_rgba[:, 3], 0.6)  # see-through: no arrow hides behind a body
    d = mujoco.MjData(m)
    fmax = max(float(np.max(np.abs(manifold.fc0 + values["fc"]))) for values, _, _ in shots) or 1.0
    obj = manifold.grasp.scene.object_body
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == obj]
    radius = max(float(np.max(m.geom_rbound[geoms])) if geoms else 0.0, 1e-3)
    states, cloud = [], []
    for values, caption, margins in shots:
        d.qpos[:] = manifold.qpos_ref
        d.qpos[manifold.hand_qpos] += values["q"]
        d.qpos[manifold.chain_qpos] += values["u"]
        mujoco.mj_forward(m, d)
        contact_points, forces = _world_forces(manifold, d, manifold.fc0 + values["fc"])
        states.append((caption, margins, d.qpos.copy(), contact_points, forces))
        # framed on the object and its contacts (not every body: a forearm or a mount far away)
        cloud.append(np.vstack([contact_points, d.xpos[obj] - radius, d.xpos[obj] + radius]))
    cloud = np.vstack(cloud)
    span = max(float(np.max(np.ptp(cloud, axis=0))), 1e-3)
    scale = 0.25 * span / fmax
    cloud = np.vstack([cloud] + [c - scale * f for *_, c, f in states])
    cam = _camera(cloud, manifold.grasp.spec.planar)
    strip = Image.new("RGB", (width * len(states), height + 28), "white")
    draw = ImageDraw.Draw(strip)
    try:
        font = ImageFont.load_default(size=18)
    except TypeError:  # Pillow < 10.1: the bitmap font
        font = ImageFont.load_default()
    for i, (caption, margins, qpos, contact_points, forces) in enumerate(states):
        d.qpos[:] = qpos
        mujoco.mj_forward(m, d)
        renderer.update_scene(d, camera=cam)
        for k, (c, F) in enumerate(zip(contact_points, forces)):
            near = margins is not None and margins[k] < 0.01 * max(float(np.linalg.norm(F)), 1e-12)
            _arrow(renderer.scene, c - scale * F, c, 0.01 * span, (0.9, 0.1, 0.1, 1) if near else (1, 0.55, 0, 1))
        strip.paste(Image.fromarray(renderer.render()), (i * width, 0))
        draw.text((i * width + 8, height + 4), caption, fill="black", font=font)
    renderer.close()
    return strip


def _world_forces(manifold, d, fc) -> tuple[np.ndarray, np.ndarray]:
    """(points, forces) of each contact in world coordinates for the data ``d``."""
    points, forces, start = [], [], 0
    for c in manifold.grasp.material:
        Ro = d.xmat[c.object_body].reshape(3, 3)
        Rc = Ro @ manifold.forces.R_ref[c.object_body].T @ c.frame
        points.append(d.xpos[c.object_body] + Ro @ c.r_object)
        forces.append(Rc @ (c.B.T @ np.asarray(fc)[start : start + c.size])[:3])
        start += c.size
    return np.array(points), np.array(forces)


def render_forces(grasp, cones, result, out: str | Path, *, width: int = 960, height: int = 720, force: bool = False,
                  edges: int = 12) -> Path:
    """A PNG of a contact-force optimization: each friction cone as a wire cone (grey, half-angle
    atan(mu)) opening outward from its contact, the contact forces before (wide, translucent
    purple) and after (narrow green, inside it where they agree) ending on it, each contact's
    number as in the printed table, the hand and object see-through, and a legend with the force
    scale."""
    out = _output(out, force)
    _save(forces_image(grasp, cones, result, width=width, height=height, edges=edges), out)
    return out


def forces_image(grasp, cones, result, *, width: int = 960, height: int = 720, edges: int = 12):
    """The picture of :func:`render_forces` as a PIL image."""
    m, renderer = _offscreen(grasp.scene.model, width, height)
    m.geom_rgba[:, 3] = np.minimum(m.geom_rgba[:, 3], 0.25)  # see-through: the arrows run through the fingertips
    d = mujoco.MjData(m)
    d.qpos[:] = grasp.scene.qpos_ref
    mujoco.mj_forward(m, d)
    points, normals, before = contact_geometry(grasp, cones, result.fc_before)
    _, _, after = contact_geometry(grasp, cones, result.fc)
    # framed on the contacts and the object: the forces are what the picture is for
    obj = grasp.material[0].object_body
    span = max(float(np.max(np.ptp(np.vstack([points, d.xpos[obj]]), axis=0))), 1e-3)
    fmax = max(float(np.linalg.norm(after, axis=1).max()), float(np.linalg.norm(before, axis=1).max()), 1e-12)
    scale, height_cone = 0.45 * span / fmax, 0.5 * span
    grey, rims = (0.85, 0.85, 0.9, 1), []
    for p, n, mu in zip(points, normals, cones.mu):
        slant = height_cone / np.sqrt(1 + mu**2)
        if grasp.spec.planar:  # the cone's two edges in the plane
            t = np.cross([0.0, 0.0, 1.0], n)
            rims.append(np.array([p + slant * (-n + sign * mu * t) for sign in (1.0, -1.0)]))
        else:
            rims.append(cone_mesh(p, -n, float(mu), slant, sides=edges)[0][1:])
    tails = np.vstack([points - scale * before, points - scale * after] + rims)
    cam = _camera(np.vstack([points, d.xpos[obj][None], tails]), grasp.spec.planar, distance=2.2)
    renderer.update_scene(d, camera=cam)
    for p, rim in zip(points, rims):
        for k, v in enumerate(rim):  # the edges from the apex, and the rim joining their ends
            _line(renderer.scene, p, v, 2, grey)
            if not grasp.spec.planar:
                _line(renderer.scene, v, rim[(k + 1) % len(rim)], 2, grey)
    for p, F in zip(points, before):  # wide and translucent, so that an equal "after" shows inside it
        _arrow(renderer.scene, p - scale * F, p, 0.045 * span, (0.65, 0.25, 0.9, 0.5))
    for p, F in zip(points, after):
        _arrow(renderer.scene, p - scale * F, p, 0.018 * span, (0.1, 0.8, 0.3, 1))
    labels = _label_spots(renderer.scene.camera, points, rims, project(renderer.scene.camera, d.xpos[obj], width, height)[0],
                          width, height)
    image = renderer.render()
    renderer.close()
    picture = _numbered(image, labels)
    big = lambda f: float(np.linalg.norm(f, axis=1).max())  # noqa: E731
    return _with_legend(np.asarray(picture), f"contact forces before: wide purple (largest {big(before):.3g} N);  after: "
                                             f"narrow green (largest {big(after):.3g} N);  friction cones: grey;  "
                                             "numbers as in the table")


def _label_spots(cameras, points, rims, centre, width: int, height: int) -> np.ndarray:
    """Where each contact's number goes in the picture: just beyond the point of its cone's rim
    that lies furthest from the object's centre ``centre`` (pixels), off the arrows inside the cone."""
    spots = []
    for p, rim in zip(points, rims):
        apex = project(cameras, p, width, height)[0]
        ring = project(cameras, rim, width, height)
        far = ring[np.nanargmax(np.linalg.norm(ring - centre, axis=1))]
        out = far - apex
        spots.append(far + 14.0 * out / max(float(np.linalg.norm(out)), 1e-9))
    margin = 0.03 * min(width, height)  # inside the picture, above the legend's band
    return np.clip(np.array(spots), [margin, margin], [width - margin, height - 2.5 * margin])


def _numbered(pixels, where: np.ndarray):
    """The picture with each contact's number (0, 1, ...) at its pixel ``where`` (white on a dark disc)."""
    from PIL import Image, ImageDraw, ImageFont

    picture = Image.fromarray(pixels)
    draw = ImageDraw.Draw(picture)
    size = max(12, picture.width // 45)
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: the bitmap font
        font = ImageFont.load_default()
    for k, (x, y) in enumerate(where):
        if np.isfinite(x) and np.isfinite(y):
            r = 0.8 * size
            draw.ellipse([x - r, y - r, x + r, y + r], fill=(30, 30, 30))
            draw.text((x, y), str(k), fill="white", font=font, anchor="mm")
    return picture
