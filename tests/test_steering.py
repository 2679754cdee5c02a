"""Steering along the equilibrium manifold (Sec. 5), checked against closed forms.

- Rotating the paper's square by 0.2 rad through the kinematic grasp displacements of the fully
  actuated hand: the exact end state, computed here from MuJoCo's kinematics alone, has every
  hand material point on its object material point (no contact spring stretched, so the contact
  forces are the preload) and the object turned by 0.2 rad; a spring-mode replay of the final
  inputs settles at the final point.
- Loading that grasp until a contact slips: the slip point computed by hand here, from the
  reference's canonical form and the friction cone written out in this test.
- Squeezing the synergy grasp up to a friction margin stops on it; the Shadow hand holds 3x the
  ball's weight.
- The path does not depend on how it is walked: two slide fingers pinching a box under a load
  along their common tangent slip where the closed form says (the box translates, the contact
  forces follow exactly linearly) to 1e-9 of the path at every step count from 5 to 100; the
  seed synergy grasp ends in the same point at 10, 20 and 40 steps; no step is larger than its
  bounds, and a path stops on the joint range it reaches, naming the joint.
"""

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
from test_manifold import grasp_of

from graspkit import canonical_form
from graspkit.cli import main
from graspkit.errors import InputError
from graspkit.sim.manifold import Manifold
from graspkit.sim.springs import SpringReplay
from graspkit.sim.continuation import Bounds
from graspkit.sim.steering import ForcePattern, FrictionMargin, LoadPath, ObjectMotion, default_bounds, goal_of, steer

MODELS = Path(__file__).resolve().parents[1] / "models"
SCENES = Path(__file__).resolve().parents[1] / "tests" / "scenes"


@pytest.fixture(scope="module")
def full():
    return Manifold(grasp_of(MODELS / "seed_power_grasp.toml"))


@pytest.fixture(scope="module")
def synergy():
    return Manifold(grasp_of(MODELS / "seed_power_grasp_synergy.toml"))


def test_rotating_the_square_by_kinematic_grasp_displacements_reaches_the_rigid_solution(full):
    path = steer(full, ObjectMotion([0.0, 0.0, 0.2]))
    assert path.reached and path.stopped is None and len(path.points) >= 21
    assert max(p.residual for p in path.points) < 1e-9
    end = path.points[-1]
    assert np.allclose(end.values["u"], [0, 0, 0.2], atol=1e-10)
    # the closed form, from MuJoCo's kinematics at the final configuration
    grasp = full.grasp
    m, d = full.model, mujoco.MjData(full.model)
    d.qpos[:] = full.qpos_ref
    d.qpos[full.hand_qpos] += end.values["q"]
    d.qpos[full.chain_qpos] += end.values["u"]
    mujoco.mj_kinematics(m, d)
    extent = float(m.stat.extent)
    obj = grasp.material[0].object_body
    R = d.xmat[obj].reshape(3, 3) @ full.forces.R_ref[obj].T
    assert np.isclose(np.arctan2(R[1, 0], R[0, 0]), 0.2, atol=1e-10)
    for c in grasp.material:
        p_h = d.xpos[c.hand_body] + d.xmat[c.hand_body].reshape(3, 3) @ c.r_hand
        p_o = d.xpos[c.object_body] + d.xmat[c.object_body].reshape(3, 3) @ c.r_object
        assert np.linalg.norm(p_h - p_o) < 1e-9 * extent
    assert np.allclose(end.values["fc"], 0.0, atol=1e-9 * np.abs(grasp.fc).max())
    # a dynamic replay of the final inputs comes to rest at the final point
    sim = SpringReplay(grasp).run(dw=end.inputs["w"], dref=end.inputs[full.reference])
    motion = np.linalg.norm(np.concatenate([end.values["u"], end.values["q"]]))
    assert sim.settle.settled
    for v in ("u", "q"):
        assert np.linalg.norm(sim.outputs[v] - end.values[v]) < 1e-6 * motion


def _hand_margin(fc, grasp, mu):
    """Planar hard fingers in world-aligned frames, written out: f_n = n . f, f_t across it."""
    out = []
    for i, c in enumerate(grasp.contacts):
        f = fc[2 * i : 2 * i + 2]
        n = np.asarray(c.normal)[:2]
        out.append(float(n @ f) - abs(float(n[0] * f[1] - n[1] * f[0])) / mu)
    return np.array(out)


def test_loading_until_a_contact_slips_stops_on_the_cone(full):
    """The stop is where a spring-mode simulation of the same inputs puts the slipping contact
    on its cone (by this test's formula); a first-order computation by hand from the reference's
    canonical form lands within the model's non-linearity (the preload terms change as the
    forces do: 5.1% here, with the input directions that do not move the object pinned)."""
    grasp = full.grasp
    assert grasp.spec.contacts.frames == "world" and all(c.model == "planar_hard_finger" for c in grasp.contacts)
    mu = grasp.contacts[0].friction[0]
    dw = np.array([3.0, 0.0, 0.0])
    path = steer(full, LoadPath(dw))
    assert not path.reached and "slips at" in path.stopped
    end = path.points[-1]
    # first order, by hand: the inputs that hold the object (du = 0) and the forces they leave
    cf = canonical_form(full.fgm)
    dr = np.linalg.lstsq(cf.R["u"], -cf.W["u"] @ dw, rcond=None)[0]
    dfc = -(cf.W["fc"] @ dw + cf.R["fc"] @ dr)
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if np.all(_hand_margin(grasp.fc + mid * dfc, grasp, mu) > 0) else (lo, mid)
    assert abs(end.s - lo) < 0.06 * lo
    slipping = int(np.argmin(_hand_margin(grasp.fc + lo * dfc, grasp, mu)))
    assert f"contact {slipping} " in path.stopped and f"{100 * end.s:.4g}%" in path.stopped
    # the stop point, simulated: the slipping contact on its cone, the others inside theirs
    sim = SpringReplay(grasp).run(dw=end.inputs["w"], dref=end.inputs[full.reference])
    margins = _hand_margin(grasp.fc + sim.outputs["fc"], grasp, mu)
    assert sim.settle.settled and abs(margins[slipping]) < 1e-6 and np.all(np.delete(margins, slipping) > 0.1)
    assert all(np.all(_hand_margin(grasp.fc + p.values["fc"], grasp, mu) > -1e-9) for p in path.points)
    assert np.allclose(end.inputs["w"], end.s * dw)


def test_squeezing_up_to_a_friction_margin_stops_on_it(synergy):
    goal = FrictionMargin(2.5, synergy.grasp.friction_cones(), synergy.fc0)
    path = steer(synergy, goal)
    assert path.reached and abs(float(np.min(path.points[-1].margins)) - 2.5) < 1e-6
    assert max(p.residual for p in path.points) < 1e-9
    assert path.points[-1].inputs["sigma_r"][0] < 0  # the synergy closes (eq. 32's squeeze for dsigma_r < 0)


def test_a_force_pattern_is_reached_by_a_pure_squeeze(full):
    path = steer(full, ForcePattern(2 * full.fc0, full.fc0))
    end = path.points[-1]
    assert path.reached and np.allclose(full.fc0 + end.values["fc"], 2 * full.fc0, atol=1e-8)
    assert np.allclose(end.values["u"], 0.0, atol=1e-9)


def test_an_underactuated_hand_says_it_cannot_move_the_object(synergy):
    path = steer(synergy, ObjectMotion([0.0, 0.0, 0.2]))
    assert not path.reached and "cannot move the object" in path.stopped and len(path.points) == 1


def test_the_shadow_hand_holds_three_times_the_balls_weight():
    manifold = Manifold(grasp_of(MODELS / "shadow_hand_grasp.toml"))
    path = steer(manifold, goal_of(manifold, load=3.0), steps=10)
    assert path.reached and path.stopped is None
    assert np.allclose(manifold.w0 + path.points[-1].inputs["w"], 3 * manifold.w0)
    assert min(float(np.min(p.margins)) for p in path.points) > 0
    assert max(p.residual for p in path.points) < 1e-9


def test_goals_refuse_what_they_cannot_mean(synergy):
    with pytest.raises(InputError, match="give one steering goal"):
        goal_of(synergy, target_u=[0, 0, 1], load=2.0)
    with pytest.raises(InputError, match="target_u has 2 entries; expected 3"):
        goal_of(synergy, target_u=[0, 1])
    with pytest.raises(InputError, match="no external load"):
        goal_of(synergy, load=2.0)
    with pytest.raises(InputError, match="already"):
        goal_of(synergy, target_margin=float(np.min(synergy.grasp.friction_cones().margins(synergy.fc0))))


def test_steer_command(tmp_path, capsys):
    spec = str(MODELS / "seed_power_grasp.toml")
    rrd = tmp_path / "path.rrd"
    assert main(["steer", spec, "--target-u", "0,0,0.05", "--steps", "5", "--json", "--rrd", str(rrd)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["reached"] is True and doc["stopped"] is None and len(doc["path"]) == 6
    assert set(doc["path"][0]) >= {"inputs", "u", "q", "fc", "residual", "margins", "cond"}
    assert rrd.stat().st_size > 0
    assert main(["steer", spec, "--target-w", "3,0,0", "--steps", "5"]) == 1  # slips: not reached
    assert "slips at" in capsys.readouterr().out
    assert main(["steer", spec, "--load", "2"]) == 2
    assert "no external load" in capsys.readouterr().err


@pytest.fixture(scope="module")
def slide_pinch():
    from graspkit.scene.grasp import load_grasp

    return Manifold(load_grasp(SCENES / "slide_pinch.toml", progress=lambda s: None))


@pytest.mark.parametrize("steps", [5, 6, 7, 10, 13, 20, 33, 50, 77, 100])
def test_the_first_slip_of_a_slide_pinch_is_where_its_closed_form_puts_it_at_any_step_count(slide_pinch, steps):
    """Preload (+-1, 0, 0.1) N on each pad (world axes), friction 0.5, a load dw = (0, 0, -1) N:
    the box translates along z, nothing turns, each contact takes half the load, so its
    tangential force is 0.1 + s / 2 and it slips at 0.1 + s / 2 = 0.5 x 1, s = 0.8."""
    fn, ft, mu, load = 1.0, 0.1, 0.5, 1.0
    exact = (mu * fn - ft) / (load / 2)
    path = steer(slide_pinch, LoadPath([0, 0, -load, 0, 0, 0]), steps=steps)
    end = path.points[-1]
    assert not path.reached and "slips at 80%" in path.stopped
    assert abs(end.s - exact) < 1e-9
    fc = slide_pinch.fc0 + end.values["fc"]
    assert np.allclose(fc, [fn, 0, ft + exact * load / 2, 0, -fn, 0, ft + exact * load / 2, 0], atol=1e-9)
    assert "object held in the 1 of its 6 directions" in path.held  # x: the fingers move it there


@pytest.mark.parametrize("goal", ["margin", "load"])
def test_the_seed_synergy_grasp_ends_in_the_same_point_at_10_20_and_40_steps(synergy, goal):
    def make():
        if goal == "margin":
            return FrictionMargin(2.5, synergy.grasp.friction_cones(), synergy.fc0)
        return LoadPath([3.0, 0.0, 0.0])

    ends = [steer(synergy, make(), steps=n).points[-1] for n in (10, 20, 40)]
    for e in ends[1:]:
        assert abs(e.s - ends[0].s) < 1e-9
        for var in ("u", "q", "fc", "sigma_r"):
            assert np.allclose(e.values[var], ends[0].values[var], rtol=1e-9, atol=1e-9), var


def test_no_step_is_larger_than_its_bounds_and_the_end_does_not_move(full):
    small = Bounds(inputs=0.004, rotation=0.003, translation=0.002)
    goal = ObjectMotion([0.0, 0.0, 0.2])
    fine, coarse = steer(full, goal, bounds=small), steer(full, goal, steps=5)
    assert fine.reached and coarse.reached and len(fine.points) > 60
    for a, b in zip(fine.points, fine.points[1:]):
        assert np.max(np.abs(b.inputs[full.reference] - a.inputs[full.reference])) <= small.inputs * (1 + 1e-12)
        assert np.max(np.abs(b.values["q"] - a.values["q"])) <= small.rotation * (1 + 1e-12)  # hinge joints
        assert np.max(np.abs(b.values["u"][2] - a.values["u"][2])) <= small.rotation * (1 + 1e-12)
        assert np.max(np.abs(b.values["u"][:2] - a.values["u"][:2])) <= small.translation * (1 + 1e-12)
    for var in ("u", "q", "fc", full.reference):
        assert np.allclose(fine.points[-1].values[var], coarse.points[-1].values[var], atol=1e-9), var
    default = default_bounds(full)
    assert default.inputs == 0.05 and default.rotation == 0.05


def test_a_path_stops_on_the_joint_range_it_reaches_naming_the_joint():
    """The tripod under a sideways load: its weak second synergy holds the ball in place until
    a finger's base joint reaches its range."""
    manifold = Manifold(grasp_of(MODELS / "tripod_hand.toml"))
    path = steer(manifold, LoadPath([0.5, 0, 0, 0, 0, 0]))
    assert not path.reached and "reaches the lower end of its range" in path.stopped
    name = path.stopped.split("joint ")[1].split(" ")[0]
    m = manifold.model
    j = m.joint(name).id
    k = list(manifold.grasp.scene.hand_joints).index(j)
    q = manifold.qpos_ref[manifold.hand_qpos][k] + path.points[-1].values["q"][k]
    assert abs(q - m.jnt_range[j][0]) < 1e-9


def test_a_path_stops_on_an_input_actuators_ctrlrange(tmp_path):
    """The servo pinch modelled as MuJoCo applies it (its servos' ctrl are the inputs), with a
    ctrlrange 0.5 mm above the reference ctrl: squeezing harder stops where the ctrl reaches it."""
    from graspkit.scene.grasp import load_grasp

    (tmp_path / "pinch.xml").write_text((SCENES / "pinch.xml").read_text().replace('kp="500"/>', 'kp="500" ctrlrange="0 0.0205"/>'))
    (tmp_path / "pinch.toml").write_text((SCENES / "pinch.toml").read_text().replace("ks = 100.0", 'kq = "mujoco"'))
    manifold = Manifold(load_grasp(tmp_path / "pinch.toml", progress=lambda s: None))
    path = steer(manifold, ForcePattern(2 * manifold.fc0, manifold.fc0))
    assert not path.reached and "_servo's ctrl reaches the upper end of its ctrlrange [0, 0.0205]" in path.stopped
    assert abs(0.02 + float(np.max(path.points[-1].inputs[manifold.reference])) - 0.0205) < 1e-12
