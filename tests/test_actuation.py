"""Actuation chains (graspkit.model.actuation): every chain's FGM against one written out here from
its equations, grasp compliance against the classical series-spring formula, GEROME-B, the
symbolic form and the decomposition on random hands, the generalized Sec. 6 definition, and
the named errors for invalid chains."""

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from randomhands import CHAINS, random_chain_model

from graspkit import (
    InputError,
    SingularFGMError,
    assemble_fgm,
    canonical_form,
    decompose,
    gerome_b,
)
from graspkit.algebra.decomposition import TASKS
from graspkit.model.actuation import actuation

SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
chains = st.sampled_from(CHAINS)
hands = st.builds(dict, seed=st.integers(0, 2**32 - 1), spatial=st.booleans(), fingers=st.integers(2, 3),
                  joints=st.integers(2, 4), synergies=st.integers(1, 3))


def written_out(m):
    """The FGM of ``m``'s chain, row block by row block, as the module doc of graspkit.model.actuation
    states the equations: {equation: {variable: block}}."""
    nq, nw, c = m.J.shape[1], m.G.shape[0], m.G.shape[1]
    I = np.eye  # noqa: E741
    rows = {
        "object_equilibrium": {"fc": m.G, "u": m.Ug, "w": I(nw)},
        "hand_equilibrium": {"fc": -m.J.T, "tau": I(nq), "u": -m.Uj, "q": -m.Qj},
        "contact_law": {"fc": I(c), "u": m.Kc @ m.G.T, "q": -m.Kc @ m.J},
    }
    parts = m.actuation.parts
    if parts == ("compliant_joints",):
        rows["joint_elasticity"] = {"tau": I(nq), "q": m.Kq, "q_r": -m.Kq}
    if "hard_synergy" in parts:
        ns = m.S.shape[1]
        if parts[0] == "compliant_joints":  # q_r = S sigma inside the joint spring
            rows["joint_elasticity"] = {"tau": I(nq), "q": m.Kq, "sigma": -m.Kq @ m.S}
        else:  # rigid joints
            rows["synergy_kinematics"] = {"q": I(nq), "sigma": -m.S}
        rows["synergy_equilibrium"] = {"tau": -m.S.T, "eta": I(ns), "sigma": -m.Sigma}
        if "compliant_synergy" in parts:
            rows["synergy_elasticity"] = {"eta": I(ns), "sigma": m.Ks, "sigma_r": -m.Ks}
    if "adaptive_synergy" in parts:
        nt = m.R.shape[0]
        x = "q"
        if parts[0] == "compliant_joints":
            rows["joint_elasticity"] = {"tau": I(nq), "q": m.Kq, "q_r": -m.Kq}
            x = "q_r"
        rows["tendon_equilibrium"] = {"tau": I(nq), "eta": -m.R.T, x: m.Ke}
        rows["tendon_elasticity"] = {"eta": I(nt), x: m.Kt @ m.R, "sigma_r": -m.Kt}
    return rows


def dense(rows, fgm):
    M = np.zeros(fgm.shape)
    for e, terms in rows.items():
        for v, block in terms.items():
            M[fgm.rows.slice(e), fgm.cols.slice(v)] += block
    return M


def solvable(model, inputs=None):
    fgm = assemble_fgm(model)
    try:
        cf = canonical_form(fgm, inputs=inputs)
    except SingularFGMError:
        assume(False)
    assume(cf.condition_number < 1e8)
    return fgm, cf


@pytest.mark.parametrize("parts", CHAINS, ids=["-".join(p) for p in CHAINS])
def test_fgm_equals_the_written_out_equations(parts):
    for seed in range(3):
        model = random_chain_model(seed, parts, spatial=bool(seed % 2))
        fgm = assemble_fgm(model)
        rows = written_out(model)
        assert set(rows) == set(fgm.rows.names)
        np.testing.assert_array_equal(fgm.matrix, dense(rows, fgm))
        act = fgm.actuation
        # eq. (15)'s count: nullity #w + #(reference input), with full row rank
        assert fgm.shape[1] - fgm.shape[0] == model.sizes["w"] + model.sizes[act.reference]
        assert np.linalg.matrix_rank(fgm.matrix) == fgm.shape[0]


def test_the_soft_synergy_is_eq_14():
    act = actuation("soft_synergy")
    assert act.parts == ("compliant_joints", "hard_synergy", "compliant_synergy")
    assert act.variable_names == ("fc", "tau", "eta", "u", "q", "sigma", "w", "sigma_r")
    assert act.equation_names == ("object_equilibrium", "hand_equilibrium", "contact_law", "joint_elasticity",
                                  "synergy_equilibrium", "synergy_elasticity")
    assert (act.reference, act.force) == ("sigma_r", "eta")


def series_joint_compliance(m):
    """The joints' compliance seen from the contacts with the actuation input held, for the
    chain's series springs (classical: compliances in series add; a rigid link adds none)."""
    parts, nq = m.actuation.parts, m.J.shape[1]
    C = np.linalg.inv(m.Kq) if parts[0] == "compliant_joints" else np.zeros((nq, nq))
    if "compliant_synergy" in parts:
        C = C + m.S @ np.linalg.inv(m.Ks) @ m.S.T
    if "adaptive_synergy" in parts:
        C = C + np.linalg.pinv(m.Ke + m.R.T @ m.Kt @ m.R)
    return C


@pytest.mark.parametrize("parts", CHAINS, ids=["-".join(p) for p in CHAINS])
def test_grasp_compliance_is_the_series_spring_formula(parts):
    """Without preload (Q_j = U_j = U_g = Sigma = 0): C_g = (G K_eff G^T)^-1 with
    K_eff = (K_c^-1 + J C_q J^T)^-1, C_q the chain's joint compliance."""
    for seed in range(4):
        model = random_chain_model(seed + 10, parts, spatial=bool(seed % 2), synergies=3)
        rng = np.random.default_rng(seed)
        fields = _fields(model)  # without the preload terms Q_j, U_j, U_g, Sigma
        if "adaptive_synergy" in parts:  # return springs everywhere: K_e + R^T K_t R invertible
            fields["Ke"] = rng.uniform(1, 5, size=model.J.shape[1])
        model = type(model)(**fields)
        C_q = series_joint_compliance(model)
        K_eff = np.linalg.inv(np.linalg.inv(model.Kc) + model.J @ C_q @ model.J.T)
        expected = np.linalg.inv(model.G @ K_eff @ model.G.T)
        cf = canonical_form(assemble_fgm(model))
        np.testing.assert_allclose(cf.grasp_compliance, expected, rtol=1e-8, atol=1e-10 * np.max(np.abs(expected)))


def _fields(model):
    out = {n: getattr(model, n) for n in model.actuation.parameters if n not in ("Qj", "Uj", "Ug", "Sigma")}
    out.update(G=model.G, J=model.J, Kc=model.Kc)
    return dict(out, contact_sizes=model.contact_sizes, actuation=model.actuation)


@SETTINGS
@given(chains, hands, st.booleans(), st.booleans())
def test_gerome_b_equals_lu_for_every_chain_and_input_choice(parts, params, by_u, by_force):
    model = random_chain_model(parts=parts, **params)
    act = model.actuation
    inputs = ("u" if by_u else "w", act.force if by_force else act.reference)
    fgm, cf = solvable(model, inputs)
    gb = gerome_b(fgm, inputs=inputs)
    scale = np.max(np.abs(cf.phi_i))
    np.testing.assert_allclose(gb.phi_i, cf.phi_i, atol=1e-8 * scale * cf.condition_number ** 0.5)
    assert gb.residual < 1e-9


@SETTINGS
@given(chains, hands)
@example(("compliant_joints",), dict(seed=1813739446, spatial=False, fingers=2, joints=4, synergies=1))
def test_decomposition_identities_for_every_chain(parts, params):
    model = random_chain_model(parts=parts, **params)
    fgm, cf = solvable(model)
    dec = decompose(fgm, canonical=cf)
    nref = model.sizes[fgm.actuation.reference]
    dims = {k: s.dim for k, s in dec.subspaces.items()}
    assert dec.solution_space_dim == model.sizes["w"] + nref == scipy.linalg.null_space(fgm.matrix).shape[1]
    assert dims["internal"] == nref
    assert dims["internal"] == (
        dims["pure_squeeze"] + dims["kinematic_grasp"] + dims["spurious_squeeze"] + dims["redundant_motions"]
    )
    # Sec. 6: the external structural forces keep the whole underactuation level still
    ext = dec["external_structural"]
    assert ext.zero == fgm.actuation.level
    if ext.dim:
        assert np.all(ext.basis[fgm.cols.indices(fgm.actuation.level)] == 0)
        assert np.max(np.abs(fgm.matrix @ ext.basis)) < 1e-7 * np.max(np.abs(fgm.matrix)) * np.max(np.abs(ext.basis))


@SETTINGS
@given(hands)
def test_generalized_external_structural_force_is_sec_4_1_5_for_the_soft_synergy(params):
    """deta = dsigma_r = 0 (Sec. 4.1.5) and deta = dsigma = dsigma_r = 0 (Sec. 6) are one subspace."""
    model = random_chain_model(parts=CHAINS[4], **params)
    fgm, cf = solvable(model)
    dec = decompose(fgm, canonical=cf, tasks={"sec4": TASKS["external_structural"]})
    general = decompose(fgm, canonical=cf)["external_structural"]
    assert general.zero == ("eta", "sigma", "sigma_r")
    assert dec["sec4"].dim == general.dim
    if general.dim:
        both = np.hstack([dec["sec4"].basis, general.basis])
        assert np.linalg.matrix_rank(both, tol=1e-8 * np.max(np.abs(both))) == general.dim


@pytest.mark.parametrize("parts, problem", [
    (["gripper"], "is unknown; the parts are compliant_joints, hard_synergy, soft_synergy"),
    ([], "it is empty"),
    (["hard_synergy", "compliant_joints"], "compliant_joints can only come first"),
    (["compliant_synergy"], "compliant_synergy must follow hard_synergy"),
    (["hard_synergy", "adaptive_synergy"], "both a hard and an adaptive synergy"),
    (["compliant_joints", "soft_synergy"], "give it alone"),
    (["hard_synergy", "hard_synergy"], "a part repeats"),
])
def test_invalid_chains_are_named_with_the_valid_ones(parts, problem):
    with pytest.raises(InputError) as info:
        actuation(parts)
    assert problem in str(info.value)
    if "not a valid chain" in str(info.value):
        assert "compliant_joints -> adaptive_synergy" in str(info.value)


def test_parameters_of_absent_parts_are_refused():
    model = random_chain_model(0, ("adaptive_synergy",))
    fields = _fields(model)
    with pytest.raises(InputError, match="Ks is given, but the actuation adaptive_synergy has no compliant_synergy"):
        type(model)(**fields, Ks=1.0)
    fields.pop("R")
    with pytest.raises(InputError, match="R .the tendon matrix"):
        type(model)(**fields)


def test_inputs_are_checked_against_the_chain():
    model = random_chain_model(0, ("compliant_joints",))
    fgm = assemble_fgm(model)
    assert canonical_form(fgm).inputs == ("w", "q_r")
    assert canonical_form(fgm, inputs=("w", "tau")).inputs == ("w", "tau")
    with pytest.raises(InputError, match=r"valid choice for the actuation compliant_joints; expected one of \(w, q_r\)"):
        canonical_form(fgm, inputs=("w", "sigma_r"))


def test_the_soft_synergy_pivots_are_eq_23s_diagonal():
    from graspkit.algebra.gerome import DEFAULT_PIVOTS, pivot_preferences

    assert pivot_preferences() == DEFAULT_PIVOTS
