"""Contacts mode: MuJoCo's own contacts against the rolling-contact model, and the material-point
model's difference from it reported beside its errors."""

from pathlib import Path

import mujoco
import numpy as np

from graspkit.cli import main
from graspkit.scene.grasp import load_grasp
from graspkit.sim.contacts import ContactReplay
from graspkit.sim.track import Track
from graspkit.sim.validation import unit_cases, validate

MODELS = Path(__file__).resolve().parents[1] / "models"


def test_the_rolling_seed_synergy_grasp_agrees_with_mujoco_to_second_order():
    grasp = load_grasp(MODELS / "seed_power_grasp_synergy_rolling.toml", progress=lambda s: None)
    replay = ContactReplay(grasp)
    # the pairs are looked up by their geoms (the compiled model orders them its own way)
    assert replay.reference_residual() < 1e-12 * float(np.max(np.abs(grasp.fc)))
    v = validate(grasp, mode="contacts", replay=replay)
    assert v.all_settled and not v.disagreements()
    for case in v.cases:
        for var in ("fc", "u"):
            if case.relative_error[var] is not None:
                assert case.relative_error[var][-1] <= 1e-2, (case.label, var)
                assert case.order[var] is not None and case.order[var] >= 1.8, (case.label, var, case.order[var])
    assert "settled when the residual force and the velocity the input adds (or its change over" in replay.settings()


def test_the_fully_actuated_rolling_seed_settles_at_a_larger_amplitude_too():
    """At amplitude 1e-2 closing one joint sets up an oscillation that the coarse step keeps
    alive: the replay is run again at the fine one and then agrees. The third joint input's dfc
    had order 1.79 at a time step of 0.1 / omega_max (its error at amplitude 1e-2 was the replay's)."""
    grasp = load_grasp(MODELS / "seed_power_grasp_rolling.toml", progress=lambda s: None)
    replay = ContactReplay(grasp)
    cases = [c for c in unit_cases(grasp) if c[0] in ("dsigma_r[0]", "dsigma_r[2]", "dw[2]")]
    v = validate(grasp, mode="contacts", replay=replay, cases=cases)
    assert v.all_settled and not v.disagreements()
    assert min(o for c in v.cases for k, o in c.order.items() if k in ("fc", "u") and o is not None) >= 1.8
    assert all(c.order[k] is not None for c in v.cases for k in ("fc", "u"))


def test_the_material_point_model_is_told_how_far_it_is_from_mujocos_mechanics(capsys):
    spec = str(MODELS / "seed_power_grasp_synergy.toml")
    code = main(["validate", spec, "--mode", "contacts", "--dw", "1,0,0", "--amplitudes", "0.003,0.001"])
    out = capsys.readouterr().out
    assert code == 1  # it does disagree with MuJoCo ...
    # ... by what the two models differ, which the report says
    assert "(rolling model:" in out
    assert "model difference: the replay's errors are the models' difference (the linearization is right" in out


def test_the_rolling_tripod_agrees_on_what_sticking_determines():
    """Three planar fingers on a ball: friction alone locks the ball's spin about the vertical and
    one more direction, where the model's displacements are its sticking springs' and MuJoCo's are
    creep. Contacts mode compares the motions sticking allows (and the friction forces that load
    the grasp), reports the rest beside, and waits only for the compared part to settle."""
    grasp = load_grasp(MODELS / "tripod_hand_rolling.toml", progress=lambda s: None)
    replay = ContactReplay(grasp)
    # hard fingers: every friction force determined; planar fingers cannot follow every ball motion
    assert replay.determinate.indeterminate == 0 and replay.determinate.locked >= 1
    # no input, no response: the baseline is subtracted at the run's own time, whenever it settles
    still = replay.run()
    assert all(np.array_equal(x, np.zeros_like(x)) for x in still.outputs.values())
    assert all(np.array_equal(x, np.zeros_like(x)) for x in still.creep.values())
    v = validate(grasp, mode="contacts", replay=replay)
    assert v.all_settled and not v.disagreements()
    for case in v.cases:
        assert case.undetermined and case.undetermined[-1]["u"][1] > 0  # MuJoCo's creep, shown not compared
        for var in ("fc", "u"):
            errs, order = case.relative_error[var], case.order[var]
            if errs is not None and order is not None:  # None: every error is within the replay's resolution
                assert order >= 1.8, (case.label, var, order)
    # the synergy inputs and the moments about x and y agree to second order
    cases = {c.label: c for c in v.cases}
    for label in ("dsigma_r[0]", "dsigma_r[1]", "dw[3]", "dw[4]"):
        assert cases[label].relative_error["fc"][-1] <= 1e-2 and cases[label].order["fc"] >= 1.8, label
    for label in ("dsigma_r[0]", "dw[3]", "dw[4]"):
        assert cases[label].relative_error["u"][-1] <= 1e-2 and cases[label].order["u"] >= 1.8, label
    assert "baseline's own after its window" in replay.settings()
    assert any(n.startswith("replay resolution") for n in v.notes) and "creep the input adds" in v.report()
    # an input adds creep, measured over its run's end (it bounds the runs that do not settle)
    pushed = replay.run(dw=1e-3 * np.asarray(unit_cases(grasp)[5][1]))
    assert pushed.settle.settled and np.linalg.norm(pushed.creep["fc"]) > 0


def test_the_shadow_hands_fingertip_grasp_agrees_with_mujoco_to_second_order():
    """Three contacts, one per finger link chain, all inside their cones: sticking determines
    every friction force. Its inputs keep up a steady creep in MuJoCo; the replays settle into it
    and report it, and agree to second order above it. Two of its eight unit inputs (the pinch
    synergy and the moment about z; the whole validation takes about a minute)."""
    grasp = load_grasp(MODELS / "shadow_hand_pinch_rolling.toml", progress=lambda s: None)
    assert not any("cone's boundary" in n or "no normal force" in n or "indeterminate" in n for n in grasp.notes)
    replay = ContactReplay(grasp)
    cases = [c for c in unit_cases(grasp) if c[0] in ("dsigma_r[1]", "dw[5]")]
    v = validate(grasp, mode="contacts", replay=replay, cases=cases)
    assert v.all_settled and not v.disagreements()
    for case in v.cases:
        assert case.creep and case.creep[-1]["u"] > 0
        for var in ("fc", "u"):
            assert case.relative_error[var][-1] <= 1e-2, (case.label, var)
            assert case.order[var] is not None and case.order[var] >= 1.8, (case.label, var, case.order[var])
    # closing the hand at amplitude 1e-2 keeps up a creep whose damping by the replay holds a
    # residual above the tolerance: the run settles into it, well within its window
    _, _, closing = next(c for c in unit_cases(grasp) if c[0] == "dsigma_r[0]")
    out = replay.run(dref=1e-2 * closing)
    assert out.settle.settled and out.settle.time < 0.5 * replay.window
    assert np.linalg.norm(out.creep["fc"]) > 0


def test_a_track_gives_back_the_state_of_any_recorded_step():
    m = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>")
    d = mujoco.MjData(m)
    track = Track(d)
    for _ in range(10):
        mujoco.mj_step(m, d)
        track.record(d.time)
    wanted = track.states[4]
    track.restore(wanted[0] + 0.3 * m.opt.timestep, m.opt.timestep)  # within half a step of step 4
    assert d.time == wanted[0] and np.array_equal(d.qpos, wanted[1]) and np.array_equal(d.qvel, wanted[2])
    assert np.array_equal(track.velocity(wanted[0], m.opt.timestep), wanted[2]) and len(track) == 10


def test_the_shadow_power_grasp_which_mujoco_does_not_hold_is_not_confirmed():
    """Its palm contact is on its friction cone's boundary and slides: under the moment about x
    the dfc errors stay within the creep the input adds, so no order is fitted, and the replay
    says it cannot confirm the prediction instead of agreeing."""
    grasp = load_grasp(MODELS / "shadow_hand_grasp_rolling.toml", progress=lambda s: None)
    assert any("cone's boundary" in n for n in grasp.notes)
    replay = ContactReplay(grasp)
    cases = [c for c in unit_cases(grasp) if c[0] == "dw[3]"]
    v = validate(grasp, mode="contacts", replay=replay, cases=cases)
    assert v.all_settled and not v.disagreements()
    assert any(line.startswith("dw[3] dfc") for line in v.unconfirmed())
    assert v.cases[0].order["fc"] is None and v.cases[0].relative_error["fc"][-1] > 1e-3
    assert "verdict: the replay cannot confirm the prediction" in v.report()
