"""Rerun recordings, read back with rerun.chunk.RrdReader; pictures; the viewer command."""

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from graspkit.cli import main
from graspkit.cli.view import view_command, viewer_url

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "models" / "seed_power_grasp_synergy.toml"


def read(path):
    import rerun.chunk

    entities, timelines, columns = {}, set(), {}
    for chunk in rerun.chunk.RrdReader(path).stream():
        batch = chunk.to_record_batch()
        entities[chunk.entity_path] = entities.get(chunk.entity_path, 0) + chunk.num_rows
        timelines |= set(chunk.timeline_names)
        for name in batch.schema.names:
            columns.setdefault(chunk.entity_path, set()).add(name)
    return entities, timelines, columns


def text_log(path):
    import rerun.chunk

    out = []
    for chunk in rerun.chunk.RrdReader(path).stream():
        if chunk.entity_path == "/log":
            batch = chunk.to_record_batch()
            name = [n for n in batch.schema.names if n.endswith(":text")][0]
            out += [t for row in batch.column(name).to_pylist() for t in row]
    return "\n".join(out)


@pytest.fixture(scope="module")
def validation_rrd(tmp_path_factory):
    path = tmp_path_factory.mktemp("rrd") / "validation.rrd"
    assert main(["validate", str(SPEC), "--dsigma-r", "1", "--amplitudes", "0.002,0.001", "--mode", "springs",
                 "--rrd", str(path)]) == 0
    return path


def test_validation_recording_holds_scene_forces_and_errors(validation_rrd):
    entities, timelines, columns = read(validation_rrd)
    assert "sim_time" in timelines and "amplitude" in timelines
    meshes = [e for e, cols in columns.items() if any(c.startswith("Mesh3D:") for c in cols)]
    assert len(meshes) == 9  # the square and the eight capsule links
    assert "/world/object/square" in meshes and "/world/f1l4/f1g4" in meshes
    assert entities["/world/object"] > 10  # the object's transform along sim_time
    for name in ("preload", "predicted", "simulated"):
        assert any(c.startswith("Arrows3D:") for c in columns[f"/contacts/{name}"]), name
    assert any(e.startswith("/residual/") for e in entities)
    assert "/error/input/fc" in entities
    log = text_log(validation_rrd)
    assert "case input at amplitude 0.002" in log and "validation by simulation" in log
    assert "settings: mode springs" in log and "reference residual" in log


def test_recording_refuses_to_overwrite(validation_rrd, capsys):
    assert main(["validate", str(SPEC), "--dsigma-r", "1", "--rrd", str(validation_rrd)]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err


def test_animate_subspace_like_fig_3(tmp_path):
    path = tmp_path / "kgd.rrd"
    assert main(["animate", str(ROOT / "models" / "seed_power_grasp.toml"), "--subspace", "kinematic_grasp",
                 "--rrd", str(path)]) == 0
    entities, timelines, columns = read(path)
    assert "sim_time" in timelines
    assert entities["/world/object"] == 3 * 41  # 3 basis vectors, 41 frames each
    log = text_log(path)
    assert log.count("basis vector") == 3 and "subspace kinematic_grasp: dim 3" in log
    assert main(["animate", str(ROOT / "models" / "seed_power_grasp_synergy.toml"), "--subspace", "kinematic_grasp",
                 "--rrd", str(tmp_path / "x.rrd")]) == 2


def test_render_draws_the_grasp_with_forces(tmp_path):
    from PIL import Image

    path = tmp_path / "seed.png"
    assert main(["render", str(ROOT / "models" / "seed_power_grasp.toml"), "-o", str(path), "--width", "320",
                 "--height", "240"]) == 0
    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    assert image.shape == (240, 320, 3) and image.std() > 10
    orange = (image[..., 0] > 200) & (image[..., 1] > 90) & (image[..., 1] < 190) & (image[..., 2] < 80)
    assert orange.sum() > 50  # the preload arrows
    assert main(["render", str(ROOT / "models" / "seed_power_grasp.toml"), "-o", str(path)]) == 2


def test_view_command_and_errors(tmp_path, capsys, monkeypatch):
    cmd = view_command("x.rrd", web=True, port=9091)
    direct = cmd[0].endswith("rerun_cli/rerun") and cmd[1] == "x.rrd"  # the viewer itself: it dies with graspkit
    assert (direct or cmd[:3] == [sys.executable, "-m", "rerun"]) and "--bind" in cmd and "127.0.0.1" in cmd
    assert direct or not sys.platform.startswith("linux")
    assert viewer_url(9091, 9877) == "http://127.0.0.1:9091/?url=rerun+http://127.0.0.1:9877/proxy"
    assert main(["view", str(tmp_path / "none.rrd")]) == 2
    assert "no such recording" in capsys.readouterr().err
    (tmp_path / "r.rrd").write_bytes(b"")
    assert main(["view", str(tmp_path / "r.rrd")]) == 2
    assert "not a Rerun recording" in capsys.readouterr().err
    (tmp_path / "r.rrd").write_bytes(b"RRF2" + bytes(12))
    monkeypatch.delenv("DISPLAY", raising=False)
    assert main(["view", str(tmp_path / "r.rrd")]) == 2
    assert "--web" in capsys.readouterr().err


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_web_viewer_serves_on_localhost(validation_rrd):
    import signal

    port, grpc_port = free_port(), free_port()
    # its own session: the rerun wrapper starts a viewer binary, and both must end with the test
    proc = subprocess.Popen(view_command(str(validation_rrd), web=True, port=port, grpc_port=grpc_port),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ),
                            start_new_session=True)
    try:
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1):
                    break
            except OSError:
                time.sleep(0.3)
        else:
            pytest.fail("the web viewer did not listen on 127.0.0.1")
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=10)


def test_mesh_geoms_become_meshes(tmp_path):
    """A mesh geom (an STL written with trimesh) is logged with its own vertices and faces."""
    import mujoco
    import rerun.chunk
    import trimesh

    from graspkit.io.recording import Recorder, geom_mesh

    trimesh.creation.icosahedron().apply_scale(0.05).export(tmp_path / "gem.stl")
    xml = f"""<mujoco><asset><mesh name="gem" file="{tmp_path / 'gem.stl'}"/></asset><worldbody>
      <body name="b"><freejoint/><geom name="g" type="mesh" mesh="gem"/></body>
      <geom name="floor" type="plane" size="1 1 0.1"/></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    mesh = geom_mesh(m, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "g"))
    assert len(mesh.faces) == 20 and len(mesh.vertices) == 12
    rec = Recorder(tmp_path / "m.rrd")
    rec.log_scene(m)
    rec.close()
    rows = {}
    for chunk in rerun.chunk.RrdReader(tmp_path / "m.rrd").stream():
        batch = chunk.to_record_batch()
        if "Mesh3D:triangle_indices" in batch.schema.names:
            rows[chunk.entity_path] = len(batch.column("Mesh3D:triangle_indices").to_pylist()[0])
    assert rows["/world/b/g"] == 20 and "/world/floor" in rows


def test_entity_paths_escape_mjcf_names(tmp_path, capfd):
    """MJCF names may hold spaces and colons (the Shadow hand's "robot0:hand mount")."""
    import mujoco

    from graspkit.io.recording import Recorder

    m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body name="robot0:hand mount"><freejoint/>'
                                       '<geom name="pad 1" size=".1"/></body></worldbody></mujoco>')
    rec = Recorder(tmp_path / "names.rrd")
    rec.log_scene(m)
    rec.log_bodies(mujoco.MjData(m))
    rec.close()
    assert "Unescaped" not in capfd.readouterr().err
    assert (tmp_path / "names.rrd").stat().st_size > 0


def _hues(path):
    """Pixels of the frames' normal axis (red) and of the preload arrows (orange)."""
    from PIL import Image

    a = np.asarray(Image.open(path).convert("RGB")).astype(float)
    R, G, B = a[..., 0], a[..., 1], a[..., 2]
    red = int(np.sum((R > 90) & (R > 3 * G) & (R > 3 * B)))
    orange = int(np.sum((R > 100) & (G > 0.35 * R) & (G < 0.75 * R) & (B < 0.3 * R)))
    return red, orange


@pytest.mark.parametrize(("name", "least"), [("seed_power_grasp.toml", (500, 2000)), ("tripod_hand.toml", (3, 100)),
                                             ("shadow_hand_grasp.toml", (200, 300))])
def test_render_shows_every_frame_and_preload_arrow(tmp_path, name, least):
    """Frames and arrows are drawn from the contacts outward through see-through geometry (they
    used to point into the object and vanish: 0 red pixels on the tripod and the Shadow hand).
    The tripod's three normals run along its fingertip pads, which hide most of their red; the
    Shadow hand's ten run through its see-through fingers (a frame on the ball: they are scaled to it)."""
    from test_models import needs

    needs(ROOT / "models" / name)
    path = tmp_path / "grasp.png"
    assert main(["render", str(ROOT / "models" / name), "-o", str(path), "--width", "640", "--height", "480"]) == 0
    red, orange = _hues(path)
    assert red >= least[0] and orange >= least[1], (red, orange)


def test_every_recording_carries_its_blueprint_legend_and_convergence_plot(validation_rrd, tmp_path):
    import rerun.chunk

    assert len(rerun.chunk.RrdReader(validation_rrd).blueprints()) == 1
    entities, _, columns = read(validation_rrd)
    assert "/legend" in entities and any(e.startswith("/convergence/input/") for e in entities)
    assert any(c.startswith("LineStrips2D:") for c in columns["/convergence/slope_2"])
    animation = tmp_path / "a.rrd"
    assert main(["animate", str(SPEC), "--subspace", "pure_squeeze", "--rrd", str(animation)]) == 0
    assert len(rerun.chunk.RrdReader(animation).blueprints()) == 1


def test_force_arrows_end_on_their_contacts_from_outside_the_object(validation_rrd):
    """The arrows start outside the object and end at the contact point, so the object hides none;
    preload, predicted and simulated are side by side (lanes across the force, three radii apart),
    so that equal forces do not hide each other."""
    import rerun.chunk

    from graspkit.scene.grasp import load_grasp

    grasp = load_grasp(SPEC)
    points = np.array([c.point for c in grasp.contacts])
    centre = grasp.scene.data.xpos[grasp.scene.object_body]
    ends = {}
    for chunk in rerun.chunk.RrdReader(validation_rrd).stream():
        name = chunk.entity_path.removeprefix("/contacts/")
        if name not in ("preload", "predicted", "simulated") or name in ends:
            continue
        batch = chunk.to_record_batch()
        origins = np.array(batch.column("Arrows3D:origins").to_pylist()[0])
        vectors = np.array(batch.column("Arrows3D:vectors").to_pylist()[0])
        radius = float(np.ravel(batch.column("Arrows3D:radii").to_pylist()[0])[0])
        shift = origins + vectors - points
        assert np.all(np.linalg.norm(shift, axis=1) <= 3 * radius + 1e-9), name  # at its contact, at most a lane off
        across = np.abs(np.sum(shift * vectors, axis=1))  # the lane runs across the force (float32 in the file)
        assert np.all(across <= (1e-4 * np.linalg.norm(shift, axis=1) + 1e-6) * np.linalg.norm(vectors, axis=1)), name
        assert np.all(np.linalg.norm(origins - centre, axis=1) > np.linalg.norm(points - centre, axis=1))
        ends[name] = (origins + vectors, radius)
    assert set(ends) == {"preload", "predicted", "simulated"}, set(ends)
    for a, b in (("preload", "predicted"), ("predicted", "simulated")):
        gap = np.linalg.norm(ends[a][0] - ends[b][0], axis=1)
        assert np.all(gap >= 2 * ends[a][1]), (a, b, gap)  # apart by more than an arrow's width


def test_text_lines_are_on_the_sim_time_timeline(validation_rrd):
    import rerun.chunk

    for chunk in rerun.chunk.RrdReader(validation_rrd).stream():
        if chunk.entity_path == "/log":
            assert "sim_time" in chunk.timeline_names
