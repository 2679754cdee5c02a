"""Quality indices, ellipsoids, grasp wrench space and classification, against formulas and
oracles written out here (not graspkit's code paths), closed forms and invariances."""

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from graspkit import FrictionCones, GraspModel, analyze
from graspkit.cli import main
from graspkit.errors import InputError
from graspkit.quality import classify, compliance_ellipsoid, force_manipulability, kinematic_manipulability, quality_indices, wrench_space

MODELS = Path(__file__).resolve().parents[1] / "models"
PLANAR_HARD = np.array([[1.0, 0, 0, 0, 0, 0], [0, 1.0, 0, 0, 0, 0]])
HARD = np.eye(6)[:3]
SOFT = np.eye(6)[[0, 1, 2, 3]]


def _random_grasp(seed: int, nq: int = 9, nc: int = 3):
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(6, 3 * nc))
    J = rng.normal(size=(3 * nc, nq))
    return G, J


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_indices_are_synGrasps_formulas(seed):
    G, J = _random_grasp(seed)
    q = quality_indices(G, J)
    eig = np.linalg.eigvalsh(G @ G.T)
    assert np.isclose(q.min_singular_value_G, np.sqrt(eig[0]), rtol=1e-10)
    assert np.isclose(q.isotropy_index, np.sqrt(eig[0] / eig[-1]), rtol=1e-10)
    HO = np.linalg.pinv(G).T @ J  # SynGrasp's Gc' J with Gc = G' inv(G G')
    e = np.linalg.eigvalsh(HO @ HO.T)
    assert np.isclose(q.distance_singular_configuration, np.sqrt(e[0]), rtol=1e-8)
    assert np.isclose(q.manipulability_ellipsoid_volume, np.sqrt(np.linalg.det(HO @ HO.T)), rtol=1e-8)
    assert np.isclose(q.uniform_transformation, np.sqrt(e[-1] / e[0]), rtol=1e-8)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(-np.pi, np.pi), st.floats(0.1, 10.0))
def test_a_rigid_rotation_of_the_scene_leaves_every_index_unchanged(seed, angle, kc_scale):
    G, J = _random_grasp(seed)
    axis = np.array([1.0, 2.0, 3.0]) / np.sqrt(14)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    T = np.kron(np.eye(2), R)  # world wrench components rotate; contact-frame components do not
    a, b = quality_indices(G, J).to_dict(), quality_indices(T @ G, J).to_dict()
    assert all(np.isclose(a[k], b[k], rtol=1e-9) for k in a)
    cones = FrictionCones((HARD,) * 3, np.tile([1.0, 0, 0], (3, 1)), np.full(3, 0.7), np.zeros(3), np.zeros(3, bool))
    wa, wb = wrench_space(G, cones, length=1.0), wrench_space(T @ G, cones, length=1.0)
    assert np.isclose(wa.epsilon, wb.epsilon, rtol=1e-9, atol=1e-12) and np.isclose(wa.volume, wb.volume, rtol=1e-9)
    # the kinematic indices depend on G and J only: a stiffer contact changes none of them
    Kq, Ks = np.eye(J.shape[1]), np.eye(J.shape[1])
    models = [GraspModel(G=G, J=J, Kc=k, Kq=Kq, Ks=Ks) for k in (1.0, kc_scale)]
    qa, qb = (analyze(m, quality=True).quality.indices.to_dict() for m in models)
    assert qa == qb


def _support_oracle(points: np.ndarray) -> float:
    """min over unit directions d of max_j d . w_j: the inradius about the origin of the hull of
    ``points`` (3-D), by dense sampling of directions and a local refinement."""
    import scipy.optimize

    k = np.arange(20000) + 0.5
    phi, theta = np.arccos(1 - 2 * k / k.size), np.pi * (1 + 5**0.5) * k
    dirs = np.column_stack([np.sin(phi) * np.cos(theta), np.sin(phi) * np.sin(theta), np.cos(phi)])
    h = np.max(dirs @ points.T, axis=1)

    def f(x):
        d = np.array([np.sin(x[0]) * np.cos(x[1]), np.sin(x[0]) * np.sin(x[1]), np.cos(x[0])])
        return float(np.max(points @ d))

    best = np.inf
    for i in np.argsort(h)[:30]:
        d = dirs[i]
        x0 = [np.arccos(np.clip(d[2], -1, 1)), np.arctan2(d[1], d[0])]
        best = min(best, scipy.optimize.minimize(f, x0, method="Nelder-Mead", options={"xatol": 1e-12, "fatol": 1e-14,
                                                                                         "maxiter": 4000}).fun)
    return best


def _disk_grasp(mu: float, angles=(90.0, 210.0, 330.0)):
    """Planar hard fingers on a unit disk, normals into it, contact frames (n, t)."""
    cols = []
    for a in np.radians(angles):
        p = np.array([np.cos(a), np.sin(a)])
        n, t = -p, np.array([np.sin(a), -np.cos(a)])
        cross = lambda v: p[0] * v[1] - p[1] * v[0]  # noqa: E731
        cols += [[*n, cross(n)], [*t, cross(t)]]
    G = np.array(cols).T
    k = len(angles)
    cones = FrictionCones((PLANAR_HARD,) * k, np.tile([1.0, 0, 0], (k, 1)), np.full(k, mu), np.zeros(k), np.zeros(k, bool))
    return G, cones


@pytest.mark.parametrize("mu", [0.2, 0.5, 1.0])
def test_the_epsilon_of_a_planar_three_finger_grasp(mu):
    G, cones = _disk_grasp(mu)
    ws = wrench_space(G, cones)
    assert ws.torque_scale == pytest.approx(1.0) and ws.force_closure
    generators = []
    for i in range(3):  # this test's own cone edges: n +- mu t, as wrenches (f, p x f)
        for s in (1.0, -1.0):
            generators.append(G[:, 2 * i] + s * mu * G[:, 2 * i + 1])
    assert ws.epsilon == pytest.approx(_support_oracle(np.array(generators)), rel=1e-7)
    assert ws.epsilon <= mu + 1e-12  # the facet of the three positive-moment edges is at distance mu / |...| <= mu


def test_without_friction_three_fingers_cannot_resist_a_moment():
    G, cones = _disk_grasp(0.0)
    ws = wrench_space(G, cones)
    assert not ws.force_closure and ws.epsilon == 0.0 and "span only 2 of the 3" in ws.note
    assert wrench_space(*_disk_grasp(1e-3)).force_closure  # any friction at all closes it


def _antipodal(model):
    """Two contacts at +-x on a unit sphere, normals into it, contact frames (n, t1, t2)."""
    cols = []
    for p in (np.array([1.0, 0, 0]), np.array([-1.0, 0, 0])):
        n = -p
        t1, t2 = np.array([0, 1.0, 0]), np.cross(n, [0, 1.0, 0])
        R = np.column_stack([n, t1, t2])
        for k in range(3):
            cols.append(np.concatenate([R[:, k], np.cross(p, R[:, k])]))
        if model == "soft":
            for k in range(1):
                cols.append(np.concatenate([np.zeros(3), R[:, 0]]))
    B = SOFT if model == "soft" else HARD
    cones = FrictionCones((B, B), np.tile([1.0, 0, 0], (2, 1)), np.full(2, 0.5), np.full(2, 0.01), np.zeros(2, bool))
    return np.array(cols).T, cones


def test_two_antipodal_hard_fingers_are_not_in_force_closure_soft_ones_are():
    G, cones = _antipodal("hard")
    ws = wrench_space(G, cones)
    assert not ws.force_closure and ws.epsilon == 0.0 and "span only 5 of the 6" in ws.note
    G, cones = _antipodal("soft")
    assert wrench_space(G, cones).force_closure


def test_classification_of_built_grasps():
    # three fingers on a disk, each contact component driven by its own joint: internal forces only
    flags = classify(*_disk_grasp(0.5)[:1], np.eye(6)).flags()
    assert flags == {"graspable": True, "indeterminate": False, "defective": False, "redundant": False,
                     "hyperstatic": False}
    G, _ = _disk_grasp(0.5)
    J = np.zeros((6, 3))
    J[:, :3] = np.eye(6)[:, :3]  # three joints for six contact components: defective
    assert classify(G, J).defective and not classify(G, J).redundant
    J = np.hstack([np.eye(6), np.zeros((6, 1))])  # a joint that moves no contact: redundant
    assert classify(G, J).redundant
    # left and right contacts on the palm (rows of J zero), squeezing through it: hyperstatic
    Gp, _ = _disk_grasp(0.5, angles=(0.0, 180.0, 90.0))
    Jp = np.zeros((6, 2))
    Jp[4:, :] = np.eye(2)
    c = classify(Gp, Jp)
    assert c.hyperstatic and c.bases["hyperstatic"].shape[1] == 1
    f = c.bases["hyperstatic"][:, 0]
    assert np.allclose(Gp @ f, 0, atol=1e-12) and np.allclose(Jp.T @ f, 0, atol=1e-12)
    # two frictionless contacts face to face: a sideways motion and a rotation nobody resists
    assert classify(Gp[:, [0, 2]], np.eye(2)).bases["indeterminate"].shape[1] == 2


def test_ellipsoids_against_their_definitions():
    rng = np.random.default_rng(3)
    Cg = rng.normal(size=(3, 3))
    Cg = Cg @ Cg.T
    e = compliance_ellipsoid(Cg)
    for k in range(3):
        assert np.allclose(Cg @ e.axes[:, k], e.semi_axes[k] * e.axes[:, k])
    Gu, Gr = rng.normal(size=(3, 2)), rng.normal(size=(4, 2))
    e = kinematic_manipulability(Gu, Gr)
    for k in range(2):  # du along an axis, of length semi-axis, for a unit reference input
        x = np.linalg.lstsq(Gu, e.axes[:, k] * e.semi_axes[k], rcond=None)[0]
        assert np.isclose(np.linalg.norm(Gr @ x), 1.0)


def test_force_manipulability_is_the_basis_free_set_projected_off_its_unbounded_axes():
    """The set {Gamma_w x : |Gamma_F x| <= 1} of a held subspace with one structural wrench (a dw
    with no actuation force): its unbounded axis, and the support function of its projection on
    that axis' complement (max of d.dw over the set = |F^+T-weighted d|), whatever the basis."""
    rng = np.random.default_rng(7)
    k, nw, nf = 4, 6, 3
    Gw, Gf = rng.normal(size=(nw, k)), rng.normal(size=(nf, k))
    Gf[:, -1] = 0.0  # x_4: a structural wrench Gw[:, 3], balanced with no actuation force
    structural = Gw[:, 3] / np.linalg.norm(Gw[:, 3])
    P = np.eye(nw) - np.outer(structural, structural)
    first = None
    for trial in range(3):
        T = np.eye(k) if trial == 0 else rng.normal(size=(k, k))  # another basis of the same subspace
        e = force_manipulability(Gw @ T, Gf @ T)
        assert e.unbounded.shape == (nw, 1) and np.isclose(abs(e.unbounded[:, 0] @ structural), 1.0)
        assert np.allclose(structural @ e.axes, 0.0, atol=1e-12)  # finite axes across the unbounded one
        for d in rng.normal(size=(5, nw)):
            # support of {P Gw y : |Gf y| <= 1} over the driven x: max d.P Gw x s.t. |Gf x| <= 1, x_4 free
            # but P kills it; in closed form |(Gf[:, :3]^-T) (P Gw[:, :3])^T d|
            expect = np.linalg.norm(np.linalg.solve(Gf[:, :3].T, (P @ Gw[:, :3]).T @ d))
            got = np.linalg.norm(e.semi_axes * (e.axes.T @ d))  # support of the ellipsoid
            assert np.isclose(got, expect, rtol=1e-9), (trial, got, expect)
        if first is None:
            first = e.semi_axes
        assert np.allclose(e.semi_axes, first, rtol=1e-9)


def test_analyze_json_has_quality_and_classification(capsys):
    assert main(["analyze", str(MODELS / "seed_power_grasp.toml"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    q = doc["quality"]
    assert set(q) >= {"min_singular_value_G", "isotropy_index", "distance_singular_configuration",
                      "manipulability_ellipsoid_volume", "uniform_transformation", "ellipsoids", "gws"}
    assert set(q["gws"]) >= {"epsilon", "volume", "force_closure", "edges", "torque_scale"}
    assert q["gws"]["force_closure"] is True and q["ellipsoids"]["kinematic"]["semi_axes"]
    assert doc["classification"] == {"graspable": True, "indeterminate": False, "defective": False, "redundant": False,
                                     "hyperstatic": False}
    assert np.isclose(q["gws"]["torque_scale"], np.sqrt(2))  # the square's corners, sqrt(2) L from its centre


def test_wrench_space_refuses_bad_settings():
    G, cones = _disk_grasp(0.5)
    with pytest.raises(InputError, match="edges"):
        wrench_space(G, cones, edges=2)
    with pytest.raises(InputError, match="norm"):
        wrench_space(G, cones, norm="L2")
    with pytest.raises(InputError, match="torque scale"):
        wrench_space(G, cones, length=-1.0)


def test_quality_command_needs_only_g_and_j(tmp_path, capsys):
    """A SynGrasp struct file with G and J alone (no stiffness) still gets every kinematic
    measure, the indices equal to SynGrasp's formulas."""
    import scipy.io

    rng = np.random.default_rng(5)
    G, J, S = rng.normal(size=(6, 12)), rng.normal(size=(12, 10)), rng.normal(size=(10, 3))
    path = tmp_path / "grasp.mat"
    scipy.io.savemat(path, {"hand": {"J": J, "S": S, "type": "Paradigmatic"}, "object": {"G": G}})
    assert main(["quality", str(path), "--names", "syngrasp", "--json", "--mu", "0.5"]) == 0
    doc = json.loads(capsys.readouterr().out)
    q = doc["quality"]
    HO = np.linalg.pinv(G).T @ J
    assert np.isclose(q["min_singular_value_G"], np.linalg.svd(G, compute_uv=False)[-1], rtol=1e-12)
    assert np.isclose(q["manipulability_ellipsoid_volume"], np.sqrt(np.linalg.det(HO @ HO.T)), rtol=1e-8)
    # 3 synergies move 3 of the object's 6 directions: H_O H_O^T is singular, as SynGrasp's eigs(.., 'sm') says
    assert q["synergy_space"]["distance_singular_configuration"] == 0.0
    assert q["gws"] is not None and set(doc["classification"]) == {"graspable", "indeterminate", "defective",
                                                                    "redundant", "hyperstatic"}
    assert any("no stiffness" in n for n in q["notes"])
    assert main(["quality", str(MODELS / "seed_power_grasp.toml")]) == 0
    assert "grasp wrench space" in capsys.readouterr().out
