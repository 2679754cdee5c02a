"""Presenting a subspace basis never costs its span or its conditioning.

On the paper's hand with its geometry a hair (1e-7 .. 1e-9) off its symmetry, some contact-force
components are genuinely tiny instead of zero; an echelon form that took such an entry for a
pivot scaled vectors by ~1e9 (normalized condition number ~1e16, span off by 1e-7). Here every
task's presented basis is checked against this test's own SVD subspaces."""

from pathlib import Path

import numpy as np
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from test_properties import svd_zero_space

from graspkit import TASKS, GraspModel, assemble_fgm, canonical_form, decompose, load_grasp
from graspkit.algebra.presentation import PRESENT_MAX_CONDITION

MODELS = Path(__file__).resolve().parents[1] / "models"
_MODELS: dict = {}


def _model(name):
    if name not in _MODELS:
        _MODELS[name] = load_grasp(MODELS / name, progress=lambda s: None).model
    return _MODELS[name]


def _normalized_condition(B):
    s = np.linalg.svd(B / np.linalg.norm(B, axis=0), compute_uv=False)
    return s[0] / s[-1]


def _distance(A, B):
    """The largest principal angle's sine between span(A) and span(B) (equal dimensions)."""
    QA, QB = scipy.linalg.orth(A), scipy.linalg.orth(B)
    return float(np.linalg.norm(QA @ QA.T - QB @ QB.T, 2))


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31), st.sampled_from([1e-7, 1e-8, 1e-9]),
       st.sampled_from(["seed_power_grasp.toml", "seed_compliant_joints.toml"]), st.booleans())
def test_a_nearly_symmetric_grasp_keeps_span_and_conditioning(seed, eps, name, from_canonical):
    base = _model(name)
    rng = np.random.default_rng(seed)
    p = base.parameters()
    for k in ("G", "J", "Qj", "Uj", "Ug"):
        a = np.asarray(p[k])
        p[k] = a + eps * np.abs(a).max() * rng.normal(size=a.shape)
    fgm = assemble_fgm(GraspModel(**p, contact_sizes=base.contact_sizes, actuation=base.actuation))
    dec = decompose(fgm, canonical=canonical_form(fgm) if from_canonical else None)
    for task_name, task in TASKS.items():
        sub = dec[task_name]
        if not sub.dim:
            continue
        assert sub.condition <= PRESENT_MAX_CONDITION
        assert np.isclose(_normalized_condition(sub.basis), sub.condition, rtol=1e-6)
        zero_space = svd_zero_space(fgm, task.zero)
        if not task.nonzero:  # a unique subspace: its span is the SVD's
            assert sub.dim == zero_space.shape[1]
            assert _distance(sub.basis, zero_space) < 1e-10, task_name
        else:  # a complement inside {Z = 0} (its dimension, decided at the rank tolerance, is
            # ambiguous this close to symmetry; test_properties checks it on generic hands)
            inside = zero_space @ np.linalg.lstsq(zero_space, sub.basis, rcond=None)[0]
            assert np.linalg.norm(inside - sub.basis) <= 1e-10 * np.linalg.norm(sub.basis), task_name


def test_the_papers_example_keeps_its_echelon_form():
    """Exact symmetry: the readable form (eq. 28's du_x = 1 vector first) is kept."""
    dec = decompose(assemble_fgm(_model("seed_power_grasp.toml")))
    kin = dec["kinematic_grasp"]
    assert kin.form == "echelon" and kin.condition < 100
    assert np.allclose(kin.vector(0)["u"], [1, 0, 0])
