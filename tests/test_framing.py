"""Pictures framed on what they are for: on every bundled hand, the object (with its contacts)
lies wholly inside the grasp picture and the filmstrip frames, and fills a set share of them;
measured on MuJoCo's segmentation rendering (which geom each pixel shows) with the camera each
picture used, not on the camera's own arithmetic."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
# one spec per distinct hand scene of models/
SCENES = ["seed_power_grasp", "seed_adaptive_synergy", "seed_coupled_joints", "tripod_hand", "shadow_hand_grasp",
          "shadow_hand_pinch_rolling", "mpl_hand_grasp", "adroit_hand_pinch"]
SHARE = 0.3  # the object's box spans at least this share of the picture's width or height
W, H = 320, 240


def _object_box(grasp, camera, qpos):
    from graspkit.io import render

    m, r = render._offscreen(grasp.scene.model, W, H)
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    r.enable_segmentation_rendering()
    r.update_scene(d, camera=camera)
    ids = r.render()[:, :, 0]
    r.close()
    obj = [g for g in range(m.ngeom) if m.geom_bodyid[g] == grasp.scene.object_body]
    ys, xs = np.nonzero(np.isin(ids, obj))
    assert xs.size, "the object is not in the picture"
    return xs.min(), xs.max(), ys.min(), ys.max()


def _cameras(monkeypatch):
    from graspkit.io import render

    seen = []
    real = render._camera

    def spy(*args, **kwargs):
        seen.append(real(*args, **kwargs))
        return seen[-1]

    monkeypatch.setattr(render, "_camera", spy)
    return seen


@pytest.mark.parametrize("name", SCENES)
def test_pictures_are_framed_on_the_object_and_its_contacts(name, monkeypatch):
    from graspkit.io import render
    from graspkit.scene.grasp import load_grasp
    from graspkit.sim.manifold import Manifold

    grasp = load_grasp(ROOT / "models" / f"{name}.toml", progress=lambda s: None)
    seen = _cameras(monkeypatch)
    render.grasp_image(grasp, width=W, height=H)
    if grasp.spec.conventions.contact != "rolling":  # filmstrips draw the manifold (material points only)
        manifold = Manifold(grasp)
        zero = {"q": np.zeros(len(manifold.hand_qpos)), "u": np.zeros(len(manifold.chain_qpos)),
                "fc": np.zeros(grasp.fc.size)}
        render.filmstrip(manifold, [(zero, "reference", None)], W, H)
    for what, camera in zip(("grasp picture", "filmstrip"), seen):
        x0, x1, y0, y1 = _object_box(grasp, camera, grasp.scene.qpos_ref)
        inside = x0 > 0 and y0 > 0 and x1 < W - 1 and y1 < H - 1
        share = max((x1 - x0 + 1) / W, (y1 - y0 + 1) / H)
        assert inside, f"{name} {what}: the object touches the picture's edge (box x {x0}-{x1}, y {y0}-{y1})"
        assert share >= SHARE, f"{name} {what}: the object spans {share:.2f} of the picture; expected at least {SHARE}"
