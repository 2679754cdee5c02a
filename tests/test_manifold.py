"""The equilibrium manifold (Sec. 5, eq. 27) against the FGM and against simulation.

- Its Jacobian at the reference, by this test's own central differences of F over every
  variable (dependent and inputs), is the FGM assembled from the extracted terms, block by
  block, on every bundled model: the paper's claim that the FGE is the tangent plane, and an
  independent check of the extraction (the residual applies forces with mj_applyFT, the
  extraction differentiates mj_jac products).
- Newton's equilibria agree with the settled spring-mode replays of the same inputs (a
  dynamic simulation of the same forces) on every bundled model.
- validate --mode statics converges with order 2 on every bundled model.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from test_models import MODELS, SPECS, needs, rolling

MATERIAL = [p for p in SPECS if not rolling(p)]  # the manifold models material points

from graspkit import assemble_fgm, load_grasp
from graspkit.errors import InputError, SimulationError
from graspkit.scene.spec import load_spec
from graspkit.sim.manifold import EquilibriumError, Manifold, solve_equilibrium
from graspkit.sim.springs import SpringReplay
from graspkit.sim.validation import unit_cases, validate

ROOT = Path(__file__).resolve().parents[1]
_GRASPS: dict = {}


def grasp_of(path: Path):
    needs(path)
    if path not in _GRASPS:
        _GRASPS[path] = load_grasp(path, progress=lambda s: None)
    return _GRASPS[path]


def central_jacobian(manifold: Manifold, h: float = 1e-6) -> np.ndarray:
    """dF/d(dphi) at the reference over the FGM's columns, by central differences."""
    cols = manifold.fgm.cols
    ref = manifold.reference

    def F(dphi):
        v = cols.split(dphi)
        x = np.concatenate([v[n] for n in manifold.dependent.names])
        return manifold.residual(x, v["w"], v[ref])

    out = np.zeros(manifold.fgm.matrix.shape)
    for k in range(cols.total):
        e = np.zeros(cols.total)
        e[k] = h
        out[:, k] = (F(e) - F(-e)) / (2 * h)
    return out


@pytest.mark.parametrize("path", MATERIAL, ids=[p.name for p in MATERIAL])
def test_the_manifolds_jacobian_at_the_reference_is_the_fgm(path):
    grasp = grasp_of(path)
    manifold = Manifold(grasp)
    assert manifold.reference_residual() < 1e-12
    fgm = assemble_fgm(grasp.model)
    jac = central_jacobian(manifold)
    scale = float(np.abs(fgm.matrix).max())
    for row in fgm.rows.names:
        for col in fgm.cols.names:
            r, c = fgm.rows.indices([row]), fgm.cols.indices([col])
            diff = np.abs(jac[np.ix_(r, c)] - fgm.matrix[np.ix_(r, c)]).max()
            assert diff <= 1e-7 * scale, f"{path.name}: block ({row}, {col}) differs by {diff:.2e} (FGM scale {scale:.3g})"


@pytest.mark.parametrize("conventions", [("coincident", "world"), ("material", "object"), ("coincident", "object")])
def test_the_jacobian_is_the_fgm_in_the_other_conventions(conventions):
    """SoftGrasp's conventions: J at the hand point coincident with the object's, w in the object
    frame (U_g = 0); planar (the seed hand) and spatial (the tripod)."""
    for name in ("seed_power_grasp_synergy.toml", "tripod_hand.toml"):
        spec = load_spec(ROOT / "models" / name)
        spec = dataclasses.replace(spec, conventions=dataclasses.replace(
            spec.conventions, jacobian=conventions[0], wrench=conventions[1]))
        grasp = load_grasp(spec, progress=lambda s: None)
        manifold = Manifold(grasp)
        fgm = assemble_fgm(grasp.model)
        assert manifold.reference_residual() < 1e-12
        diff = np.abs(central_jacobian(manifold) - fgm.matrix).max()
        assert diff <= 1e-7 * np.abs(fgm.matrix).max(), f"{name} {conventions}: {diff:.2e}"


def test_newton_can_refuse_an_equilibrium_outside_the_friction_cones():
    grasp = grasp_of(ROOT / "models" / "seed_power_grasp.toml")
    manifold, cones = Manifold(grasp), grasp.friction_cones()
    solve_equilibrium(manifold, w=[1.0, 0, 0], cones=cones)  # inside
    with pytest.raises(EquilibriumError, match=r"contact 3 (slips|detaches) .friction margin -"):
        solve_equilibrium(manifold, w=[3.0, 0, 0], cones=cones)


def _groups(values: dict, names) -> tuple[list[str], list[str]]:
    disp = [n for n in names if n in ("u", "q", "sigma", "q_r")]
    return disp, [n for n in names if n not in disp]


@pytest.mark.parametrize("path", MATERIAL, ids=[p.name for p in MATERIAL])
def test_newton_agrees_with_the_settled_spring_replay(path):
    grasp = grasp_of(path)
    manifold, replay = Manifold(grasp), SpringReplay(grasp)
    cases = unit_cases(grasp)
    for label, dw, dref in (cases[0], cases[-1]):  # the reference input's first direction, a moment
        eq = solve_equilibrium(manifold, w=1e-2 * dw, reference=1e-2 * dref)
        assert eq.residual < 1e-12 and eq.iterations <= 25  # chord steps contract by 4 or better
        sim = replay.run(dw=1e-2 * dw, dref=1e-2 * dref)
        assert sim.settle.settled
        names = [n for n in sim.outputs if n in eq.values]
        disp, force = _groups(eq.values, names)
        d_scale = np.linalg.norm(np.concatenate([eq.values[n] for n in disp]))
        f_scale = np.linalg.norm(np.concatenate([eq.values[n] for n in force]))
        f_scale = max(f_scale, float(np.abs(grasp.model.Kc).max()) * d_scale)  # forces a motion would bring
        for n in names:
            diff = np.linalg.norm(sim.outputs[n] - eq.values[n]) / (d_scale if n in disp else f_scale)
            assert diff < 1e-8, f"{path.name} {label}: d{n} differs by {diff:.1e} of its group's scale"


@pytest.mark.parametrize("path", MATERIAL, ids=[p.name for p in MATERIAL])
def test_validation_by_statics_converges_with_order_two(path):
    grasp = grasp_of(path)
    result = validate(grasp, mode="statics", amplitudes=(1e-2, 3e-3, 1e-3))
    assert result.all_settled and result.reference_residual < 1e-12
    orders = [o for c in result.cases for o in c.order.values() if o is not None]
    assert orders and min(orders) >= 1.9


def test_newton_names_why_it_stops():
    grasp = grasp_of(ROOT / "models" / "seed_power_grasp_synergy.toml")
    manifold = Manifold(grasp)
    with pytest.raises(EquilibriumError, match="did not converge in 1 iterations"):
        solve_equilibrium(manifold, reference=[0.3], max_iter=1)
    with pytest.raises(EquilibriumError, match="wall-clock budget"):
        solve_equilibrium(manifold, reference=[0.3], budget=0.0)
    with pytest.raises(InputError, match="dsigma_r has 2 entries; expected 1"):
        solve_equilibrium(manifold, reference=[0.1, 0.2])
    with pytest.raises(InputError, match="dw has non-finite entries"):
        solve_equilibrium(manifold, w=[np.nan, 0, 0])


def test_a_large_input_needs_the_jacobian_at_the_current_point():
    """Far from the reference the reference's Phi_d* stops contracting: Newton re-evaluates
    dF/dx where it is and still reaches the tolerance; the first-order point is then far off."""
    grasp = grasp_of(ROOT / "models" / "seed_power_grasp_synergy.toml")
    manifold = Manifold(grasp)
    eq = solve_equilibrium(manifold, reference=[3.0])
    assert eq.residual < 1e-12 and eq.jacobians >= 1
    linear = manifold.predict(np.zeros(3), np.array([3.0]))
    x = np.concatenate([eq.values[n] for n in manifold.dependent.names])
    assert np.linalg.norm(x - linear) > 1e-2 * np.linalg.norm(x)


def test_the_manifold_refuses_a_rolling_grasp():
    grasp = load_grasp(MODELS / "seed_power_grasp_synergy_rolling.toml", progress=lambda s: None)
    with pytest.raises(SimulationError, match="material-point contacts.*--mode contacts"):
        Manifold(grasp)
