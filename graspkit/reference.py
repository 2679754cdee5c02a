"""The paper's Sec. 7 numbers side by side with graspkit's, for the bundled seed model.

:func:`compare_seed` analyzes ``models/seed_power_grasp.toml`` and
``models/seed_power_grasp_synergy.toml`` through the whole MuJoCo pipeline and returns one
:class:`Check` per number the paper prints (shared/reference/seed_power_grasp.json holds them).
``scripts/reproduce_seed.py`` prints them; the tests assert every one.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .analysis import analyze
from .scene.grasp import load_grasp

__all__ = ["Check", "compare_seed"]


@dataclass(frozen=True)
class Check:
    what: str
    paper: object
    graspkit: object
    ok: bool


def _close(a, b, atol) -> bool:
    return bool(np.allclose(np.asarray(a, float), np.asarray(b, float), atol=atol, rtol=0))


def compare_seed(models: Path, reference: Path) -> list[Check]:
    """Every Sec. 7 number of ``reference`` (JSON) against the analysis of the specs in ``models``."""
    ref = json.loads(Path(reference).read_text())
    checks: list[Check] = []
    full = analyze(load_grasp(models / "seed_power_grasp.toml").model)
    exp = ref["cases"]["fully_actuated"]["expected"]
    dec = full.decomposition
    checks += [
        Check("FGM shape (fully actuated)", exp["fgm_shape"], list(full.fgm.shape), list(full.fgm.shape) == exp["fgm_shape"]),
        Check("FGM rank", exp["fgm_rank"], dec.rank, dec.rank == exp["fgm_rank"]),
        Check("solution space dim", exp["solution_space_dim"], dec.solution_space_dim,
              dec.solution_space_dim == exp["solution_space_dim"]),
        Check("pure squeeze dim", exp["pure_squeeze_dim"], dec["pure_squeeze"].dim,
              dec["pure_squeeze"].dim == exp["pure_squeeze_dim"]),
        Check("kinematic grasp dim", exp["kinematic_grasp_dim"], dec["kinematic_grasp"].dim,
              dec["kinematic_grasp"].dim == exp["kinematic_grasp_dim"]),
    ]
    sub = dec["kinematic_grasp"]
    for case in exp["kinematic_grasp_displacements"]:
        coeffs = np.linalg.lstsq(sub.blocks()["u"], np.asarray(case["du"], float), rcond=None)[0]
        v = sub.layout.split(sub.basis @ coeffs)
        eq = case["eq"].split()[0]
        for name in ("dq", "dtau"):
            got = (np.round(v[name[1:]], 10) + 0.0).tolist()
            checks.append(Check(f"eq. {eq} {name} (du = {case['du']})", case[name], got, _close(got, case[name], 1e-9)))
        checks.append(Check(f"eq. {eq} dfc = 0", 0, float(np.max(np.abs(v["fc"]))), float(np.max(np.abs(v["fc"]))) < 1e-9))
    syn = load_grasp(models / "seed_power_grasp_synergy.toml")
    exp = ref["cases"]["one_synergy"]["expected"]
    res = analyze(syn.model, values={"dw": exp["input"]["dw"], "dsigma_r": exp["input"]["dsigma_r"]})
    checks += [
        Check("FGM shape (one synergy)", exp["fgm_shape"], list(res.fgm.shape), list(res.fgm.shape) == exp["fgm_shape"]),
        Check("solution space dim (one synergy)", exp["solution_space_dim"], res.decomposition.solution_space_dim,
              res.decomposition.solution_space_dim == exp["solution_space_dim"]),
        Check("pure squeeze dim (one synergy)", exp["pure_squeeze_dim"], res.decomposition["pure_squeeze"].dim,
              res.decomposition["pure_squeeze"].dim == exp["pure_squeeze_dim"]),
    ]
    dfc = (np.round(res.response["fc"], 4) + 0.0).tolist()
    du = (np.round(res.response["u"], 10) + 0.0).tolist()
    checks.append(Check("eq. 32 dfc (dsigma_r = 1)", exp["dfc"], dfc, _close(res.response["fc"], exp["dfc"], 5e-5)))
    checks.append(Check("eq. 33 du (dsigma_r = 1)", exp["du"], du, _close(res.response["u"], exp["du"], 1e-9)))
    return checks
