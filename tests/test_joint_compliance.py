"""The joint compliance a chain implies (graspkit.algebra.joint_compliance), against the series-spring
formulas written out here, and the mismatch measure against closed-form cases."""

from __future__ import annotations

import numpy as np
import pytest
from randomhands import CHAINS, random_chain_model

from graspkit import assemble_fgm
from graspkit.algebra.joint_compliance import compliance_mismatch, joint_compliance


def written_out(m) -> np.ndarray:
    """dq = -C dtau with the reference held: compliances in series add (Sigma with K_sigma)."""
    parts, nq = m.actuation.parts, m.J.shape[1]
    C = np.linalg.inv(m.Kq) if parts[0] == "compliant_joints" else np.zeros((nq, nq))
    if "compliant_synergy" in parts:
        C = C + m.S @ np.linalg.inv(m.Ks + m.Sigma) @ m.S.T
    if "adaptive_synergy" in parts:
        C = C + np.linalg.inv(m.Ke + m.R.T @ m.Kt @ m.R)
    return C


@pytest.mark.parametrize("parts", CHAINS, ids=["-".join(p) for p in CHAINS])
def test_every_chains_joint_compliance_is_the_series_formula(parts):
    for seed in range(3):
        model = random_chain_model(seed + 30, parts, spatial=bool(seed % 2), synergies=2)
        if "adaptive_synergy" in parts:  # return springs everywhere: K_e + R^T K_t R invertible
            fields = {n: getattr(model, n) for n in model.actuation.parameters}
            fields.update(G=model.G, J=model.J, Kc=model.Kc, contact_sizes=model.contact_sizes, actuation=model.actuation)
            fields["Ke"] = np.random.default_rng(seed).uniform(1, 5, size=model.J.shape[1])
            model = type(model)(**fields)
        expected = written_out(model)
        C = joint_compliance(assemble_fgm(model))
        np.testing.assert_allclose(C, expected, atol=1e-10 * max(1.0, np.abs(expected).max()))


def test_mismatch_is_the_largest_relative_stiffness_difference():
    K = np.diag([2.0, 5.0, 1.0])
    assert compliance_mismatch(np.linalg.inv(K), K)[0] < 1e-14
    off, direction = compliance_mismatch(np.diag([0.5, 0.2, 0.8]), K)  # the third joint 20% softer
    assert off == pytest.approx(0.2, abs=1e-14)
    assert np.argmax(np.abs(direction)) == 2
    rigid, _ = compliance_mismatch(np.diag([0.5, 0.2, 0.0]), K)  # the model rigid where K is not
    assert rigid == pytest.approx(1.0)
    Q = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))[0]  # the same in any joint coordinates
    assert compliance_mismatch(Q @ np.diag([0.5, 0.2, 0.8]) @ Q.T, Q @ K @ Q.T)[0] == pytest.approx(0.2, abs=1e-12)
