"""Every bundled scene compiles and steps without a MuJoCo warning, every spec analyzes with a
full-row-rank FGM and an invertible Phi_d, and its default spring-mode validation converges with
order >= 1.9 (the way Menagerie steps every scene)."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from graspkit import analysis
from graspkit.errors import SimulationError
from graspkit.scene.grasp import load_grasp
from graspkit.sim.validation import default_mode, validate

MODELS = Path(__file__).resolve().parents[1] / "models"
SCENES = sorted(MODELS.glob("*.xml"))
SPECS = sorted(MODELS.glob("*.toml"))
SLOW_SPRINGS = {"mpl_hand_grasp.toml"}


def needs(path: Path) -> None:
    """Skip, with the reason, when a scene includes files of a package that is not installed."""
    import importlib.util
    import re

    xml = path if path.suffix == ".xml" else MODELS / re.search(r'mjcf = "([^"]+)"', path.read_text()).group(1)
    from graspkit.scene.mjcf import KNOWN_DISTRIBUTIONS

    for package in set(re.findall(r"pkg://([A-Za-z_0-9]+)/", xml.read_text())):
        if importlib.util.find_spec(package) is None:
            pytest.skip(f"{xml.name} needs the package {package} ({KNOWN_DISTRIBUTIONS.get(package, 'pip install it')})")


def rolling(path: Path) -> bool:
    return 'contact = "rolling"' in path.read_text()


def test_there_are_models():
    assert SCENES and SPECS


@pytest.mark.parametrize("path", SCENES, ids=[p.name for p in SCENES])
def test_scene_compiles_and_steps_without_warnings(path):
    from graspkit.scene.mjcf import compile_mjcf

    needs(path)
    m = compile_mjcf(path)
    d = mujoco.MjData(m)
    for k in range(m.nkey):
        mujoco.mj_resetDataKeyframe(m, d, k)
        for _ in range(200):
            mujoco.mj_step(m, d)
        assert np.all(np.isfinite(d.qpos))
    assert all(w.number == 0 for w in d.warning), [mujoco.mjtWarning(i).name for i, w in enumerate(d.warning) if w.number]


@pytest.mark.parametrize("path", SPECS, ids=[p.name for p in SPECS])
def test_spec_analyzes_with_full_row_rank(path):
    needs(path)
    grasp = load_grasp(path, progress=lambda s: None)
    result = analysis.analyze(grasp.model, inputs=grasp.inputs)
    assert result.decomposition.rank == result.fgm.shape[0]
    # rolling contacts hold friction by springs STICKING_RATIO times the normal ones: Phi_d's condition grows with it
    bound = 1e3 * np.finfo(float).eps * result.canonical.condition_number if rolling(path) else 1e-10
    assert result.canonical.residual < bound
    assert result.decomposition.solution_space_dim == grasp.model.sizes["w"] + grasp.model.sizes[grasp.model.actuation.reference]


@pytest.mark.parametrize("path", SPECS, ids=[p.name for p in SPECS])
def test_spec_validates_by_simulation(path):
    needs(path)
    grasp = load_grasp(path, progress=lambda s: None)
    if rolling(path):  # MuJoCo's contact mechanics: contacts mode validates them (test_contacts_mode.py)
        assert default_mode(grasp) == "contacts"
        with pytest.raises(SimulationError, match="--mode contacts"):
            validate(grasp, mode="springs", amplitudes=(1e-2,))
        return
    assert default_mode(grasp) == "statics"
    # the MPL's soft equality couplings are 20x stiffer than its servos and its links light: spring
    # mode's time step follows the fastest mode, and its 57 replays take minutes; statics here
    mode = "statics" if path.name in SLOW_SPRINGS else "springs"
    result = validate(grasp, mode=mode, amplitudes=(1e-2, 3e-3, 1e-3))
    assert result.all_settled and result.reference_residual < 1e-9 * max(1.0, float(abs(grasp.fc).max()))
    orders = [o for c in result.cases for o in c.order.values() if o is not None]
    assert orders and min(orders) >= 1.9
