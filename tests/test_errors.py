"""Every invalid input gets a GraspkitError whose message names the input and what was expected."""

import numpy as np
import pytest
from planar import PlanarContact, planar_terms, seed_power_grasp_terms

from graspkit import (
    GraspModel,
    InputError,
    NoPivotError,
    ShapeError,
    SingularFGMError,
    StiffnessError,
    assemble_fgm,
    canonical_form,
    decompose,
    gerome_b,
)
from graspkit.model.layout import BlockLayout

T = seed_power_grasp_terms()


def make(**over):
    kw = dict(T, Kc=10.0, Kq=10.0, Ks=10.0)
    kw.update(over)
    return GraspModel(**kw)


@pytest.mark.parametrize(
    "over, error, words",
    [
        ({"G": np.zeros(8)}, ShapeError, ["G", "(#w, c)"]),
        ({"G": np.zeros((3, 7))}, ShapeError, ["J", "(c, #q)", "c = 7"]),
        ({"J": np.zeros((8, 8, 1))}, ShapeError, ["J", "2-D"]),
        ({"J": "abc"}, ShapeError, ["J"]),
        ({"S": np.zeros((7, 1))}, ShapeError, ["S", "#q = 8", "one per hand joint"]),
        ({"S": np.zeros((8, 9)), "Ks": 1.0}, ShapeError, ["S", "9 synergies", "8 joints", "#sigma <= #q"]),
        ({"S": np.zeros((8, 0))}, ShapeError, ["S", "at least one synergy"]),
        ({"Qj": np.zeros((8, 7))}, ShapeError, ["Qj", "(#q, #q)", "(8, 8)"]),
        ({"Uj": np.zeros((3, 8))}, ShapeError, ["Uj", "(#q, #w)"]),
        ({"Ug": np.zeros(3)}, ShapeError, ["Ug", "(#w, #w)"]),
        ({"Sigma": np.zeros((2, 2))}, ShapeError, ["Sigma", "(#sigma, #sigma)"]),
        ({"J": np.full((8, 8), np.nan)}, InputError, ["J", "non-finite"]),
        ({"Qj": np.full((8, 8), np.inf)}, InputError, ["Qj", "non-finite"]),
        ({"Kc": np.ones((8, 7))}, StiffnessError, ["Kc", "shape (8, 7)", "8x8"]),
        ({"Kc": np.ones(5)}, StiffnessError, ["Kc", "5 entries", "one value per contact"]),
        ({"Kc": -1.0}, StiffnessError, ["Kc", "negative", "positive definite"]),
        ({"Kq": np.diag([1.0] * 7 + [0.0])}, StiffnessError, ["Kq", "singular"]),
        ({"Kq": 0.0}, StiffnessError, ["Kq", "zero"]),
        ({"Ks": np.nan}, StiffnessError, ["Ks", "non-finite"]),
        ({"Kq": np.triu(np.ones((8, 8)))}, StiffnessError, ["Kq", "not symmetric"]),
        ({"Kc": [np.eye(2)] * 3}, StiffnessError, ["Kc", "3 blocks", "4"]),
        ({"Kc": [np.eye(3)] * 4}, StiffnessError, ["Kc", "block 0", "(2, 2)"]),
        ({"Kc": "stiff"}, StiffnessError, ["Kc", "numeric"]),
        ({"Ks": None}, InputError, ["Ks", "required"]),
        ({"contact_sizes": [2, 2, 2]}, ShapeError, ["contact_sizes", "c = 8"]),
    ],
)
def test_model_errors_name_the_input(over, error, words):
    with pytest.raises(error) as info:
        make(**over)
    for word in words:
        assert word in str(info.value), (word, str(info.value))


def test_stiffness_forms_agree():
    blocks = [np.eye(2) * k for k in (1.0, 2.0, 3.0, 4.0)]
    full = np.diag(np.repeat([1.0, 2.0, 3.0, 4.0], 2))
    for form in (blocks, np.stack(blocks), [1.0, 2.0, 3.0, 4.0], np.repeat([1.0, 2.0, 3.0, 4.0], 2), full):
        np.testing.assert_array_equal(make(Kc=form).Kc, full)
    np.testing.assert_array_equal(make(Kq=2.5).Kq, 2.5 * np.eye(8))


def test_singular_phi_d_names_the_object_block():
    # one planar hard-finger contact cannot hold the object's rotation: u is free
    terms = planar_terms([[(0.0, -2.0), (0.0, -1.0)]], [PlanarContact(0, 1, (0.0, -1.0), (0.0, 0.0))])
    fgm = assemble_fgm(GraspModel(**terms, Kc=1.0, Kq=1.0, Ks=1.0))
    with pytest.raises(SingularFGMError) as info:
        canonical_form(fgm)
    assert "u" in info.value.variables
    assert "singular" in str(info.value) and "object" in str(info.value)
    # the decomposition does not need Phi_d: it still works (the FGM keeps full row rank,
    # through the identity block on dw)
    dec = decompose(fgm)
    assert dec.rank == fgm.shape[0] and dec.solution_space_dim == 3 + 2
    dims = {k: s.dim for k, s in dec.subspaces.items()}
    assert dims["internal"] == sum(dims[k] for k in ("pure_squeeze", "kinematic_grasp", "spurious_squeeze", "redundant_motions"))


def test_no_pivot_error_names_the_equations_left():
    terms = planar_terms([[(0.0, -2.0), (0.0, -1.0)]], [PlanarContact(0, 1, (0.0, -1.0), (0.0, 0.0))])
    fgm = assemble_fgm(GraspModel(**terms, Kc=1.0, Kq=1.0, Ks=1.0))
    with pytest.raises(NoPivotError) as info:
        gerome_b(fgm)
    assert "Definition 1" in str(info.value) and "object_equilibrium" in str(info.value)


def test_invalid_inputs_choices_and_names():
    fgm = assemble_fgm(make())
    with pytest.raises(InputError, match="valid choice"):
        canonical_form(fgm, inputs=("q", "sigma_r"))
    cf = canonical_form(fgm)
    with pytest.raises(InputError, match="dw, dsigma_r"):
        cf.response(dq=np.zeros(8))
    with pytest.raises(ShapeError, match="w: expected 3 entries"):
        cf.response(dw=[1.0, 2.0])
    with pytest.raises(InputError, match="grasp stiffness"):
        _ = cf.grasp_stiffness
    with pytest.raises(InputError, match="unknown variable"):
        decompose(fgm).space.subspace("mine", zero=("x",))
    with pytest.raises(InputError, match="rtol"):
        decompose(fgm, rtol=2.0)
    with pytest.raises(InputError, match="no subspace 'squeeze'"):
        decompose(fgm)["squeeze"]
    with pytest.raises(InputError, match="unknown block"):
        BlockLayout(("a",), (1,)).slice("b")


def test_empty_subspace_is_a_result():
    dec = decompose(assemble_fgm(make()))
    sub = dec["spurious_squeeze"]
    assert sub.dim == 0 and sub.basis.shape == (54, 0)
    assert all(b.shape[1] == 0 for b in sub.blocks().values())


@pytest.mark.parametrize("seed", range(20))
def test_structured_definiteness_checks_see_the_whole_spectrum(seed):
    """The definiteness check reads diagonal and block-diagonal stiffnesses by their blocks: the
    extreme eigenvalues equal those of the whole matrix, and a bad block is refused as a bad
    whole matrix is."""
    from graspkit.model.stiffness import _extreme_eigenvalues, as_stiffness, block_diagonal

    rng = np.random.default_rng(seed)
    sizes = [int(s) for s in rng.choice([1, 3, 4, 6], size=int(rng.integers(1, 6)))]
    blocks = []
    for s in sizes:
        A = rng.normal(size=(s, s))
        blocks.append(A @ A.T + rng.uniform(-0.5, 1.0) * np.eye(s))  # sometimes indefinite
    for M in (block_diagonal(blocks), np.diag(rng.uniform(-0.2, 1.0, size=sum(sizes)))):
        eig = np.linalg.eigvalsh(M)
        low, high = _extreme_eigenvalues(M, sizes)
        np.testing.assert_allclose([low, high], [eig[0], eig[-1]], rtol=1e-12, atol=1e-12 * abs(eig).max())
        if eig[0] > 1e-9 * eig[-1]:
            np.testing.assert_array_equal(as_stiffness(M, name="Kc", block_sizes=sizes), M)
        elif eig[0] < -1e-9 * eig[-1]:
            with pytest.raises(StiffnessError, match="Kc is negative"):
                as_stiffness(M, name="Kc", block_sizes=sizes)
