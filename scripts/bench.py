#!/usr/bin/env python3
"""Speed of graspkit's analysis against a floor measured in the same run.

    python scripts/bench.py [--json] [--repeat N]

For each bundled grasp (the paper's example, the tripod hand and, when gymnasium-robotics is
installed, the Shadow hand):

- floor_s: what the central-difference extraction needs from MuJoCo, timed bare: the position
  passes (mj_integratePos, mj_kinematics, mj_comPos) and the mj_jac calls at every contact's two
  material points, for the reference and +-h on every hand and object dof (twice, with step
  halving), plus one LU factorization of Phi_d;
- graspkit_s: graspkit's full analysis: extraction with the derivative terms, the FGM, its
  canonical form and the solution-space decomposition (scene loading and settling excluded);
- ratio = graspkit_s / floor_s. Times are the minimum over ``--repeat`` runs;
- batch: ``graspkit batch`` throughput on ``--batch`` small perturbations of the reference
  (contacts re-detected for each) per engine (local, and ray when installed, on one local
  cluster of 2 CPUs) with 1 and 2 workers: grasps/s per core, the engine's round trip per chunk,
  the median chunk; grasps_per_s is the local engine's per core with 2 workers;
- threads: the BLAS libraries and their thread counts outside graspkit's calls (graspkit runs its
  small dense algebra on one BLAS thread, graspkit._threads; floor and analysis are timed so);
- replay_springs_s, replay_statics_s: one validation replay of the first reference-input
  direction at amplitude 1e-2, by spring-mode simulation (settled to its tolerance) and by
  Newton on the equilibrium manifold (to a relative residual of 1e-12), set-up excluded;
- contacts: contacts mode on the rolling seed grasps (MuJoCo's own contacts): per replay of every
  unit input at amplitude 1e-3 (settled to 1e-6 of the response, the baseline run excluded), its
  steps, and the whole default validation (every unit input at three amplitudes, with baseline).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import scipy.linalg

from graspkit import assemble_fgm, canonical_form, decompose
from graspkit._threads import blas_threads, one_blas_thread
from graspkit.algebra.canonical import split_columns
from graspkit.batch import run_batch
from graspkit.model.grasp_model import GraspModel
from graspkit.scene.extraction import Kinematics, extract
from graspkit.scene.grasp import load_grasp
from graspkit.sim.contacts import ContactReplay
from graspkit.sim.manifold import Manifold, solve_equilibrium
from graspkit.sim.springs import SpringReplay
from graspkit.sim.validation import unit_cases, validate

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "seed_power_grasp_synergy": ROOT / "models" / "seed_power_grasp_synergy.toml",
    "tripod_hand": ROOT / "models" / "tripod_hand.toml",
    "shadow_hand_grasp": ROOT / "models" / "shadow_hand_grasp.toml",
}
CONTACTS = {
    "seed_power_grasp_synergy_rolling": ROOT / "models" / "seed_power_grasp_synergy_rolling.toml",
    "seed_power_grasp_rolling": ROOT / "models" / "seed_power_grasp_rolling.toml",
}


def best(fn, repeat: int) -> float:
    times = []
    with one_blas_thread():
        for _ in range(repeat):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
    return min(times)


def floor(grasp, repeat: int) -> float:
    scene = grasp.scene
    m = scene.model
    d = mujoco.MjData(m)
    contacts = grasp.material
    dofs = np.concatenate([scene.hand_dofs, scene.object_dofs])
    halving = 2 if grasp.spec.extraction.error_estimate else 1
    jacp, jacr, qvel = np.zeros((3, m.nv)), np.zeros((3, m.nv)), np.zeros(m.nv)
    points = [np.zeros(3) for _ in contacts]
    fgm = assemble_fgm(grasp.model)
    dependent, _ = split_columns(fgm, ("w", "sigma_r"))
    phi_d = fgm.columns(dependent.names)

    def run():
        for _ in range(1 + 2 * dofs.size * halving):
            d.qpos[:] = scene.qpos_ref
            mujoco.mj_integratePos(m, d.qpos, qvel, 1.0)
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            for c, p in zip(contacts, points):
                mujoco.mj_jac(m, d, jacp, jacr, p, c.hand_body)
                mujoco.mj_jac(m, d, jacp, jacr, p, c.object_body)
        scipy.linalg.lu_factor(phi_d)

    return best(run, repeat)


def analysis(grasp, repeat: int) -> float:
    scene, spec, gm = grasp.scene, grasp.spec, grasp.model
    kin = Kinematics(scene.model, scene.qpos_ref, scene.hand_dofs, scene.object_dofs)

    def run():
        ex = extract(kin, list(grasp.material), grasp.fc, step=spec.extraction.step,
                     error_estimate=spec.extraction.error_estimate, point=spec.conventions.jacobian,
                     wrench=spec.conventions.wrench)
        params = {k: v for k, v in gm.parameters().items() if k not in ("G", "J", "Qj", "Uj", "Ug")}
        model = GraspModel(G=ex.G, J=ex.J, Qj=ex.Qj, Uj=ex.Uj, Ug=ex.Ug, **params, contact_sizes=gm.contact_sizes,
                           actuation=gm.actuation)
        fgm = assemble_fgm(model)
        decompose(fgm, canonical=canonical_form(fgm))

    return best(run, repeat)


def replays(grasp, repeat: int) -> tuple[float, float]:
    """(spring-mode replay, statics replay) of the first unit case at amplitude 1e-2 [s]."""
    _, dw, dref = unit_cases(grasp)[0]
    springs, manifold = SpringReplay(grasp), Manifold(grasp)
    t_springs = best(lambda: springs.run(dw=1e-2 * dw, dref=1e-2 * dref), min(repeat, 3))
    t_statics = best(lambda: solve_equilibrium(manifold, w=1e-2 * dw, reference=1e-2 * dref), repeat)
    return t_springs, t_statics


def contacts_mode(spec) -> dict:
    """Contacts-mode replays of a rolling grasp (see the module doc)."""
    grasp = load_grasp(spec, progress=lambda s: None)
    replay = ContactReplay(grasp)
    replay.run()  # the baseline, once per replay object
    times, steps = [], []
    for _, dw, dref in unit_cases(grasp):
        start = time.perf_counter()
        out = replay.run(dw=1e-3 * dw, dref=1e-3 * dref)
        times.append(time.perf_counter() - start)
        steps.append(out.settle.steps)
    start = time.perf_counter()
    v = validate(grasp, mode="contacts")
    whole = time.perf_counter() - start
    return {"replay_s": float(np.median(times)), "replay_steps": int(np.median(steps)), "validation_s": whole,
            "agrees": not v.disagreements() and v.all_settled, "time_step_s": replay.timestep}


def batches(spec, qpos, engines) -> dict:
    """grasps/s per core of ``graspkit batch`` for each engine with 1 and 2 workers, and each
    engine's round trip per chunk (engine start-up excluded; the workers' first rows, which
    compile the analysis model, included)."""
    out = {}
    for engine in engines:
        out[engine] = {}
        for workers in (1, 2):
            r = run_batch(spec, qpos, engine=engine, workers=workers)
            out[engine][str(workers)] = {"grasps_per_s_per_core": r.rate / workers, "overhead_per_chunk_s": r.overhead,
                                         "chunk_rows": float(np.median(r.chunk_rows)), "row_s": r.row_seconds}
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--batch", type=int, default=400, help="configurations for the batch throughput (0: skip)")
    args = parser.parse_args()
    engines = ["local"]
    if args.batch and importlib.util.find_spec("ray") is not None:
        import logging

        import ray

        ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False)
        engines.append("ray")  # one local cluster for every Ray measurement
    results = {}
    for name, spec in CASES.items():
        if "shadow" in name and importlib.util.find_spec("gymnasium_robotics") is None:
            print(f"bench: skipping {name}: gymnasium-robotics is not installed (pip install graspkit[hands])",
                  file=sys.stderr)
            continue
        grasp = load_grasp(spec, progress=lambda s: None)
        f, g = floor(grasp, args.repeat), analysis(grasp, args.repeat)
        sz = grasp.model.sizes
        results[name] = {"floor_s": f, "graspkit_s": g, "ratio": g / f, "joints": sz["q"], "contacts": len(grasp.contacts),
                         "fc": sz["fc"], "fgm": list(assemble_fgm(grasp.model).shape)}
        t_springs, t_statics = replays(grasp, args.repeat)
        results[name].update(replay_springs_s=t_springs, replay_statics_s=t_statics)
        rate = None
        if args.batch:
            rng = np.random.default_rng(0)
            qpos = np.tile(grasp.scene.source_data.qpos, (args.batch, 1))
            hand = grasp.scene.source_model.jnt_qposadr[[grasp.scene.source_model.joint(j).id for j in grasp.joints]]
            qpos[:, hand] += rng.normal(scale=1e-4, size=(args.batch, hand.size))
            results[name]["batch"] = batches(spec, qpos, engines)
            rate = results[name]["batch"]["local"]["2"]["grasps_per_s_per_core"]
            results[name]["grasps_per_s"] = rate
        if not args.json:
            print(f"{name:28s} floor {f * 1e3:8.3f} ms   graspkit {g * 1e3:8.3f} ms   ratio {g / f:6.2f}   "
                  + (f"batch {rate:7.1f} grasps/s/core   " if rate else "")
                  + f"replay springs {t_springs * 1e3:7.1f} ms, statics {t_statics * 1e3:6.2f} ms   "
                  + f"({sz['q']} joints, {len(grasp.contacts)} contacts, FGM {results[name]['fgm']})")
        if args.batch and not args.json:
            for engine, by in results[name]["batch"].items():
                print(f"{'':28s} batch {engine:5s} " + "   ".join(
                    f"{w} worker(s) {b['grasps_per_s_per_core']:6.1f} grasps/s/core (chunks of {b['chunk_rows']:g}, "
                    f"round trip {b['overhead_per_chunk_s'] * 1e3:.2f} ms)" for w, b in by.items()))
    contacts = {}
    for name, spec in CONTACTS.items():
        contacts[name] = c = contacts_mode(spec)
        if not args.json:
            print(f"{name:34s} contacts mode: {c['replay_s'] * 1e3:7.1f} ms per replay ({c['replay_steps']} steps of "
                  f"{c['time_step_s'] * 1e3:.2f} ms), validation {c['validation_s']:5.1f} s, "
                  + ("agrees" if c["agrees"] else "DISAGREES"))
    threads = blas_threads()
    if args.json:
        print(json.dumps({"cases": results, "contacts": contacts, "threads": threads}, indent=1))
    else:
        print("threads: " + ", ".join(f"{t['library']} {t['num_threads']}" for t in threads)
              + " outside graspkit's calls; inside them one BLAS thread (graspkit._threads)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
