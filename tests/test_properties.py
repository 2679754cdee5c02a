"""Invariants of the FGM, its canonical form and its decomposition on random hands (hypothesis).

Subspace dimensions are checked against an SVD computation written here, independent of
graspkit's RREF method: dim{Z=0} is the nullity of [Phi*; E_Z] (E_Z selects Z's entries).
"""

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from randomhands import random_model

from graspkit import TASKS, SingularFGMError, assemble_fgm, canonical_form, decompose, gerome_b

hands = st.builds(
    dict,
    seed=st.integers(0, 2**32 - 1),
    spatial=st.booleans(),
    fingers=st.integers(2, 3),
    joints=st.integers(2, 4),
    synergies=st.one_of(st.none(), st.integers(1, 6)),
)
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def build(params):
    model = random_model(**params)
    fgm = assemble_fgm(model)
    try:
        cf = canonical_form(fgm)
    except SingularFGMError:
        assume(False)
    assume(cf.condition_number < 1e8)
    return model, fgm, cf


def svd_null(A):
    return scipy.linalg.null_space(A, rcond=1e-9)


def svd_zero_space(fgm, names):
    sel = np.eye(fgm.cols.total)[fgm.cols.indices(names)]
    scale = np.max(np.abs(fgm.matrix))
    return svd_null(np.vstack([fgm.matrix / scale, sel]))


def svd_rank(A):
    return int(np.linalg.matrix_rank(A, tol=1e-9 * max(1.0, np.max(np.abs(A))))) if A.size else 0


def svd_task_dim(fgm, zero, nonzero):
    base = svd_zero_space(fgm, zero)
    if not nonzero:
        return base.shape[1], np.zeros((fgm.cols.total, 0))
    sums = np.hstack([svd_zero_space(fgm, list(zero) + [n]) for n in nonzero])
    return base.shape[1] - svd_rank(sums), sums


@SETTINGS
@given(hands)
def test_gerome_b_equals_direct_canonical_form(params):
    _, fgm, cf = build(params)
    gb = gerome_b(fgm)
    scale = np.max(np.abs(cf.phi_i))
    np.testing.assert_allclose(gb.phi_i, cf.phi_i, atol=1e-8 * scale * cf.condition_number ** 0.5)
    assert gb.residual < 1e-9 and cf.residual < 1e-9


@SETTINGS
@given(hands)
def test_solution_space_identities(params):
    model, fgm, _ = build(params)
    dec = decompose(fgm)
    sz = model.sizes
    assert dec.rank == fgm.shape[0]
    assert dec.solution_space_dim == sz["w"] + sz["sigma"] == svd_null(fgm.matrix).shape[1]
    gamma = dec.space.gamma
    assert np.max(np.abs(fgm.matrix @ gamma)) < 1e-9 * np.max(np.abs(fgm.matrix)) * np.max(np.abs(gamma))
    dims = {k: s.dim for k, s in dec.subspaces.items()}
    assert dims["internal"] == sz["sigma"]  # dw = 0 removes the #w wrench inputs
    assert dims["internal"] == (
        dims["pure_squeeze"] + dims["kinematic_grasp"] + dims["spurious_squeeze"] + dims["redundant_motions"]
    )


@SETTINGS
@given(hands, st.booleans())
# found by CI: a presentation RREF that took rounding noise for pivots (SVD nullspace), and a
# complement decided on stacked bases instead of their coefficients (canonical nullspace)
@example(dict(seed=104025, spatial=False, fingers=3, joints=3, synergies=None), False)
@example(dict(seed=1, spatial=False, fingers=3, joints=3, synergies=None), False)
@example(dict(seed=3154809568, spatial=False, fingers=2, joints=4, synergies=None), True)
def test_rref_subspaces_match_svd(params, from_canonical):
    _, fgm, cf = build(params)
    dec = decompose(fgm, canonical=cf if from_canonical else None)
    assert dec.tolerances["nullspace"].startswith("canonical" if from_canonical else "SVD")
    for name, task in TASKS.items():
        sub = dec[name]
        dim, sums = svd_task_dim(fgm, task.zero, task.nonzero)
        assert sub.dim == dim, name
        if not sub.dim:
            continue
        V = sub.basis / np.max(np.abs(sub.basis), axis=0)
        assert np.max(np.abs(fgm.matrix @ V)) < 1e-7 * np.max(np.abs(fgm.matrix)), name
        assert np.all(V[fgm.cols.indices(task.zero)] == 0), name
        # the basis completes the sum of the {Z=0, n=0} to {Z=0}: it is a complement
        assert svd_rank(np.hstack([sums, V])) == svd_rank(sums) + sub.dim, name


@SETTINGS
@given(hands, st.sampled_from([("w", "sigma_r"), ("u", "sigma_r"), ("w", "eta"), ("u", "eta")]))
def test_response_solves_the_fge_for_every_input_choice(params, inputs):
    model, fgm, _ = build(params)
    try:
        cf = canonical_form(fgm, inputs=inputs)
    except SingularFGMError:
        assume(False)
    assume(cf.condition_number < 1e8)
    rng = np.random.default_rng(params["seed"])
    given_ = {i: rng.normal(size=model.sizes[i]) for i in inputs}
    out = cf.response(given_)
    dphi = fgm.cols.join({**out, **given_})
    assert np.max(np.abs(fgm.matrix @ dphi)) < 1e-8 * np.max(np.abs(fgm.matrix)) * np.max(np.abs(dphi))
    gb = gerome_b(fgm, inputs=inputs)
    np.testing.assert_allclose(gb.phi_i, cf.phi_i, atol=1e-7 * np.max(np.abs(cf.phi_i)) * cf.condition_number ** 0.5)


@SETTINGS
@given(hands)
def test_grasp_stiffness_inverts_grasp_compliance(params):
    _, fgm, cf = build(params)
    stiff = canonical_form(fgm, inputs=("u", "sigma_r"))
    np.testing.assert_allclose(
        stiff.grasp_stiffness @ cf.grasp_compliance, np.eye(fgm.cols.size("w")), atol=1e-7 * cf.condition_number
    )


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**32 - 1), st.one_of(st.none(), st.integers(1, 3)))
def test_exact_and_float_decompositions_agree(seed, synergies):
    """On exactly rational hands (positions and preload on a 1/8 grid, integer stiffness and
    synergies) exact rational RREF and the float method with its tolerance agree."""
    from planar import random_planar_hand

    from graspkit import GraspModel

    rng = np.random.default_rng(seed)
    terms = random_planar_hand(rng, fingers=2, joints=3, soft=True, grid=0.125)
    nq = terms["J"].shape[1]
    S = None if synergies is None else rng.integers(-2, 3, size=(nq, synergies)).astype(float)
    ns = nq if S is None else synergies
    model = GraspModel(**terms, Kc=[float(rng.integers(5, 20)) for _ in terms["contact_sizes"]],
                       Kq=rng.integers(1, 10, size=nq).astype(float), Ks=rng.integers(1, 10, size=ns).astype(float), S=S)
    fgm = assemble_fgm(model)
    a, b = decompose(fgm), decompose(fgm, exact=True)
    assert {k: s.dim for k, s in a.subspaces.items()} == {k: s.dim for k, s in b.subspaces.items()}


@pytest.mark.parametrize("seed", range(5))
def test_planar_closed_form_matches_complex_step(seed):
    """The planar helper's hand-derived terms equal complex-step derivatives of a planar
    chain written as a spatial one (revolute z joints, object chain restricted to x, y, rz)."""
    from planar import PlanarContact, planar_terms
    from spatial import Contact, SpatialHand

    rng = np.random.default_rng(seed)
    pts = [[tuple(rng.normal(size=2)) for _ in range(3)] for _ in range(2)]
    contacts = [PlanarContact(f, 2, tuple(rng.normal(size=2)), tuple(rng.normal(size=2))) for f in range(2)]
    o = tuple(rng.normal(scale=0.2, size=2))
    planar = planar_terms(pts, contacts, o)
    z = np.array([0, 0, 1.0])
    offsets = [[np.array([*pts[f][0], 0.0])] + [np.array([*np.subtract(pts[f][j], pts[f][j - 1]), 0.0]) for j in (1, 2)]
               for f in range(2)]
    sc = [Contact(k.finger, 2, np.array([*np.subtract(k.point, pts[k.finger][2]), 0.0]), np.eye(3), 3,
                  np.array([*k.preload, 0.0])) for k in contacts]
    hand = SpatialHand([(np.eye(3), np.zeros(3))] * 2, offsets, [[z] * 3] * 2, sc, np.array([*o, 0.0]))
    spatial = hand.terms()
    rows = [0, 1, 3, 4]  # the x, y force components of the two contacts
    dofs = [0, 1, 5]  # slide x, slide y, hinge z
    np.testing.assert_allclose(spatial["J"][rows], planar["J"], atol=1e-12)
    np.testing.assert_allclose(spatial["G"][np.ix_(dofs, rows)], planar["G"], atol=1e-12)
    np.testing.assert_allclose(spatial["Qj"], planar["Qj"], atol=1e-12)
    np.testing.assert_allclose(spatial["Uj"][:, dofs], planar["Uj"], atol=1e-12)
    np.testing.assert_allclose(spatial["Ug"][np.ix_(dofs, dofs)], planar["Ug"], atol=1e-12)


@SETTINGS
@given(hands, st.permutations(list(range(8))), st.integers(1, 8))
def test_fgm_columns_in_any_order_are_the_matrix_columns(params, order, count):
    """FGM.columns of adjacent blocks (a view) and of any other choice (a copy) against the
    columns picked one index at a time from the block offsets."""
    fgm = assemble_fgm(random_model(**params))
    names = [fgm.cols.names[i] for i in order[:count]]
    expected = np.column_stack([fgm.matrix[:, fgm.cols.slice(n)] for n in names])
    np.testing.assert_array_equal(fgm.columns(names), expected)
    adjacent = list(fgm.cols.names[min(order[:count]) : max(order[:count]) + 1])
    span = fgm.cols.span(adjacent)
    assert span == slice(fgm.cols.slice(adjacent[0]).start, fgm.cols.slice(adjacent[-1]).stop)
    if fgm.cols.span(names) is not None:  # then the blocks cover one range, in order
        assert all(fgm.cols.slice(a).stop == fgm.cols.slice(b).start for a, b in zip(names, names[1:]))
