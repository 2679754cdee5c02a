"""SynGrasp interop: a .mat with SynGrasp's names reads as the same model, and the response to a
synergy input equals SynGrasp's SGquasistatic, written out here from its published formulas:

    P_q = (I - K_s G^T (G K_s G^T)^-1 G) K_s J,   V_q = (G K_s G^T)^-1 G K_s J
    U_q = J^T P_q + K_jq + K_ju V_q,   X = (U_q + K_q)^-1 K_q
    Z = S^T U_q X S + K_sz,            Y = (Z + K_z)^-1 K_z
    du = V_q X S Y dz_r,  dlambda = P_q X S Y dz_r,  dtau = U_q X S Y dz_r,  dq = X S Y dz_r,
    dz = Y dz_r,  (synergy force) = Z Y dz_r
"""

import json

import numpy as np
import pytest
import scipy.io
from randomhands import spd
from spatial import random_spatial_hand

from graspkit.cli import main


def sg_quasistatic(G, J, S, Ks, Kq, Kz, Kjq, Kju, Ksz, dzr):
    inv = np.linalg.inv
    GKG = G @ Ks @ G.T
    Pq = (np.eye(Ks.shape[0]) - Ks @ G.T @ inv(GKG) @ G) @ Ks @ J
    Vq = inv(GKG) @ G @ Ks @ J
    Uq = J.T @ Pq + Kjq + Kju @ Vq
    X = inv(Uq + Kq) @ Kq
    Z = S.T @ Uq @ X @ S + Ksz
    Y = inv(Z + Kz) @ Kz
    return {"u": Vq @ X @ S @ Y @ dzr, "fc": Pq @ X @ S @ Y @ dzr, "tau": Uq @ X @ S @ Y @ dzr,
            "q": X @ S @ Y @ dzr, "sigma": Y @ dzr, "eta": Z @ Y @ dzr}


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("geometric", [False, True], ids=["plain", "geometric-terms"])
def test_response_equals_sgquasistatic(tmp_path, capsys, seed, geometric):
    rng = np.random.default_rng(seed)
    hand = random_spatial_hand(rng, fingers=3, joints=3, sizes=(3,))  # SynGrasp's hard-finger contacts
    t = hand.terms()
    nq, nz, nl = t["J"].shape[1], 2, t["J"].shape[0]
    mats = {"G": t["G"], "J": t["J"], "S": rng.normal(size=(nq, nz)), "Ks": spd(rng, nl, 100.0),
            "Kq": spd(rng, nq, 5.0), "Kz": spd(rng, nz, 2.0)}
    if geometric:  # SynGrasp's geometric terms, mapped to Qj, Uj, Sigma
        mats.update(Kjq=0.1 * rng.normal(size=(nq, nq)), Kju=0.1 * rng.normal(size=(nq, 6)),
                    Ksz=0.1 * rng.normal(size=(nz, nz)))
    path = tmp_path / "grasp.mat"
    scipy.io.savemat(path, mats)
    dzr = rng.normal(size=nz)
    assert main(["analyze", str(path), "--names", "syngrasp", "--json", "--dsigma-r", ",".join(repr(float(x)) for x in dzr)]) == 0
    doc = json.loads(capsys.readouterr().out)
    zeros = {"Kjq": np.zeros((nq, nq)), "Kju": np.zeros((nq, 6)), "Ksz": np.zeros((nz, nz))}
    expected = sg_quasistatic(**{**zeros, **mats}, dzr=dzr)
    for key, value in expected.items():
        np.testing.assert_allclose(doc["response"][key], value, rtol=1e-9, atol=1e-12, err_msg=key)


def test_syngrasp_names_are_checked(tmp_path, capsys):
    path = tmp_path / "partial.mat"
    scipy.io.savemat(path, {"G": np.ones((6, 3)), "J": np.ones((3, 2)), "Kc": 1.0})  # Kc: object.Kc saved flat
    assert main(["analyze", str(path), "--names", "syngrasp"]) == 2
    err = capsys.readouterr().err
    assert "missing array(s) Kq, Kz" in err and "syngrasp names" in err and "Ks or Kc" in err
    scipy.io.savemat(path, {"G": np.ones((6, 3)), "J": np.ones((3, 2))})
    assert main(["analyze", str(path), "--names", "syngrasp"]) == 2
    assert "missing array(s) Ks or Kc, Kq, Kz" in capsys.readouterr().err
    scipy.io.savemat(path, {"G": np.ones((6, 3)), "J": np.ones((3, 2)), "Kc": 1.0, "Ks": 2.0, "Kq": 1.0, "Kz": 1.0})
    assert main(["analyze", str(path), "--names", "syngrasp"]) == 2
    assert "both give Kc; keep one" in capsys.readouterr().err


def _struct_case(tmp_path, rng):
    hand = random_spatial_hand(rng, fingers=3, joints=3, sizes=(3,))
    t = hand.terms()
    nq, nl = t["J"].shape[1], t["J"].shape[0]
    mats = {"G": t["G"], "J": t["J"], "S": rng.normal(size=(nq, 2)), "Ks": spd(rng, nl, 100.0),
            "Kq": spd(rng, nq, 5.0), "Kz": spd(rng, 2, 2.0)}
    flat = tmp_path / "flat.mat"
    scipy.io.savemat(flat, mats)
    structs = tmp_path / "structs.mat"  # what `save grasp.mat hand object` writes, other fields included
    scipy.io.savemat(structs, {"hand": {"J": mats["J"], "S": mats["S"], "Kq": mats["Kq"], "Kz": mats["Kz"],
                                        "type": "Paradigmatic", "F": np.arange(3.0)},
                               "object": {"G": mats["G"], "Kc": mats["Ks"], "type": "sph", "normals": np.eye(3)}})
    return flat, structs


def test_syngrasp_structs_read_as_their_flat_arrays(tmp_path, capsys):
    flat, structs = _struct_case(tmp_path, np.random.default_rng(7))
    docs = []
    for path in (flat, structs):
        assert main(["analyze", str(path), "--names", "syngrasp", "--json", "--dsigma-r", "1,0.5"]) == 0
        docs.append(json.loads(capsys.readouterr().out))
    for key in ("fc", "u", "q", "sigma"):
        np.testing.assert_allclose(docs[0]["response"][key], docs[1]["response"][key], rtol=1e-12, atol=1e-15)
    nc = len(docs[1]["response"]["fc"]) // 3
    assert docs[1]["contact_sizes"] == [3] * nc and docs[0]["quality"] == docs[1]["quality"]


@pytest.mark.parametrize(("content", "message"), [
    ({"hand": {"J": "not numbers"}}, "hand.J is not a numeric array"),
    ({"object": {"G": np.ones((6, 3)), "Kc": 1.0}, "G": np.ones((6, 3))}, "object.G and G both give G"),
    ({"hand": {"J": np.ones((3, 2))}, "notes": np.array(["text"], dtype=object)}, "'notes' is not a numeric array"),
])
def test_bad_syngrasp_structs_are_refused(tmp_path, capsys, content, message):
    path = tmp_path / "bad.mat"
    scipy.io.savemat(path, content)
    assert main(["analyze", str(path), "--names", "syngrasp"]) == 2
    assert message in capsys.readouterr().err
