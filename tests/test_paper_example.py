"""Sec. 7 of the paper: the power grasp, fully actuated (7.1.1) and with one synergy (7.1.2).

The model comes from the reconstructed geometry in shared/reference through the closed-form
planar helper (tests/planar.py); the expected numbers are the paper's, as the reference file
transcribes them.
"""

import numpy as np
import pytest
from planar import load_reference, seed_power_grasp_terms

from graspkit import GraspModel, assemble_fgm, canonical_form, decompose, gerome_b

REF = load_reference()
K = REF["stiffness"]


def model(case: str) -> GraspModel:
    terms = seed_power_grasp_terms(REF)
    S = None if case == "fully_actuated" else np.array(REF["cases"][case]["synergy_matrix"], float)
    return GraspModel(**terms, Kc=K["kc"], Kq=K["kq"], Ks=K["ks"], S=S)


@pytest.fixture(scope="module", params=[False, True], ids=["float", "exact"])
def fully_actuated(request):
    fgm = assemble_fgm(model("fully_actuated"))
    return fgm, decompose(fgm, exact=request.param)


def test_fully_actuated_sizes(fully_actuated):
    fgm, dec = fully_actuated
    expected = REF["cases"]["fully_actuated"]["expected"]
    assert list(fgm.shape) == expected["fgm_shape"]
    assert dec.rank == expected["fgm_rank"]
    assert dec.solution_space_dim == expected["solution_space_dim"]
    assert dec["pure_squeeze"].dim == expected["pure_squeeze_dim"]
    assert dec["kinematic_grasp"].dim == expected["kinematic_grasp_dim"]
    # "together they complete the internal solution subspace"
    assert dec["internal"].dim == expected["pure_squeeze_dim"] + expected["kinematic_grasp_dim"]


def test_kinematic_grasp_displacements_eqs_28_to_30(fully_actuated):
    fgm, dec = fully_actuated
    sub = dec["kinematic_grasp"]
    for case in REF["cases"]["fully_actuated"]["expected"]["kinematic_grasp_displacements"]:
        du = np.array(case["du"])
        # the reported basis is in reduced echelon form on du: combine it to the paper's du
        coeffs = np.linalg.lstsq(sub.blocks()["u"], du, rcond=None)[0]
        v = sub.layout.split(sub.basis @ coeffs)
        np.testing.assert_allclose(v["u"], du, atol=1e-12, err_msg=case["eq"])
        np.testing.assert_allclose(v["q"], case["dq"], atol=1e-12, err_msg=case["eq"])
        np.testing.assert_allclose(v["tau"], case["dtau"], atol=1e-12, err_msg=case["eq"])
        np.testing.assert_allclose(v["fc"], 0, atol=1e-12)
        np.testing.assert_allclose(v["w"], 0, atol=1e-12)


def test_eqs_28_to_30_solve_the_fge_independently():
    """dw = 0, dfc = 0 and the paper's du, dq, dtau satisfy eq. (14) with some dsigma, deta."""
    fgm = assemble_fgm(model("fully_actuated"))
    for case in REF["cases"]["fully_actuated"]["expected"]["kinematic_grasp_displacements"]:
        known = fgm.cols.join({"u": case["du"], "q": case["dq"], "tau": case["dtau"]})
        free = fgm.cols.indices(["eta", "sigma", "sigma_r"])
        x, *_ = np.linalg.lstsq(fgm.matrix[:, free], -fgm.matrix @ known, rcond=None)
        residual = fgm.matrix @ known + fgm.matrix[:, free] @ x
        assert np.max(np.abs(residual)) < 1e-12, case["eq"]


@pytest.mark.parametrize("exact", [False, True], ids=["float", "exact"])
def test_one_synergy_eqs_32_33(exact):
    expected = REF["cases"]["one_synergy"]["expected"]
    fgm = assemble_fgm(model("one_synergy"))
    assert list(fgm.shape) == expected["fgm_shape"]
    dec = decompose(fgm, exact=exact)
    assert dec.solution_space_dim == expected["solution_space_dim"]
    assert dec["pure_squeeze"].dim == expected["pure_squeeze_dim"]
    for cf in (canonical_form(fgm), gerome_b(fgm)):
        r = cf.response(dw=expected["input"]["dw"], dsigma_r=expected["input"]["dsigma_r"])
        np.testing.assert_allclose(r["fc"], expected["dfc"], atol=5e-5)  # 4 digits as printed
        np.testing.assert_allclose(r["u"], expected["du"], atol=1e-12)


def test_synergy_pure_squeeze_is_the_response_to_the_synergy():
    """The single pure squeeze is the squeeze along both diagonals that dsigma_r = 1 produces."""
    fgm = assemble_fgm(model("one_synergy"))
    fc_squeeze = decompose(fgm)["pure_squeeze"].blocks()["fc"][:, 0]
    fc_response = canonical_form(fgm).response(dsigma_r=[1.0])["fc"]
    cos = abs(fc_squeeze @ fc_response) / np.linalg.norm(fc_squeeze) / np.linalg.norm(fc_response)
    assert cos == pytest.approx(1.0, abs=1e-12)
