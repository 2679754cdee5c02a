"""Rerun recordings (``.rrd``) of grasps, replays and subspace patterns.

Entity layout (open the file with ``graspkit view FILE.rrd``)::

    world/<body>                   Transform3D per time (timeline ``sim_time``)
    world/<body>/<geom>            Mesh3D (trimesh from MuJoCo's geoms, mesh geoms included)
    contacts/points                Points3D at the contact points
    contacts/preload               Arrows3D: the preload fc0 (force part, world)
    contacts/predicted             Arrows3D: fc0 + predicted dfc of the current case
    contacts/simulated             Arrows3D: the contact forces of the replay
    residual/<case>/<amplitude>    Scalars: log10 of the static force residual during a replay
    error/<case>/<variable>        Scalars: relative error per amplitude (timeline ``amplitude``)
    convergence/...                LineStrips2D: the log-log convergence plot (static)
    legend                         TextDocument: what the arrows' colours mean
    log                            TextLog: settings and results (each on ``sim_time`` too)

Arrows are drawn at ``arrow_scale`` [m/N], by default a fifth of the model extent per largest
preload (or 1 N), each ending on its contact point from outside the object, so that the object
does not hide it. Each recording carries a blueprint (:mod:`graspkit.io.blueprint`): the 3D view
framed on the grasp, and beside it what that recording is for. Rerun is imported here only,
never by ``import graspkit``.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ..errors import GraspkitError, InputError
from .atomic import atomic_path, check_writable
from .blueprint import (
    LEGEND,
    forces_blueprint,
    log_convergence,
    path_blueprint,
    subspace_blueprint,
    validation_blueprint,
)
from .blueprint import camera as _camera
from .geometry import basis_scale, cone_mesh, contact_geometry

__all__ = ["RecordingError", "Recorder", "geom_mesh"]


class RecordingError(GraspkitError):
    """A recording cannot be written (the file exists, the folder is missing...)."""


def geom_mesh(m: mujoco.MjModel, g: int):
    """A trimesh of geom ``g`` in its own frame, or None for geoms without a surface."""
    import trimesh

    t, size = int(m.geom_type[g]), m.geom_size[g]
    T = mujoco.mjtGeom
    if t == T.mjGEOM_BOX:
        return trimesh.creation.box(extents=2 * size)
    if t == T.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    if t == T.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[16, 8])
    if t == T.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=24)
    if t == T.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        mesh.apply_scale(size)
        return mesh
    if t == T.mjGEOM_PLANE:
        ext = [2 * s if s > 0 else 10.0 for s in size[:2]]
        mesh = trimesh.creation.box(extents=[ext[0], ext[1], 1e-3])
        mesh.apply_translation([0, 0, -5e-4])
        return mesh
    if t == T.mjGEOM_MESH:
        k = m.geom_dataid[g]
        v0, nv = m.mesh_vertadr[k], m.mesh_vertnum[k]
        f0, nf = m.mesh_faceadr[k], m.mesh_facenum[k]
        return trimesh.Trimesh(vertices=m.mesh_vert[v0 : v0 + nv].copy(), faces=m.mesh_face[f0 : f0 + nf].copy(), process=False)
    return None


def _xyzw(wxyz) -> list[float]:
    w, x, y, z = (float(v) for v in wxyz)
    return [x, y, z, w]


class Recorder:
    """Writes one ``.rrd`` file (no viewer needed). Refuses to overwrite unless ``force``. The
    recording goes to a temporary file beside ``path`` that replaces it at :meth:`close`; used as
    a context manager, a block that fails (or Ctrl-C) removes it, and ``path`` is as it was."""

    def __init__(self, path: str | Path, *, force: bool = False, application_id: str = "graspkit"):
        import rerun as rr

        self.rr = rr
        self.path = Path(path)
        if self.path.suffix != ".rrd":
            raise RecordingError(f"{self.path}: a recording file ends in .rrd")
        if self.path.exists() and not force:
            raise RecordingError(f"{self.path} exists; refusing to overwrite it (pass --force)")
        try:
            check_writable(self.path)
        except InputError as exc:
            raise RecordingError(str(exc)) from None
        self._atomic = atomic_path(self.path)
        self._tmp = self._atomic.__enter__()
        self.rec = rr.RecordingStream(application_id)
        self.rec.save(str(self._tmp))
        self.time_offset = 0.0
        self.arrow_scale = 1.0
        self._bodies: list[int] = []
        self._now = 0.0
        self.rec.log("legend", rr.TextDocument(LEGEND, media_type="text/markdown"), static=True)

    # --- scene ----------------------------------------------------------------------------------
    def log_scene(self, m: mujoco.MjModel, *, bodies=None) -> None:
        """Static meshes of every geom of ``bodies`` (default all but the world's static geoms)."""
        rr = self.rr
        escape = rr.escape_entity_path_part  # MJCF names may hold spaces and colons ("robot0:hand mount")
        names = [escape(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}") for b in range(m.nbody)]
        self._names = names
        self._bodies = list(range(1, m.nbody)) if bodies is None else list(bodies)
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            if b not in self._bodies and b != 0:
                continue
            if m.geom_group[g] >= 3:  # MuJoCo's convention: groups 3+ are collision-only
                continue
            mesh = geom_mesh(m, g)
            if mesh is None:
                continue
            gname = escape(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}")
            path = f"world/{names[b]}/{gname}" if b else f"world/{gname}"
            rgba = np.clip(m.geom_rgba[g], 0, 1)
            rgba[3] = min(rgba[3], SEE_THROUGH)  # the arrows' heads end inside the fingertips: seen through them
            rgba = (rgba * 255).astype(np.uint8)
            self.rec.log(path, rr.Transform3D(translation=m.geom_pos[g], quaternion=_xyzw(m.geom_quat[g])), static=True)
            self.rec.log(
                path,
                rr.Mesh3D(
                    vertex_positions=np.asarray(mesh.vertices, dtype=np.float32),
                    triangle_indices=np.asarray(mesh.faces, dtype=np.uint32),
                    vertex_normals=np.asarray(mesh.vertex_normals, dtype=np.float32),
                    albedo_factor=rgba,
                ),
                static=True,
            )

    def set_time(self, t: float) -> None:
        self._now = self.time_offset + float(t)
        self.rec.set_time("sim_time", duration=self._now)

    def send_blueprint(self, blueprint) -> None:
        """The layout the viewer opens with (:mod:`graspkit.io.blueprint`)."""
        self.rec.send_blueprint(blueprint, make_active=True, make_default=True)

    def set_step(self, k: int) -> None:
        """The ``step`` timeline: point k of a steered path."""
        self.rec.set_time("step", sequence=int(k))

    def log_bodies(self, d: mujoco.MjData) -> None:
        for b in self._bodies:
            self.rec.log(f"world/{self._names[b]}", self.rr.Transform3D(translation=d.xpos[b], quaternion=_xyzw(d.xquat[b])))

    # --- contacts ---------------------------------------------------------------------------------
    def log_contacts(self, name: str, points, forces, color, *, lane: float = 0, group: str = "contacts") -> None:
        """Arrows for contact forces, at ``group/name``: ``forces`` (n, 3) world [N] at ``points``
        (n, 3). Series that overlay (preload, predicted, simulated; before, after) each get a
        ``lane``: lane k is drawn shifted by k times three arrow radii across its force, so that
        equal forces show side by side."""
        rr = self.rr
        radius = 0.012 * self.arrow_scale_length
        vectors = np.asarray(forces, dtype=float) * self.arrow_scale
        ends = np.asarray(points, dtype=float) + lane * 3.0 * radius * _across(vectors)
        self.rec.log(f"{group}/{name}", rr.Arrows3D(origins=ends - vectors, vectors=vectors,
                                                     colors=[color] * len(points), radii=radius))

    def log_points(self, points) -> None:
        """The contact points, each labelled with its number (as in the printed tables)."""
        self.rec.log("contacts/points", self.rr.Points3D(np.asarray(points), radii=0.01 * self.arrow_scale_length,
                                                         colors=[(30, 30, 30)] * len(points),
                                                         labels=[str(k) for k in range(len(points))],
                                                         show_labels=True))

    def text(self, message: str, *, level: str = "INFO") -> None:
        self.rec.set_time("sim_time", duration=self._now)  # the text view shows the sim_time timeline
        self.rec.log("log", self.rr.TextLog(message, level=level))

    def scalar(self, path: str, value: float) -> None:
        self.rec.log(path, self.rr.Scalars(float(value)))

    def close(self) -> None:
        """Finish the recording and put it at its path."""
        self.rec.flush()
        self.rec.disconnect()
        self._atomic.__exit__(None, None, None)

    def abort(self) -> None:
        """Drop the recording: the temporary file goes, ``path`` stays as it was."""
        self.rec.disconnect()
        self._atomic.__exit__(RecordingError, RecordingError("aborted"), None)

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        if kind is None:
            self.close()
        else:
            self.abort()
        return False

    @property
    def arrow_scale_length(self) -> float:
        return getattr(self, "_extent", 1.0)

    def configure(self, *, extent: float, force: float) -> None:
        self._extent = float(extent)
        self.arrow_scale = 0.2 * float(extent) / (force if force > 0 else 1.0)


#: the opacity of every body (see-through, as in graspkit's pictures)
SEE_THROUGH = 0.55

PRELOAD, PREDICTED, SIMULATED = (120, 120, 120, 255), (60, 130, 255, 255), (255, 90, 40, 255)


def _across(vectors: np.ndarray) -> np.ndarray:
    """A unit direction across each vector (n, 3): across it and the world z axis (x where the
    vector is along z); 0 for a zero vector."""
    side = np.cross(vectors, [0.0, 0.0, 1.0])
    along_z = np.linalg.norm(side, axis=1) < 1e-9 * np.maximum(np.linalg.norm(vectors, axis=1), 1e-300)
    side[along_z] = np.cross(vectors[along_z], [1.0, 0.0, 0.0])
    norms = np.linalg.norm(side, axis=1, keepdims=True)
    return np.divide(side, norms, out=np.zeros_like(side), where=norms > 0)


def _eye(m: mujoco.MjModel, d: mujoco.MjData, points, planar: bool):
    """The camera on the contacts and every body's origin near them (the object and the fingers)."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    span = max(float(np.max(np.ptp(points, axis=0))) if len(points) > 1 else 0.0, 0.05 * float(m.stat.extent))
    centre = points.mean(axis=0)
    near = d.xpos[1:][np.linalg.norm(d.xpos[1:] - centre, axis=1) < 2.0 * span]
    return _camera(np.vstack([points, near]) if near.size else points, planar)


class ValidationRecording:
    """Callbacks for :func:`graspkit.sim.validation.validate` that log every replay to a recorder:
    bodies and simulated contact forces along ``sim_time`` (runs one after another), the
    predicted forces of each case, the residual, and at the end the relative errors."""

    def __init__(self, recorder: Recorder, replay, *, frame_every: float | None = None):
        self.rec, self.replay = recorder, replay
        grasp = replay.grasp
        force = float(np.max(np.abs(grasp.fc))) if np.any(grasp.fc) else 1.0
        recorder.configure(extent=float(replay.model.stat.extent), force=force)
        recorder.log_scene(replay.model)
        self.frame_every = frame_every if frame_every is not None else replay.frame_period
        self._last = 0.0
        self._label = ""
        self._cases: list[str] = []
        self._points: dict[str, int] = {}  # residual points per replay: one for statics, many for dynamics
        self._finals: dict[str, float] = {}  # the last residual of every replay
        recorder.set_time(0.0)
        replay.data.qpos[:] = replay.qpos_ref
        mujoco.mj_kinematics(replay.model, replay.data)
        points, forces = replay.forces.world_forces(replay.fc0)
        recorder.log_points(points)
        recorder.log_contacts("preload", points, forces, PRELOAD, lane=-1)
        recorder.text(f"grasp {grasp.spec.path}: {len(grasp.contacts)} contacts, joints {', '.join(grasp.joints)}")
        recorder.text(
            f"settings: {replay.settings()}, conventions jacobian={grasp.spec.conventions.jacobian} "
            f"wrench={grasp.spec.conventions.wrench}, reference residual {replay.reference_residual():.2e}"
        )
        for note in grasp.notes + tuple(getattr(replay, "notes", ())):
            recorder.text(f"note: {note}")

    def start_case(self, label: str, amplitude: float, dw, dref, pred: dict) -> None:
        self.rec.time_offset += self._last + (self.frame_every or 0.0)
        self._last = 0.0
        self._label = f"{label}@{amplitude:g}"
        escape = self.rec.rr.escape_entity_path_part
        self._case, self._amplitude = escape(label), escape(f"a={amplitude:g}")
        if label not in self._cases:
            self._cases.append(label)
        self.rec.set_time(0.0)
        d = self.replay.data
        d.qpos[:] = self.replay.qpos_ref
        mujoco.mj_kinematics(self.replay.model, d)
        points, forces = self.replay.forces.world_forces(self.replay.fc0 + pred["fc"])
        self.rec.log_contacts("predicted", points, forces, PREDICTED)
        self.rec.text(f"case {label} at amplitude {amplitude:g}: dw = {np.round(dw, 6).tolist()}, "
                      f"d{self.replay.reference} = {np.round(dref, 6).tolist()}")

    def frame(self, t: float, replay, state: dict) -> None:
        self._last = t
        self.rec.set_time(t)
        self.rec.log_bodies(replay.data)
        points, forces = replay.forces.world_forces(state["fc"])
        self.rec.log_contacts("simulated", points, forces, SIMULATED, lane=1)
        # every replay's state keeps its static residual (rigid joints and statics: reduced, relative)
        residual = state["residual"]
        size = float(np.max(np.abs(residual))) if np.size(residual) else 0.0
        if size > 0:  # log10: a residual of 1e-13 next to one of 1e-3 (an exact 0 has no point)
            path = f"residual/{self._case}/{self._amplitude}"
            self._points[path] = self._points.get(path, 0) + 1
            self.rec.scalar(path, np.log10(size))
        self._finals[self._label] = size

    def finish(self, validation) -> None:
        rec = self.rec
        for case in validation.cases:
            for k in range(len(case.amplitudes)):
                rec.rec.set_time("amplitude", sequence=k)
                for v, errs in case.relative_error.items():
                    if errs is not None:
                        rec.scalar(f"error/{case.label}/{v}", errs[k])
        rec.rec.reset_time()
        dynamic = any(n > 1 for n in self._points.values())
        if self._finals and not dynamic:  # one point per replay is no plot: said in the log instead
            rec.text("static residual of each replay (max |.|): "
                     + ", ".join(f"{k} {v:.2g}" for k, v in self._finals.items()))
        rec.text(validation.report())
        log_convergence(rec.rec, validation)
        replay = self.replay
        replay.data.qpos[:] = replay.qpos_ref
        mujoco.mj_kinematics(replay.model, replay.data)
        points, _ = replay.forces.world_forces(replay.fc0)
        rec.send_blueprint(validation_blueprint(self._cases if dynamic else [], _eye(replay.model, replay.data, points,
                                                                                     replay.grasp.spec.planar)))


def record_subspace(recorder: Recorder, grasp, subspace, *, frames: int = 40) -> None:
    """Each basis vector of ``subspace`` as a loop of motion and force (like the paper's Fig. 3):
    q = q_ref + s alpha dq, u = s alpha du, fc = fc0 + s alpha dfc, s = sin(2 pi t), one second
    of ``sim_time`` per basis vector, alpha chosen so that the motion or the force change shows."""
    from ..sim.springs import SpringReplay

    replay = SpringReplay(grasp)
    m, d = replay.model, replay.data
    extent = float(m.stat.extent)
    force = float(np.max(np.abs(grasp.fc))) if np.any(grasp.fc) else 1.0
    recorder.configure(extent=extent, force=force)
    recorder.log_scene(m)
    recorder.text(f"subspace {subspace.name}: dim {subspace.dim} (zero: {', '.join(subspace.zero)}; "
                  f"non-zero: {', '.join(subspace.nonzero) or 'none'})")
    for k in range(subspace.dim):
        v = subspace.vector(k)
        alpha = basis_scale(grasp, v, extent)
        recorder.text(f"basis vector {k}: alpha = {alpha:.3g}; dq = {np.round(v['q'], 4).tolist()}, "
                      f"du = {np.round(v['u'], 4).tolist()}, dfc = {np.round(v['fc'], 4).tolist()}")
        for j in range(frames + 1):
            s = np.sin(2 * np.pi * j / frames)
            qvel = np.zeros(m.nv)
            qvel[replay.hand_dofs] = s * alpha * v["q"]
            qvel[replay.object_dofs] = s * alpha * v["u"]
            d.qpos[:] = replay.qpos_ref
            mujoco.mj_integratePos(m, d.qpos, qvel, 1.0)
            mujoco.mj_kinematics(m, d)
            recorder.set_time(k + j / frames)
            recorder.log_bodies(d)
            points, forces = replay.forces.world_forces(replay.fc0 + s * alpha * v["fc"])
            recorder.log_contacts("pattern", points, forces, SIMULATED)
            recorder.scalar(f"pattern/{subspace.name}/amplitude", s * alpha)
    d.qpos[:] = replay.qpos_ref
    mujoco.mj_kinematics(m, d)
    points, _ = replay.forces.world_forces(replay.fc0)
    recorder.send_blueprint(subspace_blueprint(subspace.name, _eye(m, d, points, grasp.spec.planar)))


def record_path(recorder: Recorder, manifold, path) -> None:
    """A steered path (:func:`graspkit.sim.steering.steer`) on the ``step`` timeline: the hand and
    object at every point, the contact forces as arrows, and per contact its friction margin."""
    m, d = manifold.model, manifold.data
    force = float(np.max(np.abs(manifold.fc0))) if np.any(manifold.fc0) else 1.0
    recorder.configure(extent=float(m.stat.extent), force=force)
    recorder.log_scene(m)
    recorder.set_step(0)
    recorder.text(f"steering: {path.goal}; {'reached' if path.reached else 'not reached'}"
                  + (f"; stopped: {path.stopped}" if path.stopped else ""))
    for k, p in enumerate(path.points):
        recorder.set_step(k)
        manifold.place(p.values["q"], p.values["u"])
        recorder.log_bodies(d)
        points, forces = manifold.forces.world_forces(manifold.fc0 + p.values["fc"])
        recorder.log_contacts("steered", points, forces, SIMULATED)
        recorder.scalar("path/s", p.s)
        if p.residual > 0:  # an exact 0 has no logarithm: no point
            recorder.scalar("path/log10_residual", np.log10(float(p.residual)))
        for i, margin in enumerate(p.margins):
            if np.isfinite(margin):
                recorder.scalar(f"margins/contact{i}", margin)
    first = path.points[0]
    manifold.place(first.values["q"], first.values["u"])
    points, _ = manifold.forces.world_forces(manifold.fc0 + first.values["fc"])
    margins = [m_ for p in path.points for m_ in p.margins if np.isfinite(m_)]
    top = 1.1 * max(margins) if margins and max(margins) > 0 else 1.0
    recorder.send_blueprint(path_blueprint(_eye(m, d, points, manifold.grasp.spec.planar), top))


BEFORE, AFTER, CONE = (170, 70, 230, 255), (40, 200, 90, 255), (200, 200, 210, 90)


def record_forces(recorder: Recorder, grasp, cones, result) -> None:
    """A contact-force optimization (:func:`graspkit.quality.optimization.optimize_forces`): the
    scene at the reference, every friction cone as a mesh opening outward from its contact (a
    force inside it points into the object from inside the cone), and the contact forces before
    (purple) and after (green) as arrows ending on their contacts."""
    m, d = grasp.scene.model, mujoco.MjData(grasp.scene.model)
    d.qpos[:] = grasp.scene.qpos_ref
    mujoco.mj_kinematics(m, d)
    extent = float(m.stat.extent)
    fmax = max(float(np.abs(result.fc).max()), float(np.abs(result.fc_before).max()), 1e-12)
    recorder.configure(extent=extent, force=fmax)
    recorder.log_scene(m)
    recorder.set_time(0.0)  # on the timeline the view shows (else only on Rerun's log_tick: not drawn)
    recorder.log_bodies(d)
    scale = recorder.arrow_scale
    points, normals, before = contact_geometry(grasp, cones, result.fc_before)
    _, _, after = contact_geometry(grasp, cones, result.fc)
    frame = [points, points - scale * before, points - scale * after]  # what the camera frames
    for i, (p, n, mu) in enumerate(zip(points, normals, cones.mu)):
        vertices, triangles = cone_mesh(p, -n, float(mu), 0.15 * extent / np.sqrt(1 + float(mu) ** 2))
        frame.append(vertices)
        recorder.rec.log(f"cones/contact{i}", recorder.rr.Mesh3D(vertex_positions=vertices.astype(np.float32),
                                                                 triangle_indices=triangles, albedo_factor=CONE))
    recorder.log_points(points)
    for name, forces, color, lane in (("before", before, BEFORE, -0.5), ("after", after, AFTER, 0.5)):
        recorder.log_contacts(name, points, forces, color, lane=lane, group="forces")  # side by side
    recorder.send_blueprint(forces_blueprint(_eye(m, d, np.vstack(frame), grasp.spec.planar)))
    for i, (a, b) in enumerate(zip(result.margins_before, result.margins)):
        recorder.text(f"contact {i}: friction margin {a:.4g} N before, {b:.4g} N after")
    recorder.text(("feasible" if result.feasible else f"NOT FEASIBLE: {result.note}")
                  + f"; optimal reference input {np.round(result.y, 6).tolist()}")
