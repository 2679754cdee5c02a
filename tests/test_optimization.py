"""Contact-force optimization: the SOCP optimum by its KKT conditions and by concavity, against
the barrier method; SynGrasp's SGVcost against its formula written out here; infeasible loads; limits on the inputs
(the hand's ranges) kept by the socp method, an optimum outside them refused by the barrier one."""

import json
from pathlib import Path

import numpy as np
import pytest
from test_manifold import grasp_of

from graspkit import assemble_fgm, canonical_form
from graspkit.cli import main
from graspkit.errors import InputError
from graspkit.quality.optimization import InputLimits, optimize_forces, vcost

pytest.importorskip("cvxpy", reason="the socp method needs the optimize extra (cvxpy)")
MODELS = Path(__file__).resolve().parents[1] / "models"


def _problem(name):
    grasp = grasp_of(MODELS / name)
    cf = canonical_form(assemble_fgm(grasp.model))
    return grasp, grasp.fc.copy(), -cf.R["fc"], grasp.friction_cones()


def _margins(fc, grasp, cones):
    """This test's own cone: f_n - sqrt(|f_t|^2 / mu^2 + m_n^2 / mu_t^2), per contact."""
    out, start = [], 0
    for B, n, mu, mut in zip(cones.B, cones.normals, cones.mu, cones.mu_t):
        w6 = B.T @ fc[start : start + B.shape[0]]
        start += B.shape[0]
        fn = n @ w6[:3]
        ft = np.linalg.norm(w6[:3] - fn * n)
        mn = n @ w6[3:]
        out.append(fn - np.sqrt((ft / mu) ** 2 + ((mn / mut) ** 2 if mut > 0 else 0.0)))
    return np.array(out)


@pytest.mark.parametrize("name", ["seed_power_grasp.toml", "seed_power_grasp_synergy.toml", "tripod_hand.toml"])
def test_the_socp_optimum_is_optimal(name):
    grasp, fb, E, cones = _problem(name)
    fmax = 4.0 * float(np.abs(fb).max())
    opt = optimize_forces(fb, E, cones, fmin=0.0, fmax=fmax)
    assert opt.feasible and opt.kkt_residual < 1e-8
    t = float(np.min(_margins(opt.fc, grasp, cones)))
    assert np.allclose(_margins(opt.fc, grasp, cones), opt.margins, atol=1e-9)
    assert t > float(np.min(opt.margins_before))
    rng = np.random.default_rng(0)

    def smallest(y):  # the objective, -inf outside the normal-force bounds
        fc = fb + E @ y
        fn = np.array([n @ (B.T @ fc[s : s + B.shape[0]])[:3] for B, n, s in
                       zip(cones.B, cones.normals, np.cumsum([0] + cones.sizes[:-1]))])
        return -np.inf if np.any(fn > fmax) or np.any(fn < 0) else float(np.min(_margins(fc, grasp, cones)))

    for _ in range(200):  # concave objective: no direction improves on the optimum
        d = rng.normal(size=opt.y.size)
        assert smallest(opt.y + 1e-3 * d / np.linalg.norm(d)) <= t + 1e-7
    barrier = optimize_forces(fb, E, cones, fmin=0.0, fmax=fmax, method="barrier")
    assert barrier.feasible and float(np.min(barrier.margins)) <= t + 1e-9


def _sgvcost(w, y, pG, E, n, mu, fmin, fmax, k):
    """SynGrasp's SGVcost as its documentation states it, vectorized."""
    lam = (-pG @ w + E @ y).reshape(-1, 3)
    norms, normal = np.linalg.norm(lam, axis=1), np.einsum("ij,ji->i", lam, n)
    sig = np.concatenate([fmin - normal, norms - fmax, norms / np.sqrt(1 + mu**2) - normal])
    return float(np.sum(np.where(sig < -k, 0.5 / sig**2, 1.5 / k**4 * sig**2 + 4 / k**3 * sig + 3 / k**2)))


def test_vcost_is_synGrasps_sgvcost():
    rng = np.random.default_rng(1)
    for _ in range(20):
        nc = 3
        G = rng.normal(size=(6, 3 * nc))
        E = rng.normal(size=(3 * nc, 2))
        n = rng.normal(size=(3, nc))
        n /= np.linalg.norm(n, axis=0)
        w, y = rng.normal(size=6), rng.normal(size=2) * 3
        args = (w, y, np.linalg.pinv(G), E, n, 0.8, 1.0, 30.0, 0.01)
        assert vcost(*args) == pytest.approx(_sgvcost(*args), rel=1e-12)


def test_no_internal_force_holds_a_pull_that_large():
    grasp, fb, E, cones = _problem("seed_power_grasp_synergy.toml")
    cf = canonical_form(assemble_fgm(grasp.model))
    base = fb - cf.W["fc"] @ np.array([0.0, 40.0, 0.0])
    opt = optimize_forces(base, E, cones, fmin=0.0, fmax=10.0)
    assert not opt.feasible and "no internal force keeps every contact inside its cone" in opt.note


def test_bad_bounds_and_methods_are_refused():
    _, fb, E, cones = _problem("seed_power_grasp_synergy.toml")
    with pytest.raises(InputError, match="fmin < fmax"):
        optimize_forces(fb, E, cones, fmin=5.0, fmax=1.0)
    with pytest.raises(InputError, match="method"):
        optimize_forces(fb, E, cones, fmax=1.0, method="lp")


def test_optimize_command(tmp_path, capsys):
    spec = str(MODELS / "seed_power_grasp_synergy.toml")
    png, rrd = tmp_path / "forces.png", tmp_path / "forces.rrd"
    assert main(["optimize", spec, "--mu", "0.5", "--json", "--png", str(png), "--rrd", str(rrd)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["feasible"] and doc["kkt_residual"] < 1e-8 and doc["reference_input"] == "sigma_r"
    grasp = grasp_of(MODELS / "seed_power_grasp_synergy.toml")
    cones = grasp.friction_cones()
    cones = type(cones)(cones.B, cones.normals, np.full(cones.mu.size, 0.5), cones.mu_t, cones.welded)
    margins = _margins(np.array(doc["fc"]), grasp, cones)
    assert np.all(margins > 0) and np.allclose(margins, doc["margins"], atol=1e-9)
    assert png.stat().st_size > 10_000 and rrd.stat().st_size > 0
    assert main(["optimize", spec, "--dw", "0,40,0", "--fmax", "10"]) == 1
    assert "NOT FEASIBLE" in capsys.readouterr().out
    npz = tmp_path / "grasp.npz"
    assert main(["extract", spec, "-o", str(npz)]) == 0
    assert main(["optimize", str(npz)]) == 2 and "give --mu" in capsys.readouterr().err
    assert main(["optimize", str(npz), "--mu", "0.5", "--json"]) == 0  # no preload in a matrix file: squeeze from 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["feasible"] and np.all(np.array(doc["margins"]) > 0)


def test_limits_on_the_inputs_are_kept_and_an_optimum_outside_them_is_refused():
    """The seed synergy grasp's one input, limited to half of its optimum: the smallest margin is
    concave in it, so the limited optimum sits on the limit, with less margin, and its KKT
    residual (the limit among the constraints) certifies it; a limit wider than the optimum
    changes nothing; the barrier method's optimum outside the limit is refused."""
    grasp, fc0, E, cones = _problem("seed_power_grasp_synergy.toml")
    fmax = 10.0 * float(np.abs(fc0).max())
    free = optimize_forces(fc0, E, cones, fmax=fmax)
    bound = 0.5 * abs(float(free.y[0]))
    limits = InputLimits(np.ones((1, 1)), np.array([-bound]), np.array([bound]), ("joint x",))
    held = optimize_forces(fc0, E, cones, fmax=fmax, limits=limits)
    assert held.feasible and abs(abs(held.y[0]) - bound) < 1e-6 * bound
    assert float(np.min(held.margins)) < float(np.min(free.margins)) - 1e-6  # the limit costs margin
    assert held.kkt_residual < 1e-6 and "at the end of a range: joint x" in held.note
    wide = InputLimits(np.ones((1, 1)), np.array([-10 * bound]), np.array([10 * bound]), ("joint x",))
    same = optimize_forces(fc0, E, cones, fmax=fmax, limits=wide)
    assert same.note is None and np.allclose(same.y, free.y, rtol=1e-6)
    barrier = optimize_forces(fc0, E, cones, fmax=fmax, limits=limits, method="barrier")
    assert abs(barrier.y[0]) > bound and not barrier.feasible and "leaves the hand's ranges: joint x" in barrier.note
