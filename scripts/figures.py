#!/usr/bin/env python3
"""Regenerate the documentation's figures (docs/img) from the bundled models.

    MUJOCO_GL=egl python scripts/figures.py

writes docs/img/steer_rotation.png (the paper's square turned by 0.2 rad through the
kinematic grasp displacements of the fully actuated hand), docs/img/steer_slip.png
(the same grasp loaded sideways until a contact slips) and docs/img/optimize_tripod.png
(the tripod hand's contact forces before and after the contact-force optimization) and, where
Debian's Chromium and playwright are installed, docs/img/viewer_validation.png (the web
viewer opened on a validation recording of the paper's synergy grasp, as `graspkit view --web`
serves it) and docs/img/report.png (the top of `graspkit report`'s page).
"""

from pathlib import Path

from graspkit import assemble_fgm, canonical_form, load_grasp
from graspkit.io.render import render_forces, render_path
from graspkit.quality.optimization import optimize_forces
from graspkit.sim.manifold import Manifold
from graspkit.sim.steering import LoadPath, ObjectMotion, steer

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "img"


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
    browser_figures()


def browser_figures() -> None:
    """Screenshots in headless Chromium: the web viewer on a recording, and the report."""
    import shutil
    import subprocess
    import sys
    import tempfile
    import time

    chromium = shutil.which("chromium")
    try:
        from playwright.sync_api import sync_playwright
    except ModuleNotFoundError:
        chromium = None
    if chromium is None:
        print("figures: no Chromium/playwright: the viewer and report screenshots are not redrawn")
        return
    from graspkit.cli import main as graspkit

    flags = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--no-first-run", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
    spec = ROOT / "models" / "seed_power_grasp_synergy.toml"
    with tempfile.TemporaryDirectory() as tmp:
        rrd, html = Path(tmp) / "v.rrd", Path(tmp) / "r.html"
        graspkit(["validate", str(spec), "--rrd", str(rrd)])
        graspkit(["report", str(spec), "-o", str(html)])
        viewer = subprocess.Popen([sys.executable, "-m", "graspkit", "view", str(rrd), "--web", "--port", "9411",
                                   "--grpc-port", "9412"])
        try:
            time.sleep(4)
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=chromium, args=flags)
                page = browser.new_page(viewport={"width": 1400, "height": 860})
                page.goto("http://127.0.0.1:9411/?url=rerun+http://127.0.0.1:9412/proxy")
                time.sleep(25)
                page.screenshot(path=str(OUT / "viewer_validation.png"))
                page.goto(html.as_uri(), wait_until="load")
                page.screenshot(path=str(OUT / "report.png"))
                browser.close()
        finally:
            viewer.terminate()
    print(OUT / "viewer_validation.png", OUT / "report.png")


if __name__ == "__main__":
    main()
