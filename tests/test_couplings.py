"""Couplings read from the MJCF (graspkit.scene.couplings) and configuration-dependent synergies
(graspkit.model.synergy): the matrices against the numbers written in the bundled MJCF files,
Sigma against its closed form, the spec overrides and errors, and a simulation that catches a
missing Sigma."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from graspkit import GraspModel
from graspkit.cli import main
from graspkit.errors import SceneError, SpecError
from graspkit.model.synergy import SynergyMap
from graspkit.scene.grasp import load_grasp
from graspkit.sim.validation import validate

MODELS = Path(__file__).resolve().parents[1] / "models"
QUIET = dict(progress=lambda s: None)


def test_sigma_by_finite_differences_equals_its_closed_form():
    rng = np.random.default_rng(0)
    nq, ns = 5, 2
    S0 = rng.normal(size=(nq, ns))
    D = rng.normal(size=(nq, ns, ns))
    D = 0.5 * (D + D.transpose(0, 2, 1))  # dS[:, k]/dsigma_j symmetric in (k, j): S is a Jacobian
    tau0 = rng.normal(size=nq)
    smap = SynergyMap(lambda d: S0 + np.einsum("ikj,j->ik", D, d) + 0.1 * np.einsum("ikj,j->ik", D, d) ** 2, ns)
    Sigma, err = smap.sigma_term(tau0)
    expected = np.array([[sum(D[i, k, j] * tau0[i] for i in range(nq)) for j in range(ns)] for k in range(ns)])
    np.testing.assert_allclose(Sigma, expected, atol=1e-10)
    assert err < 1e-9
    linear = SynergyMap(lambda d: S0 + np.einsum("ikj,j->ik", D, d), ns)
    d = np.array([0.3, -0.2])
    np.testing.assert_allclose(linear.psi(d), S0 @ d + 0.5 * np.einsum("ikj,k,j->i", D, d, d), atol=1e-14)


def test_adaptive_synergy_is_read_from_the_mjcf_tendon():
    grasp = load_grasp(MODELS / "seed_adaptive_synergy.toml", **QUIET)
    m = grasp.model
    assert m.actuation.parts == ("adaptive_synergy",)
    # seed_adaptive_synergy.xml: the flexor's coefficients, kp = 40, joint stiffness 10
    np.testing.assert_array_equal(m.R, [[-0.65, 0, -0.32, -0.40, 0.65, 0, 0.32, 0.40]])
    np.testing.assert_array_equal(m.Kt, [[40.0]])
    np.testing.assert_array_equal(m.Ke, 10.0 * np.eye(8))
    assert "flexor" in grasp.sources["actuation"] and grasp.sources["Kt"].startswith("from the MJCF")


def test_joint_couplings_are_read_as_a_configuration_dependent_hard_synergy():
    grasp = load_grasp(MODELS / "seed_coupled_joints.toml", **QUIET)
    m = grasp.model
    assert m.actuation.parts == ("hard_synergy", "compliant_synergy")
    expected = np.zeros((8, 6))
    for k, j in enumerate([0, 1, 2, 4, 5, 6]):  # the six actuated joints are the synergies
        expected[j, k] = 1.0
    expected[3, 2] = expected[7, 5] = 1.0  # dq4 = dq3 + 0.5 dq3^2: slope 1 at the reference
    np.testing.assert_array_equal(m.S, expected)
    tau0 = m.J.T @ grasp.fc
    Sigma = np.zeros((6, 6))
    Sigma[2, 2], Sigma[5, 5] = tau0[3], tau0[7]  # d(S^T tau)/dsigma = (2 x 0.5) tau0 of the distal joint
    np.testing.assert_allclose(m.Sigma, Sigma, atol=1e-14)
    assert np.any(Sigma)
    np.testing.assert_array_equal(m.Ks, 10.0 * np.eye(6))
    q = grasp.synergy.psi(np.array([0, 0, 0.2, 0, 0, 0]))
    np.testing.assert_allclose(q, [0, 0, 0.2, 0.2 + 0.5 * 0.04, 0, 0, 0, 0])


def test_a_missing_sigma_is_caught_by_simulation():
    """The configuration-dependent synergy's Sigma matters: without it the replay's response
    differs at first order (order 1), with it the order is 2 (test_models)."""
    grasp = load_grasp(MODELS / "seed_curved_synergy.toml", **QUIET)
    fields = {n: getattr(grasp.model, n) for n in grasp.model.actuation.parameters if n != "Sigma"}
    wrong = dataclasses.replace(grasp, model=GraspModel(**fields, contact_sizes=grasp.model.contact_sizes))
    v = validate(wrong, cases=[("dsigma_r", np.zeros(3), np.ones(1))], amplitudes=(1e-2, 3e-3, 1e-3))
    assert min(o for o in v.cases[0].order.values() if o is not None) < 1.2


def write_spec(tmp_path, text, mjcf="seed_coupled_joints.xml", top=""):
    common = (MODELS / "seed_compliant_joints.toml").read_text()
    body = common[common.index("planar = true"):common.index("[stiffness]")]
    path = tmp_path / "spec.toml"
    path.write_text(f'mjcf = "{MODELS / mjcf}"\nobject = "object"\n{top}{body}\n{text}')
    return path


def test_a_spec_overrides_the_mjcf_chain_and_matrices(tmp_path):
    spec = '[stiffness]\nkc = 10.0\nkq = 3.0\n[actuation]\nparts = ["compliant_joints"]\n'
    with pytest.raises(SpecError, match="does not hold: equality 'f1_distal'; equality 'f2_distal'"):
        load_grasp(write_spec(tmp_path, spec), **QUIET)  # the joint couplings still act in MuJoCo
    grasp = load_grasp(write_spec(tmp_path, spec, top='leave_out = ["equality:f1_distal", "equality:f2_distal"]\n'), **QUIET)
    assert any(n.startswith("left out") and "equality:f2_distal" in n for n in grasp.notes)
    assert grasp.model.actuation.parts == ("compliant_joints",) and grasp.sources["actuation"] == "from the spec"
    np.testing.assert_array_equal(grasp.model.Kq, 3.0 * np.eye(8))
    path = write_spec(tmp_path, '[stiffness]\nkc = 10.0\nkt = 5.0\n[tendon]\nR = [[1, 0, 0, 0, 0, 0, 0, 0]]\n',
                      mjcf="seed_adaptive_synergy.xml")
    grasp = load_grasp(path, **QUIET)
    np.testing.assert_array_equal(grasp.model.R, [[1, 0, 0, 0, 0, 0, 0, 0]])
    np.testing.assert_array_equal(grasp.model.Kt, [[5.0]])
    assert grasp.sources["R"] == "from the spec"


@pytest.mark.parametrize("text, message", [
    ('[stiffness]\nkc = 10.0\n[tendon]\nR = [[1, 0, 0, 0, 0, 0, 0, 0]]\n[actuation]\nparts = ["soft_synergy"]\n',
     "[tendon] is given but actuation.parts"),
    ('[stiffness]\nkc = 10.0\nks = 2.0\nkq = 1.0\n[actuation]\nparts = ["compliant_joints"]\n',
     "stiffness.ks given, but the actuation compliant_joints has no compliant_synergy"),
    ('[stiffness]\nkc = 10.0\nkq = 1.0\nks = 1.0\n[synergy]\nfunction = "nowhere.py:S"\n[actuation]\nparts = ["soft_synergy"]\n',
     "no such file"),
    ('[stiffness]\nkc = 10.0\nkq = 1.0\nks = 1.0\n[synergy]\nfunction = "seed_curved_synergy.py"\n',
     "expected 'file.py:function_name'"),
    ('[stiffness]\nkc = 10.0\n[actuation]\nparts = ["adaptive"]\n', "actuation part 'adaptive' is unknown"),
])
def test_spec_errors_name_the_field(tmp_path, text, message):
    path = write_spec(tmp_path, text)
    with pytest.raises(SpecError) as info:
        load_grasp(path, **QUIET)
    assert message in str(info.value)


def test_tendon_and_joint_actuators_together_need_the_spec_to_say(tmp_path):
    xml = tmp_path / "mixed.xml"
    xml.write_text(f'<mujoco><include file="{MODELS / "seed_adaptive_synergy.xml"}"/>'
                   '<actuator><position joint="f1j2" kp="5"/></actuator></mujoco>')
    path = write_spec(tmp_path, "[stiffness]\nkc = 10.0\n", mjcf=str(xml))
    with pytest.raises(SceneError, match="f1j2 have position actuators of their own.*state \\[actuation\\] parts"):
        load_grasp(path, **QUIET)
    spec = '[stiffness]\nkc = 10.0\n[actuation]\nparts = ["compliant_joints"]\n'
    with pytest.raises(SpecError, match="does not hold: actuator 'motor'\\. "):  # the tendon's motor still pulls
        load_grasp(write_spec(tmp_path, spec, mjcf=str(xml)), **QUIET)
    grasp = load_grasp(write_spec(tmp_path, spec, mjcf=str(xml), top='leave_out = ["actuator:motor"]\n'), **QUIET)
    assert any("couplings are not read" in n for n in grasp.notes)
    kq = np.diag(grasp.model.Kq)  # f1j2's position actuator (kp 5) in parallel with its return spring
    assert kq[1] == pytest.approx(5.0 + grasp.scene.model.jnt_stiffness[grasp.scene.hand_joints[1]])


def test_analyze_json_reports_the_actuation(capsys):
    assert main(["analyze", str(MODELS / "seed_adaptive_synergy.toml"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["actuation"] == ["adaptive_synergy"]
    assert doc["actuation_source"].startswith("from the MJCF's position-actuated fixed tendons")
    assert set(doc["canonical"]["R"]) == {"fc", "tau", "eta", "u", "q"}
    assert doc["subspaces"]["external_structural"]["zero"] == ["eta", "sigma_r"]
    assert main(["analyze", str(MODELS / "seed_power_grasp_synergy.toml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["actuation"] == ["compliant_joints", "hard_synergy", "compliant_synergy"]
    assert main(["analyze", str(MODELS / "seed_compliant_joints.toml"), "--dq-r", "1,0,0,0,0,0,0,0", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["canonical"]["inputs"] == ["w", "q_r"] and set(doc["response"]) == {"fc", "tau", "u", "q"}
    # torque-controlled joints leave the kinematic grasp displacements of this hand unresisted
    assert main(["analyze", str(MODELS / "seed_compliant_joints.toml"), "--dtau", "1,0,0,0,0,0,0,0"]) == 2
    assert "no canonical form for inputs dw, dtau" in capsys.readouterr().err


def test_a_chain_round_trips_through_a_matrix_file(tmp_path, capsys):
    out = tmp_path / "adaptive.npz"
    assert main(["extract", str(MODELS / "seed_adaptive_synergy.toml"), "-o", str(out)]) == 0
    assert main(["analyze", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["actuation"] == ["adaptive_synergy"] and doc["sizes"]["sigma_r"] == 1
    from graspkit.io.matrixfile import load_matrix_file

    back = load_matrix_file(out)
    np.testing.assert_array_equal(back.R, [[-0.65, 0, -0.32, -0.40, 0.65, 0, 0.32, 0.40]])
    np.testing.assert_array_equal(back.Ke, 10.0 * np.eye(8))


def test_contacts_mode_refuses_rigid_joints():
    from graspkit.sim.contacts import ContactReplay
    from graspkit.sim.springs import SimulationError

    grasp = load_grasp(MODELS / "seed_coupled_joints.toml", **QUIET)
    with pytest.raises(SimulationError, match="ties the joints to the synergy .use spring mode."):
        ContactReplay(grasp)


def test_a_configuration_dependent_hard_synergy_on_compliant_joints_validates(tmp_path):
    """compliant_joints -> hard_synergy with S(sigma): dsigma is the (position-controlled) input."""
    (tmp_path / "curved.py").write_text((MODELS / "seed_curved_synergy.py").read_text())
    path = write_spec(tmp_path, '[stiffness]\nkc = 10.0\n[actuation]\nparts = ["compliant_joints", "hard_synergy"]\n'
                      '[synergy]\nfunction = "curved.py:S"\n', mjcf="seed_power_grasp.xml")
    grasp = load_grasp(path, **QUIET)
    assert grasp.model.actuation.reference == "sigma" and np.any(grasp.model.Sigma)
    v = validate(grasp, cases=[("dsigma", np.zeros(3), np.ones(1))], amplitudes=(1e-2, 3e-3, 1e-3))
    assert v.all_settled and min(o for o in v.cases[0].order.values() if o is not None) >= 1.9
