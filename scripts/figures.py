#!/usr/bin/env python3
"""Regenerate the README's figures from the bundled models.

    MUJOCO_GL=egl python scripts/figures.py

writes scripts/figures/steer_rotation.png (the paper's square turned by 0.2 rad through the
kinematic grasp displacements of the fully actuated hand), scripts/figures/steer_slip.png
(the same grasp loaded sideways until a contact slips) and scripts/figures/optimize_tripod.png
(the tripod hand's contact forces before and after the contact-force optimization).
"""

from pathlib import Path

from graspkit import assemble_fgm, canonical_form, load_grasp
from graspkit.io.render import render_forces, render_path
from graspkit.quality.optimization import optimize_forces
from graspkit.sim.manifold import Manifold
from graspkit.sim.steering import LoadPath, ObjectMotion, steer

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "scripts" / "figures"


def main() -> None:
    OUT.mkdir(exist_ok=True)
    manifold = Manifold(load_grasp(ROOT / "models" / "seed_power_grasp.toml", progress=lambda s: None))
    for name, goal in (("steer_rotation.png", ObjectMotion([0.0, 0.0, 0.2])), ("steer_slip.png", LoadPath([3.0, 0, 0]))):
        path = steer(manifold, goal)
        print(render_path(manifold, path, OUT / name, width=320, height=280, force=True), "-", path.stopped or "reached")
    tripod = load_grasp(ROOT / "models" / "tripod_hand.toml", progress=lambda s: None)
    cf = canonical_form(assemble_fgm(tripod.model))
    cones = tripod.friction_cones()
    result = optimize_forces(tripod.fc, -cf.R["fc"], cones, fmax=4 * float(abs(tripod.fc).max()))
    print(render_forces(tripod, cones, result, OUT / "optimize_tripod.png", width=640, height=480, force=True))


if __name__ == "__main__":
    main()
