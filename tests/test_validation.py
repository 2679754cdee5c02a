"""Simulation against prediction: spring-mode replays in MuJoCo confirm eq. (18).

On the paper's example the replay converges with order >= 1.9 and relative error < 1e-3 at
amplitude 1e-3 for the synergy and for wrench inputs; replaying the kinematic grasp
displacements leaves the contact forces at their preload to second order; and a model with a
wrong derivative term is caught (order 1).
"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from graspkit import GraspModel
from graspkit.cli import main
from graspkit.scene.grasp import load_grasp
from graspkit.sim.springs import SimulationError, SpringReplay
from graspkit.sim.validation import subspace_cases, validate

ROOT = Path(__file__).resolve().parents[1]
SCENES = Path(__file__).parent / "scenes"


@pytest.fixture(scope="module")
def synergy_grasp():
    return load_grasp(ROOT / "models" / "seed_power_grasp_synergy.toml")


@pytest.fixture(scope="module")
def synergy_validation(synergy_grasp):
    return validate(synergy_grasp, amplitudes=(1e-2, 3e-3, 1e-3))


def test_reference_is_an_exact_equilibrium(synergy_grasp):
    assert SpringReplay(synergy_grasp).reference_residual() < 1e-12


def test_seed_synergy_and_wrench_inputs_converge_with_order_two(synergy_validation):
    v = synergy_validation
    assert v.all_settled
    labels = [c.label for c in v.cases]
    assert labels == ["dsigma_r[0]", "dw[0]", "dw[1]", "dw[2]"]
    for case in v.cases:
        orders = {k: o for k, o in case.order.items() if o is not None}
        assert orders, case.label
        assert min(orders.values()) >= 1.9, (case.label, orders)
        for var, errs in case.relative_error.items():
            if errs is not None:
                assert errs[-1] < 1e-3, (case.label, var, errs)  # at amplitude 1e-3


def test_simulated_response_matches_eq_32(synergy_validation):
    case = synergy_validation.cases[0]
    a = case.amplitudes[-1]
    expected = np.array([0.5043, 0.5043, 0.5043, -0.5043, -0.5043, 0.5043, -0.5043, -0.5043])
    np.testing.assert_allclose(case.sim[-1]["fc"] / a, expected, atol=2e-4)
    # eq. (33): the object does not move to first order (what remains is O(a^2))
    assert np.max(np.abs(case.sim[-1]["u"])) < 1e-5 * a
    assert np.max(np.abs(case.sim[0]["u"])) / np.max(np.abs(case.sim[-1]["u"])) > 0.5 * (case.amplitudes[0] / a) ** 2


def test_kinematic_grasp_replay_keeps_the_preload_to_second_order():
    grasp = load_grasp(ROOT / "models" / "seed_power_grasp.toml")
    cases = subspace_cases(grasp, "kinematic_grasp")
    assert len(cases) == 3
    v = validate(grasp, cases=cases[:1], amplitudes=(4e-3, 2e-3, 1e-3))  # eq. (28): du_x
    case = v.cases[0]
    assert case.relative_error["fc"] is None  # the prediction is dfc = 0
    assert case.order["fc"] >= 1.9
    dfc = np.array(case.absolute_error["fc"])
    du = np.array([np.linalg.norm(s["u"]) for s in case.sim])
    kc = float(grasp.model.Kc[0, 0])
    # the object moves, the contact forces (nearly) do not: |dfc| / (K_c |du|) = O(a) << 1
    assert np.all(dfc / (kc * du) < 1e-3)
    np.testing.assert_allclose(case.sim[-1]["q"] / case.amplitudes[-1], [-1, 1, 0, 0, -1, 1, 0, 0], atol=2e-3)


def test_a_wrong_derivative_term_shows_order_one(synergy_grasp):
    wrong = dataclasses.replace(synergy_grasp, model=GraspModel(**{
        **{k: getattr(synergy_grasp.model, k) for k in ("G", "J", "S", "Kc", "Kq", "Ks", "Uj", "Ug")},
        "contact_sizes": synergy_grasp.model.contact_sizes, "Qj": None}))
    v = validate(wrong, cases=[("dsigma_r", np.zeros(3), np.ones(1))], amplitudes=(1e-2, 3e-3, 1e-3))
    orders = [o for o in v.cases[0].order.values() if o is not None]
    assert min(orders) < 1.2


def test_spatial_grasp_under_gravity_converges():
    grasp = load_grasp(SCENES / "pinch.toml", progress=lambda s: None)
    v = validate(grasp, amplitudes=(1e-2, 3e-3, 1e-3))
    assert v.all_settled and v.reference_residual < 1e-9
    orders = [o for c in v.cases for o in c.order.values() if o is not None]
    assert orders and min(orders) >= 1.9


def test_not_settling_is_reported_and_divergence_raises(synergy_grasp):
    replay = SpringReplay(synergy_grasp, max_time=0.05)
    out = replay.run(dref=np.ones(1) * 1e-3)
    assert not out.settle.settled and out.settle.velocity > 0
    replay = SpringReplay(synergy_grasp)
    replay.model.opt.timestep = 50.0 / replay.omega_max  # far past the explicit stability limit
    with pytest.raises(SimulationError, match="diverged"):
        replay.run(dref=np.ones(1) * 1e-3)


def test_validate_cli_json(capsys):
    spec = str(ROOT / "models" / "seed_power_grasp_synergy.toml")
    code = main(["validate", spec, "--dsigma-r", "1", "--amplitudes", "0.004,0.002,0.001", "--mode", "springs", "--json"])
    captured = capsys.readouterr()
    assert code == 0
    doc = json.loads(captured.out)
    assert doc["mode"] == "springs" and len(doc["cases"]) == 1
    case = doc["cases"][0]
    assert set(case) >= {"input", "amplitudes", "relative_error", "order", "settled", "residual"}
    assert set(case["input"]) == {"dw", "dsigma_r"}
    assert set(case["relative_error"]) == set(case["order"]) == {"fc", "u", "q", "tau", "sigma", "eta"}
    assert case["relative_error"]["u"] is None  # eq. (33): du = 0, nothing to compare
    assert case["order"]["fc"] >= 1.9 and all(case["settled"])
    assert "settling" not in captured.err and "[1/3]" not in captured.err  # --json: the document alone, no progress


def test_validate_cli_errors(capsys):
    spec = str(ROOT / "models" / "seed_power_grasp_synergy.toml")
    assert main(["validate", spec, "--dsigma-r", "1,2"]) == 2
    assert "--dref (dsigma_r) has 2 entries; expected 1" in capsys.readouterr().err
    assert main(["validate", spec, "--subspace", "kinematic_grasp"]) == 2
    assert "is empty (dim 0)" in capsys.readouterr().err
    assert main(["validate", spec, "--amplitudes", "0,-1"]) == 2
    assert "--amplitudes 0, -1: an amplitude scales a unit input direction, expected 0 < a <= 1" in capsys.readouterr().err


def test_contacts_mode_calibrates_normal_stiffness_and_says_what_it_cannot_represent():
    from graspkit.sim.contacts import ContactReplay

    grasp = load_grasp(SCENES / "pinch.toml", progress=lambda s: None)
    replay = ContactReplay(grasp)
    # the calibration K = k_n (1 - d) A and the margin fc0_n / k_n carry the preload
    assert replay.reference_residual() < 1e-4 * float(np.max(np.abs(grasp.fc)))
    v = validate(grasp, mode="contacts", replay=replay, cases=[("squeeze", np.zeros(6), np.ones(2))],
                 amplitudes=(1e-2, 1e-3))
    assert v.mode == "contacts"
    assert any("friction sticks without a tangential spring" in n and "model difference" in n for n in v.notes)
    # squeezing along the normals: MuJoCo's contacts agree with eq. (18)
    assert max(v.cases[0].relative_error["fc"]) < 1e-3
    assert max(v.cases[0].relative_error["q"]) < 1e-3


def test_validate_cli_contacts_mode_json(capsys):
    code = main(["validate", str(SCENES / "pinch.toml"), "--mode", "contacts", "--dsigma-r", "1,1",
                 "--amplitudes", "0.01,0.001", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert doc["mode"] == "contacts" and doc["notes"] and len(doc["cases"]) == 1
    # exit 1 exactly when a run kept creeping past its window (reported, not hidden)
    settled = all(all(c["settled"]) for c in doc["cases"])
    assert code == (0 if settled else 1)


@pytest.mark.parametrize("scene, convention", [("pinch", 'jacobian = "coincident"'), ("tripod_hand", 'wrench = "object"')])
def test_softgrasp_conventions_replay_with_order_two(tmp_path, scene, convention):
    """The hand Jacobian at the coincident point and the object-frame wrench (U_g = 0) are
    replayed consistently, on grasps under gravity (where U_g != 0 in the world convention).
    (The pinch cannot take the object-frame wrench: only U_g stiffens its rotation about the
    line through its two contacts, and graspkit says so with a SingularFGMError.)"""
    import shutil

    folder = SCENES if scene == "pinch" else ROOT / "models"
    shutil.copy(folder / f"{scene}.xml", tmp_path / f"{scene}.xml")
    spec = tmp_path / "spec.toml"
    spec.write_text((folder / f"{scene}.toml").read_text() + f"\n[conventions]\n{convention}\n")
    grasp = load_grasp(spec, progress=lambda s: None)
    if "object" in convention:
        assert np.all(grasp.model.Ug == 0)
    nw, ns = 6, grasp.model.sizes["sigma"]
    force = float(np.max(np.abs(grasp.fc)))
    cases = [("dw[0]", np.eye(nw)[0] * force, np.zeros(ns)), ("dw[4]", np.eye(nw)[4] * force * 0.03, np.zeros(ns)),
             ("dsigma_r[0]", np.zeros(nw), np.eye(ns)[0])]
    v = validate(grasp, cases=cases, amplitudes=(1e-2, 3e-3, 1e-3))
    orders = [o for c in v.cases for o in c.order.values() if o is not None]
    assert v.all_settled and orders and min(orders) >= 1.9


def test_object_frame_wrench_can_leave_a_grasp_unheld(tmp_path):
    import shutil

    from graspkit import SingularFGMError

    shutil.copy(SCENES / "pinch.xml", tmp_path / "pinch.xml")
    spec = tmp_path / "spec.toml"
    spec.write_text((SCENES / "pinch.toml").read_text() + '\n[conventions]\nwrench = "object"\n')
    with pytest.raises(SingularFGMError, match="object is not held"):
        validate(load_grasp(spec, progress=lambda s: None), cases=[("dw", np.eye(6)[0], np.zeros(2))])


def test_the_default_replay_is_statics(capsys):
    """validate without --mode solves the equilibria (statics); the JSON names the mode."""
    spec = str(ROOT / "models" / "seed_power_grasp_synergy.toml")
    assert main(["validate", spec, "--dsigma-r", "1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["mode"] == "statics" and all(doc["cases"][0]["settled"])
    assert doc["cases"][0]["order"]["fc"] >= 1.9


def test_a_replay_that_does_not_finish_is_listed_and_the_others_still_count(synergy_grasp):
    """One replay of three fails (here: made to); its case is fitted on the two others, the report
    lists it, and the validation is not all settled. When every replay fails it is an error."""
    from graspkit.sim.statics import StaticReplay

    class FailsAtTheLargest(StaticReplay):
        def run(self, *, dw=None, dref=None, **kwargs):
            if np.max(np.abs(dref)) > 5e-3:
                raise SimulationError("the object left the hand at t = 0.3 s (made up)")
            return super().run(dw=dw, dref=dref, **kwargs)

    v = validate(synergy_grasp, mode="statics", replay=FailsAtTheLargest(synergy_grasp), amplitudes=(1e-2, 3e-3, 1e-3))
    assert v.failed == ("dsigma_r[0] at amplitude 0.01: the object left the hand at t = 0.3 s (made up)",)
    case = next(c for c in v.cases if c.label == "dsigma_r[0]")
    assert case.amplitudes == (3e-3, 1e-3) and case.order["q"] is not None and case.order["q"] > 1.9
    assert not v.all_settled and not v.disagreements()
    report = v.report()
    assert "did not finish: dsigma_r[0] at amplitude 0.01: the object left the hand" in report
    assert "1 replay(s) did not finish (listed above)" in report.splitlines()[-1]
    assert v.to_dict()["failed"] == list(v.failed)
    cases = [c for c in v.cases if c.label == "dsigma_r[0]"]
    only = [(c.label, c.dw, c.dref) for c in cases]
    with pytest.raises(SimulationError, match="no replay finished"):
        validate(synergy_grasp, mode="statics", replay=FailsAtTheLargest(synergy_grasp), cases=only, amplitudes=(1e-2,))


def test_large_errors_of_a_tiny_first_order_are_explained_in_the_verdict(capsys):
    """The tripod's synergy variables under a torque: relative errors of 15-154 (their first order
    is 1e-5 of their reach) that converge with order 2. The verdict says why they agree, counting
    exactly the lines marked, not only a note beside each line."""
    assert main(["validate", str(ROOT / "models" / "tripod_hand.toml")]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    marked = [line for line in lines if "the second order dominates" in line]
    assert marked
    for line in marked:  # a large relative error that converges: what the verdict has to explain
        errors = [float(e) for e in line.split("relative error")[1].split("order")[0].split(",")]
        order = float(line.split("order")[1].split()[0])
        assert max(errors) > 1 and order >= 1.9, line
    verdict = lines[-1]
    assert verdict.startswith("verdict: the prediction agrees")
    assert f"; {len(marked)} variable(s) with relative errors up to" in verdict and "amplitude squared" in verdict


def test_the_rolling_model_of_a_contacts_validation_reports_its_settling_once_and_by_name(capsys):
    """Contacts mode builds the rolling-contact model of a material spec too (its difference is
    reported): its settling went to stderr a second time without graspkit's prefix. Now each of
    its lines goes through the caller's progress, saying whose it is, and nowhere without one."""
    from graspkit.sim.validation import rolling_canonical

    grasp = load_grasp(ROOT / "models" / "tripod_hand.toml", progress=lambda s: None)
    lines: list[str] = []
    cf, why = rolling_canonical(grasp, lines.append)
    assert cf is not None, why
    assert any("settl" in line for line in lines) and all(line.startswith("rolling-contact model: ") for line in lines)
    capsys.readouterr()
    rolling_canonical(grasp)
    assert capsys.readouterr().err == ""
