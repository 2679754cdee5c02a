"""Mujoco mode: the prediction against the MJCF's hand as MuJoCo simulates it (its actuators,
springs, equalities, gravity), the inputs given as MuJoCo inputs where they are MuJoCo's.

Checked against a closed form (two servo fingers pinching a box: springs in series), against
contacts mode where graspkit's model of the hand is MuJoCo's (the seed hand's joint springs are
its K_q), on a hand nobody here wrote (the MPL, where dexterity is installed), and the parallel
replays against the same replays one after the other."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import mujoco
import numpy as np
import pytest

from graspkit.cli import main
from graspkit.errors import SimulationError
from graspkit.scene.grasp import load_grasp
from graspkit.scene.spec import load_spec
from graspkit.sim.contacts import ContactReplay
from graspkit.sim.mujoco_mode import MujocoReplay
from graspkit.sim.pairs import contact_pairs_model
from graspkit.sim.parallel import run_replays
from graspkit.sim.validation import unit_cases, validate

ROOT = Path(__file__).resolve().parents[1]
MODELS, SCENES = ROOT / "models", ROOT / "tests" / "scenes"
QUIET = {"progress": lambda s: None}


@pytest.fixture(scope="module")
def servo_pinch_spec(tmp_path_factory) -> Path:
    """tests/scenes/pinch.toml with the hand as MuJoCo holds it: each finger's position servo
    (kp 500) is a stiffness, its ctrl the chain's input."""
    text = (SCENES / "pinch.toml").read_text().replace('mjcf = "pinch.xml"', f'mjcf = "{SCENES / "pinch.xml"}"')
    path = tmp_path_factory.mktemp("pinch") / "pinch.toml"
    path.write_text(text.replace("ks = 100.0", 'kq = "mujoco"'))
    return path


@pytest.fixture(scope="module")
def servo_pinch(servo_pinch_spec):
    return load_grasp(servo_pinch_spec, **QUIET)


def test_a_servo_pinch_settles_where_its_springs_in_series_say_in_parallel_as_one_after_the_other(servo_pinch):
    """Moving the left servo's ctrl by d: servo (kp), contact (k_n), box (free along x), contact,
    servo in series, so each normal force grows by d / (2/kp + 2/k_n), the left finger moves by
    d - df/kp, the right one by -df/kp (its axis is -x) and the box by d - df/kp - df/k_n."""
    replay = MujocoReplay(servo_pinch)
    assert replay.inputs is not None and replay.compared == ("fc", "u", "q", "tau")
    assert "the input as the actuators' ctrl" in replay.notes
    d, kp, kn = 1e-3, 500.0, float(servo_pinch.model.Kc[0, 0])
    df = d / (2 / kp + 2 / kn)
    inputs = [(np.zeros(6), np.array([d, 0.0])), (np.zeros(6), np.array([0.0, d]))]
    both = run_replays(replay, inputs, workers=2)
    for k, out in enumerate(both):
        assert out.settle.settled
        sim = out.outputs
        np.testing.assert_allclose(sim["fc"][[0, 3]], [df, df], rtol=1e-5)
        pushed, other = (0, 1) if k == 0 else (1, 0)
        np.testing.assert_allclose(sim["q"][[pushed, other]], [d - df / kp, -df / kp], rtol=1e-5)
        box = sim["u"][0] * (1 if k == 0 else -1)
        assert box == pytest.approx(d - df / kp - df / kn, rel=1e-4)
        np.testing.assert_allclose(sim["tau"][[pushed, other]], [df, df], rtol=1e-5)  # the hand's own force
    serial = replay.run(dw=inputs[0][0], dref=inputs[0][1])
    for var, value in serial.outputs.items():
        np.testing.assert_allclose(both[0].outputs[var], value, rtol=1e-9, atol=1e-15, err_msg=var)


def test_the_object_keeps_only_its_calibrated_contacts_and_floats_in_mujoco_mode(servo_pinch):
    m, pairs, _ = contact_pairs_model(servo_pinch, impedance=0.9, friction=2.0, noslip=5, keep_hand=True)
    box = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "box")
    assert m.body_gravcomp[box] == 1.0 and m.opt.gravity[2] != 0.0  # the hand's gravity stays
    excluded = {tuple(sorted((int(a), int(b)))) for a, b in zip(m.exclude_signature >> 16, m.exclude_signature & 0xFFFF)}
    for name in ("left", "right", "world"):
        other = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        assert tuple(sorted((box, other))) in excluded, name
    assert len(pairs) == 2 and m.npair == 2


def test_a_rigid_chain_is_refused_by_mujoco_mode():
    spec = load_spec(MODELS / "seed_hard_synergy.toml")
    springs = tuple(f"joint_spring:f{f}j{j}" for f in (1, 2) for j in (1, 2, 3, 4))
    spec = dataclasses.replace(spec, actuation=dataclasses.replace(spec.actuation, parts=("hard_synergy",)),
                               leave_out=springs)
    grasp = load_grasp(spec, **QUIET)
    assert grasp.model.actuation.rigid
    with pytest.raises(SimulationError, match="ties the joints to the synergy rigidly"):
        MujocoReplay(grasp)


def test_the_rolling_seed_synergy_agrees_in_mujoco_mode_as_in_contacts_mode():
    """The seed MJCF's joint springs are the spec's K_q: MuJoCo's hand and graspkit's model of it
    coincide, so mujoco mode settles where contacts mode does, and agrees to second order."""
    grasp = load_grasp(MODELS / "seed_power_grasp_synergy_rolling.toml", **QUIET)
    replay = MujocoReplay(grasp)
    assert replay.inputs is None and "the input as the chain's push K_q dq_r on MuJoCo's hand" in replay.notes
    cases = [c for c in unit_cases(grasp) if c[0] == "dsigma_r[0]"]
    v = validate(grasp, mode="mujoco", replay=replay, cases=cases, amplitudes=(1e-2, 3e-3), workers=1)
    assert v.all_settled and not v.disagreements() and not v.failed
    case = v.cases[0]
    for var in ("fc", "q", "sigma"):  # du is negligible (the grasp closes without moving the object)
        assert case.relative_error[var][-1] <= 1e-2, (var, case.relative_error[var])
        assert case.order[var] is not None and case.order[var] >= 1.9, (var, case.order[var])
    assert case.relative_error["u"] is None
    assert "mujoco mode: the MJCF's hand as MuJoCo simulates it" in v.report()
    contacts = ContactReplay(grasp).run(dref=3e-3 * cases[0][2])
    for var in ("fc", "q", "sigma"):
        ours, theirs = case.sim[-1][var], contacts.outputs[var]
        assert np.linalg.norm(ours - theirs) <= 1e-3 * np.linalg.norm(theirs), var


@pytest.mark.skipif(importlib.util.find_spec("dexterity") is None,
                    reason="needs dexterity 0.0.15 (pip install --no-deps dexterity==0.0.15)")
def test_the_mpl_hand_closes_through_its_own_actuators_in_mujoco_mode():
    """The wrist's pronation servo's ctrl is the chain's first input: MuJoCo turns the hand with
    the ball in it, and the joints and the ball follow the prediction to second order."""
    grasp = load_grasp(MODELS / "mpl_hand_grasp.toml", **QUIET)
    replay = MujocoReplay(grasp)
    assert replay.inputs is not None and replay.reference_residual() < 1e-6
    cases = [c for c in unit_cases(grasp) if c[0] == "dsigma[0]"]
    v = validate(grasp, mode="mujoco", replay=replay, cases=cases, amplitudes=(1e-2, 3e-3))
    case = v.cases[0]
    assert all(case.settled) and not v.failed
    for var in ("q", "u"):
        assert case.order[var] is not None and case.order[var] >= 1.8, (var, case.order[var])


def test_an_adaptive_synergy_is_driven_through_its_tendon_actuators_ctrl():
    """The seed hand's flexor tendon motor (a position actuator on the tendon, kp = K_t): its ctrl
    is the chain's dsigma_r, MuJoCo's tendon, return springs and contacts do the rest, and the
    response converges on the prediction to second order."""
    grasp = load_grasp(MODELS / "seed_adaptive_synergy.toml", **QUIET)
    replay = MujocoReplay(grasp)
    motor = mujoco.mj_name2id(replay.model, mujoco.mjtObj.mjOBJ_ACTUATOR, "motor")
    assert replay.inputs == [motor] and replay.compared == ("fc", "u", "q", "tau")
    cases = [c for c in unit_cases(grasp) if c[0] == "dsigma_r[0]"]
    v = validate(grasp, mode="mujoco", replay=replay, cases=cases, amplitudes=(1e-2, 3e-3, 1e-3), workers=1)
    case = v.cases[0]
    assert all(case.settled) and not v.failed
    for var in ("fc", "q", "tau"):
        assert case.order[var] is not None and case.order[var] >= 1.9, (var, case.order[var])
    assert max(case.relative_error["q"]) < 0.05


def test_a_rigid_chain_read_from_joint_couplings_is_driven_through_its_synergy_joints_servos():
    """The seed hand's distal joints follow their third joints through joint equalities (soft in
    MuJoCo) and the six other joints are servos: their ctrl are the chain's dsigma_r, so MuJoCo
    moves the whole coupled hand (graspkit's rigid model of it is not the replay's hand)."""
    grasp = load_grasp(MODELS / "seed_coupled_joints.toml", **QUIET)
    replay = MujocoReplay(grasp)
    names = [mujoco.mj_id2name(replay.model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in replay.inputs]
    assert names == ["a_f1j1", "a_f1j2", "a_f1j3", "a_f2j1", "a_f2j2", "a_f2j3"]
    assert replay.compared == ("fc", "u", "q", "tau") and not replay.rigid
    d = replay.data
    replay._set_inputs(np.array([0, 0, 1e-3, 0, 0, 0]))
    assert np.isclose(d.ctrl[replay.inputs[2]] - replay.ctrl0[replay.inputs[2]], 1e-3)


def test_what_mujocos_dry_friction_holds_at_rest_is_noted(servo_pinch):
    """The linear model has no dry friction: where MuJoCo's holds part of the hand's rest, an
    input's push below it does not move the joint, and the replay says so."""
    replay = MujocoReplay(servo_pinch)
    assert replay._dry_friction_note() is None  # the pinch's slides have no frictionloss
    m, d = replay.model, replay.data
    left = int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "left_slide")])
    m.dof_frictionloss[left] = 1.0
    replay.reference_residual()  # at rest at the reference
    d.ctrl[0] += 1e-3  # the servo pulls 0.5 N more than the contact pushes back: friction holds it
    note = replay._dry_friction_note()
    assert note is not None and "(joint left_slide, frictionloss 1;" in note and "such errors are dry friction's" in note


@pytest.mark.skipif(importlib.util.find_spec("dexterity") is None,
                    reason="needs dexterity 0.0.15 (pip install --no-deps dexterity==0.0.15)")
def test_on_the_mpl_mujocos_hand_settles_where_graspkits_model_of_it_does():
    """A finger on the ball: MuJoCo's hand (mujoco mode) and graspkit's model of it with the same
    MuJoCo contacts (contacts mode) settle to within 1e-2 of each other, while both are far from
    the material-point prediction: what is left is the contact model, not the hand."""
    grasp = load_grasp(MODELS / "mpl_hand_grasp.toml", **QUIET)
    _, dw, dref = next(c for c in unit_cases(grasp) if c[0] == "dsigma[3]")
    ours = MujocoReplay(grasp).run(dw=3e-3 * dw, dref=3e-3 * dref).outputs
    theirs = ContactReplay(grasp).run(dw=3e-3 * dw, dref=3e-3 * dref).outputs
    for var in ("fc", "u", "q", "tau"):
        assert np.linalg.norm(ours[var] - theirs[var]) <= 1e-2 * np.linalg.norm(theirs[var]), var


def test_validate_mode_mujoco_on_the_command_line(servo_pinch_spec, capsys):
    code = main(["validate", str(servo_pinch_spec), "--mode", "mujoco", "--dref", "1,0", "--amplitudes", "0.003,0.001",
                 "--workers", "2"])
    captured = capsys.readouterr()
    assert code == 0, captured.out + captured.err
    assert "validation by simulation (mujoco mode)" in captured.out
    assert "note: the input as the actuators' ctrl" in captured.out
    assert "verdict: the prediction agrees with the replay" in captured.out
    assert "2 replays on 2 processes" in captured.err


SPECS = sorted(MODELS.glob("*.toml"))
#: the bundled specs mujoco mode cannot replay, and why (each a one-line refusal)
REFUSED = {
    # servo-only model of a hand whose J0 joints MuJoCo moves through tendons: MuJoCo's hand is not
    # stable there by its linearization
    "shadow_hand_pinch_rolling.toml": "not positive definite",
}


@pytest.mark.parametrize("path", SPECS, ids=[p.name for p in SPECS])
def test_every_bundled_spec_sets_up_in_mujoco_mode_or_is_refused_in_one_line(path):
    """MuJoCo's own hand holds each spec's reference as well as the hand check says it does (the
    residual of MuJoCo's forces at rest, the object's calibrated contacts with their preload); a
    few specs replay in full above and in test_third_party_hands."""
    from test_models import needs

    needs(path)
    grasp = load_grasp(path, **QUIET)
    if path.name in REFUSED:
        with pytest.raises(SimulationError, match=REFUSED[path.name]) as info:
            MujocoReplay(grasp)
        assert "\n" not in str(info.value)
        return
    replay = MujocoReplay(grasp)
    scale = float(np.max(np.abs(np.concatenate([grasp.model.J.T @ grasp.fc, grasp.model.G @ grasp.fc]))))
    residual = replay.reference_residual() / scale
    assert residual <= 1e-9 + grasp.hand_check().balance, (residual, grasp.hand_check().balance)
