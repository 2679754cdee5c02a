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
from graspkit.sim.steering import ForcePattern, FrictionMargin, LoadPath, ObjectMotion, goal_of, steer

MODELS = Path(__file__).resolve().parents[1] / "models"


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
    forces do: 2.6% here)."""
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
    assert abs(end.s - lo) < 0.05 * lo
    slipping = int(np.argmin(_hand_margin(grasp.fc + lo * dfc, grasp, mu)))
    assert f"contact {slipping} " in path.stopped and f"{100 * end.s:.1f}%" in path.stopped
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
