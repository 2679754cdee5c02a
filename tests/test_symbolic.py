"""Symbolic GEROME-B: every W and R block, evaluated for random hands' matrices, equals the
numeric canonical form; the pivots follow Definition 1; the CLI prints text, LaTeX and JSON.
The evaluation of the expressions is written here (a small recursive interpreter of sympy's
matrix expressions), independent of graspkit.algebra.symbolic.evaluate."""

import json

import numpy as np
import pytest
import sympy as sp
from randomhands import CHAINS, random_chain_model, random_model

from graspkit import NoPivotError, assemble_fgm, canonical_form
from graspkit.algebra.symbolic import evaluate, symbolic_gerome_b
from graspkit.cli import main
from graspkit.model.actuation import PARAMETERS


def interpret(e, values, sizes):
    if isinstance(e, sp.MatrixSymbol):
        return values[e.name]
    if isinstance(e, sp.Identity):
        return np.eye(sizes[str(e.shape[0])])
    if isinstance(e, sp.ZeroMatrix):
        return np.zeros((sizes[str(e.shape[0])], sizes[str(e.shape[1])]))
    if isinstance(e, sp.Transpose):
        return interpret(e.arg, values, sizes).T
    if isinstance(e, (sp.Inverse, sp.MatPow)):
        base = e.arg if isinstance(e, sp.Inverse) else e.base
        power = -1 if isinstance(e, sp.Inverse) else int(e.exp)
        return np.linalg.matrix_power(interpret(base, values, sizes), power)
    if isinstance(e, sp.MatMul):
        scalar, mats = e.as_coeff_matrices()
        out = interpret(mats[0], values, sizes)
        for a in mats[1:]:
            out = out @ interpret(a, values, sizes)
        return float(scalar) * out
    if isinstance(e, sp.MatAdd):
        return sum(interpret(a, values, sizes) for a in e.args)
    raise TypeError(type(e))


@pytest.fixture(scope="module")
def symbolic():
    return {inputs: symbolic_gerome_b(inputs=inputs) for inputs in (("w", "sigma_r"), ("u", "eta"))}


@pytest.mark.parametrize("inputs", [("w", "sigma_r"), ("u", "eta")])
@pytest.mark.parametrize("seed", range(4))
def test_every_block_equals_the_numeric_canonical_form(symbolic, seed, inputs):
    model = random_model(seed, spatial=bool(seed % 2), fingers=2 + seed % 2, joints=3,
                         synergies=None if seed == 0 else 2)
    cf = canonical_form(assemble_fgm(model), inputs=inputs)
    values = {"G": model.G, "J": model.J, "K_c": model.Kc, "Q_j": model.Qj, "U_j": model.Uj, "U_g": model.Ug,
              "K_q": model.Kq, "S": model.S, "Sigma": model.Sigma, "K_sigma": model.Ks}
    sz = model.sizes
    sizes = {"c": sz["fc"], "n_q": sz["q"], "n_sigma": sz["sigma"], "n_w": sz["w"]}
    sc = symbolic[inputs]
    for name, table, numeric in (("W", sc.W, cf.W), ("R", sc.R, cf.R)):
        for x, expr in table.items():
            scale = max(1.0, np.max(np.abs(numeric[x])))
            np.testing.assert_allclose(interpret(expr, values, sizes), numeric[x], atol=1e-8 * scale, err_msg=f"{name}_{x}")
            np.testing.assert_allclose(evaluate(expr, values), numeric[x], atol=1e-8 * scale, err_msg=f"{name}_{x}")


def test_pivots_follow_definition_1(symbolic):
    assert symbolic[("w", "sigma_r")].pivots == (
        ("contact_law", "fc"), ("hand_equilibrium", "tau"), ("synergy_equilibrium", "eta"),
        ("object_equilibrium", "u"), ("joint_elasticity", "q"), ("synergy_elasticity", "sigma"))
    # a block row whose only block is not square has no pivot: a named error
    from graspkit.algebra.gerome import eliminate
    from graspkit.algebra.symbolic import SymbolicBlocks

    n = sp.Symbol("n", integer=True, positive=True)
    table = {("rod", "x"): sp.MatrixSymbol("A", n, n + 1), ("rod", "input"): sp.MatrixSymbol("B", n, 1)}
    with pytest.raises(NoPivotError, match="Definition 1.*equations rod"):
        eliminate(table, ["rod"], ["x", "input"], ["x"], (), SymbolicBlocks)


def test_grasp_compliance_without_hand_is_the_object_stiffness_inverse(symbolic):
    # the leading term of C_g = -W_u: -(U_g - G K_c G^T)^-1 when the hand does not move
    text = sp.sstr(symbolic[("w", "sigma_r")].grasp_compliance)
    assert text.startswith("-(-G*K_c*G.T + U_g)**(-1)")


def test_symbolic_cli(capsys):
    assert main(["symbolic", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["W"]) == set(doc["R"]) == {"fc", "tau", "eta", "u", "q", "sigma"}
    assert "K_sigma" in doc["R"]["fc"] and "G" in doc["W"]["u"]
    assert main(["symbolic", "--latex"]) == 0
    assert "\\left(" in capsys.readouterr().out
    assert main(["symbolic", "--expand"]) == 0
    out = capsys.readouterr().out
    assert "R_fc =" in out and "C_g = -W_u =" in out


@pytest.mark.parametrize("seed", range(4))
def test_the_readme_forms_of_rf_and_cg(seed):
    """The compact forms of R_f and C_g that docs/guides/symbolic.md documents (named sub-expressions of
    what symbolic GEROME-B prints) equal the numeric canonical form."""
    m = random_model(seed, spatial=bool(seed % 2), fingers=3, joints=3, synergies=2)
    cf = canonical_form(assemble_fgm(m))
    G, J, Kc, Kq, Ks, S = m.G, m.J, m.Kc, m.Kq, m.Ks, m.S
    inv = np.linalg.inv
    Ko = G @ Kc @ G.T - m.Ug
    V = inv(Ko) @ G @ Kc @ J
    P = Kc @ (J - G.T @ V)
    U = m.Qj + J.T @ Kc @ J - (J.T @ Kc @ G.T - m.Uj) @ V
    X = inv(U + Kq) @ Kq
    Rf = -P @ X @ S @ inv(S.T @ U @ X @ S + m.Sigma + Ks) @ Ks
    np.testing.assert_allclose(Rf, cf.controllable_internal_forces, atol=1e-8 * max(1, np.abs(Rf).max()))
    Ka = inv(np.eye(len(Kq)) + Kq @ S @ inv(Ks + m.Sigma) @ S.T) @ Kq
    H = Ka + J.T @ Kc @ J + m.Qj
    Kg = Ko - G @ Kc @ J @ inv(H) @ (J.T @ Kc @ G.T - m.Uj)
    np.testing.assert_allclose(inv(Kg), cf.grasp_compliance, atol=1e-8 * max(1, np.abs(inv(Kg)).max()))


@pytest.mark.parametrize("parts", CHAINS, ids=["-".join(p) for p in CHAINS])
@pytest.mark.parametrize("force_input", [False, True])
def test_every_chain_symbolic_equals_numeric(parts, force_input):
    """Symbolic GEROME-B on every actuation chain, both second inputs: each block, evaluated
    here, equals the numeric canonical form of a random hand with that chain."""
    model = random_chain_model(3, parts, fingers=2, joints=3, synergies=2)
    act = model.actuation
    inputs = ("w", act.force if force_input else act.reference)
    sc = symbolic_gerome_b(inputs=inputs, actuation_parts=parts)
    assert sc.actuation == act.parts
    cf = canonical_form(assemble_fgm(model), inputs=inputs)
    symbol = {name: s for name, (s, _, _) in PARAMETERS.items()}
    values = {symbol[n]: np.asarray(v) for n, v in model.parameters().items()}
    size_of = model.size_of
    sizes = {"c": size_of["fc"], "n_q": size_of["q"], "n_sigma": size_of["sigma"], "n_w": size_of["w"]}
    for name, table, numeric in (("W", sc.W, cf.W), ("R", sc.R, cf.R)):
        assert set(table) == set(numeric)
        for x, expr in table.items():
            scale = max(1.0, np.max(np.abs(numeric[x])))
            np.testing.assert_allclose(interpret(expr, values, sizes), numeric[x], atol=1e-8 * scale,
                                       err_msg=f"{parts} {name}_{x}")


def test_symbolic_cli_for_a_chain(capsys):
    assert main(["symbolic", "--actuation", "compliant_joints,adaptive_synergy", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["R"]) == {"fc", "tau", "eta", "u", "q", "q_r"}
    assert "R.T*K_t" in doc["R"]["fc"] and "K_e" in doc["R"]["fc"]
    assert main(["symbolic", "--actuation", "hard_synergy"]) == 0
    out = capsys.readouterr().out
    assert "hard_synergy, inputs dw, dsigma" in out and "C_g = -W_u = K_o**(-1)" in out  # a rigid hand: C_g = K_o^-1
    assert main(["symbolic", "--actuation", "compliant_synergy"]) == 2
    assert "compliant_synergy must follow hard_synergy" in capsys.readouterr().err


@pytest.mark.parametrize("seed", range(3))
def test_the_readme_form_of_the_adaptive_rf(seed):
    m = random_chain_model(seed, ("adaptive_synergy",), spatial=bool(seed % 2), synergies=2)
    cf = canonical_form(assemble_fgm(m))
    inv = np.linalg.inv
    Ko = m.G @ m.Kc @ m.G.T - m.Ug
    V = inv(Ko) @ m.G @ m.Kc @ m.J
    P = m.Kc @ (m.J - m.G.T @ V)
    U = m.Qj + m.J.T @ m.Kc @ m.J - (m.J.T @ m.Kc @ m.G.T - m.Uj) @ V
    Rf = -P @ inv(U + m.Ke + m.R.T @ m.Kt @ m.R) @ m.R.T @ m.Kt
    np.testing.assert_allclose(Rf, cf.controllable_internal_forces, atol=1e-8 * max(1, np.abs(Rf).max()))


@pytest.mark.parametrize("seed", range(3))
def test_the_shared_form_equals_the_numeric_canonical_form(symbolic, seed):
    """The blocks in terms of their named common sub-expressions (what `graspkit symbolic`
    prints), evaluated definition by definition with this test's own interpreter."""
    model = random_model(seed, spatial=bool(seed % 2), fingers=3, joints=3, synergies=2)
    cf = canonical_form(assemble_fgm(model))
    values = {"G": model.G, "J": model.J, "K_c": model.Kc, "Q_j": model.Qj, "U_j": model.Uj, "U_g": model.Ug,
              "K_q": model.Kq, "S": model.S, "Sigma": model.Sigma, "K_sigma": model.Ks}
    sz = model.sizes
    sizes = {"c": sz["fc"], "n_q": sz["q"], "n_sigma": sz["sigma"], "n_w": sz["w"]}
    defs, W, R = symbolic[("w", "sigma_r")].shared_expressions()
    names = [str(name) for name, _ in defs]
    assert names[:4] == ["K_o", "V", "P", "U"] and all(n.startswith("X") for n in names[4:])
    for name, expr in defs:  # each definition uses only the ones before it
        values[str(name)] = interpret(expr, values, sizes)
    for table, numeric in ((W, cf.W), (R, cf.R)):
        for x, expr in table.items():
            scale = max(1.0, np.max(np.abs(numeric[x])))
            np.testing.assert_allclose(interpret(expr, values, sizes), numeric[x], atol=1e-8 * scale, err_msg=x)


def test_symbolic_cli_prints_the_shared_form_and_progress(capsys):
    assert main(["symbolic"]) == 0
    captured = capsys.readouterr()
    body = captured.out.splitlines()[1:]
    assert "X1 = " in captured.out and "R_fc = " in captured.out and max(len(line) for line in body) < 120
    # docs/guides/symbolic.md's notation: K_o, V, P, U, and R_f = -P (U + K_q)^-1 K_q S [S^T U (U + K_q)^-1 K_q S + ...]^-1 K_sigma
    assert "  K_o = G*K_c*G.T - U_g" in body and "  V = K_o**(-1)*G*K_c*J" in body and "  P = K_c*(J - G.T*V)" in body
    rf = next(line for line in body if line.startswith("R_fc = "))
    x = rf.split("*K_q*S*")[1].split("*")[0]
    assert rf == f"R_fc = -P*(K_q + U)**(-1)*K_q*S*{x}*K_sigma"
    assert f"  {x} = (K_sigma + Sigma + S.T*U*(K_q + U)**(-1)*K_q*S)**(-1)" in body
    assert "symbolic GEROME-B: pivot 6/6" in captured.err
    assert main(["symbolic", "--expand"]) == 0
    expanded = capsys.readouterr().out
    assert "X1" not in expanded and "W_u = " in expanded
