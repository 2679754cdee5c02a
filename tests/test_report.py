"""graspkit report: one self-contained HTML page, checked for content here and, where Chromium is
installed, rendered in a real browser (every image loaded, no console error, not blank), as is
every recording layout in Rerun's web viewer. The screenshots are saved, to look at: into
$GRASPKIT_SCREENSHOTS where it is set, else beside the test's temporary files."""

import os

import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from graspkit.cli import main

pytest.importorskip("matplotlib", reason="graspkit report needs the report extra (matplotlib)")

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "models" / "seed_power_grasp_synergy.toml"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--no-first-run"]


def _keep(shot: bytes, name: str, tmp_path: Path) -> Path:
    folder = Path(os.environ.get("GRASPKIT_SCREENSHOTS") or tmp_path)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.png"
    path.write_bytes(shot)
    return path


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    path = tmp_path_factory.mktemp("report") / "r.html"
    assert main(["report", str(SPEC), "-o", str(path)]) == 0
    return path


def test_the_report_holds_every_section_and_needs_no_other_file(report):
    page = report.read_text()
    for heading in ("In short", "The grasp", "Contacts", "Fundamental Grasp Matrix", "What the hand controls (eq. 19, Sec. 3.2)",
                    "Subspaces (Sec. 4)",
                    "Basis vectors of the subspaces", "Validation", "Quality", "A steered path (Sec. 5)"):
        assert f">{heading}<" in page, heading
    images = re.findall(r"<img alt='([^']*)' src='([^']*)'", page)
    assert {alt for alt, _ in images} >= {"the grasp", "convergence plot", "steered path", "pure_squeeze basis"}
    assert all(src.startswith("data:image/png;base64,") for _, src in images)
    assert not re.search(r"(src|href)=['\"](http|//|file:)", page)  # self-contained
    assert page.count("planar_hard_finger") == 4  # one row per contact
    assert "29 x 33, rank 29" in page and "verdict: the prediction agrees" in page
    # the summary says what the analysis found, with the subspaces' dimensions the table lists
    assert "A planar grasp of the object by 4 contacts" in page and "1 pure squeeze(s)" in page
    assert "Replayed in simulation (statics mode), the prediction agrees" in page
    assert "<td>controllable internal forces</td><td>dfc per dsigma_r (-R_f)</td><td>8 x 1</td><td>1</td>" in page


def test_the_report_refuses_what_it_should(tmp_path, capsys, report):
    assert main(["report", str(SPEC), "-o", str(report)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["report", str(SPEC), "-o", str(tmp_path / "r.pdf")]) == 2
    assert "written as .html" in capsys.readouterr().err


def _browser():
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (.ci/run installs Debian's chromium)")
    playwright = pytest.importorskip("playwright.sync_api", reason="the browser tests drive Chromium with playwright")
    return playwright


def _not_blank(png: bytes) -> bool:
    import io

    from PIL import Image

    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    return pixels.std() > 10 and len(np.unique(pixels.reshape(-1, 3)[::97], axis=0)) > 50


def test_the_report_renders_in_chromium(report, tmp_path):
    sync_api = _browser()
    errors = []
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        page = browser.new_page(viewport={"width": 1300, "height": 900})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(report.as_uri(), wait_until="load")
        images = page.evaluate("() => [...document.images].map(i => [i.alt, i.complete && i.naturalWidth > 0])")
        shot = page.screenshot(full_page=True)
        browser.close()
    _keep(shot, "report", tmp_path)
    assert len(images) >= 5 and all(ok for _, ok in images), images
    assert not errors, errors
    assert _not_blank(shot)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


#: one recording of each layout (graspkit.io.blueprint): the command that writes it
LAYOUTS = {
    "validation": ["validate", SPEC, "--dsigma-r", "1", "--amplitudes", "0.002,0.001"],
    "subspace": ["animate", ROOT / "models" / "seed_power_grasp.toml", "--subspace", "pure_squeeze"],
    "path": ["steer", ROOT / "models" / "seed_power_grasp.toml", "--target-u", "0,0,0.1", "--steps", "5"],
    "forces": ["optimize", ROOT / "models" / "tripod_hand.toml"],
}


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_the_web_viewer_opens_on_each_recording_layout(tmp_path, layout):
    sync_api = _browser()
    rrd = tmp_path / "v.rrd"
    assert main([str(a) for a in LAYOUTS[layout]] + ["--rrd", str(rrd)]) == 0
    port, grpc = _free_port(), _free_port()
    viewer = subprocess.Popen([sys.executable, "-m", "graspkit", "view", str(rrd), "--web", "--port", str(port),
                               "--grpc-port", str(grpc)], stderr=subprocess.PIPE, text=True)
    try:
        line = viewer.stderr.readline()
        url = re.search(r"(http://\S+)", line).group(1)
        assert f"?url=rerun+http://127.0.0.1:{grpc}/proxy" in url  # the page that shows the recording
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                time.sleep(0.5)
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS + ["--use-angle=swiftshader",
                                                                                "--enable-unsafe-swiftshader"])
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(url, wait_until="load")
            page.wait_for_selector("canvas", timeout=60_000)
            time.sleep(15)  # the wasm viewer loads the recording and draws
            shot = page.screenshot()
            browser.close()
        _keep(shot, f"viewer_{layout}", tmp_path)
        assert _not_blank(shot)
    finally:
        viewer.terminate()
        viewer.wait(timeout=30)


def test_a_notebook_displays_an_analysis_a_validation_and_a_path_as_their_report_sections():
    """Jupyter shows _repr_html_: the analysis as the report's tables (the same HTML the report
    holds), the validation and the steered path with their verdict first."""
    from graspkit.analysis import analyze
    from graspkit.io.report import analysis_html
    from graspkit.scene.grasp import load_grasp
    from graspkit.sim.manifold import Manifold
    from graspkit.sim.steering import LoadPath, steer
    from graspkit.sim.validation import validate

    grasp = load_grasp(SPEC, progress=lambda s: None)
    result = analyze(grasp.model, inputs=grasp.inputs)
    shown = result._repr_html_()
    assert analysis_html(result) in shown and "<td>controllable internal forces</td>" in shown
    check = validate(grasp, amplitudes=(0.01, 0.001))
    assert "<b>verdict: the prediction agrees" in check._repr_html_() and "<pre>" in check._repr_html_()
    path = steer(Manifold(grasp), LoadPath([3.0, 0.0, 0.0]), steps=5)
    assert "slips at" in path._repr_html_().split("</b>")[0]
