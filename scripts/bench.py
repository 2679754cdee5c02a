#!/usr/bin/env python3
"""Speed of graspkit's analysis against floors measured in the same run.

    python scripts/bench.py [--json] [--repeat N] [--batch N] [--no-sweep] [--no-contacts] [--no-mujoco]

For each bundled grasp (the paper's example, the tripod hand and, when gymnasium-robotics is
installed, the Shadow hand):

- floor_s: the least work any correct analysis needs, timed bare: one position pass at the
  reference (mj_kinematics, mj_comPos), one mj_jac at each contact's two material points (the
  preload terms follow from these and the dof axes, graspkit.scene.derivatives) and one LU
  factorization of Phi_d;
- graspkit_s: graspkit's full warm analysis: extraction with the derivative terms, the grasp
  model and its FGM, the canonical form and the solution-space decomposition with every
  subspace's presented basis (scene loading and settling excluded); stages_s the same per
  stage; ratio = graspkit_s / floor_s; differences_s the extraction by central differences with
  step halving (extraction.method = "differences").
  Times are the minimum over ``--repeat`` runs (default 100), in 10 rounds that alternate the
  floor and the analysis (on this shared machine runs come in spells about 25% apart: both see
  the same ones), on one BLAS thread;
- batch: ``graspkit batch`` throughput on ``--batch`` small perturbations of the reference
  (contacts re-detected for each) per engine (local, and ray when installed, on one local
  cluster of 2 CPUs, started after every other measurement: its processes share the cores) with
  1 and 2 workers: grasps/s per core, the engine's round trip per chunk,
  the median chunk; grasps_per_s_per_core is the local engine's with 2 workers;
- replay_statics_s (the default validation replay: Newton on the equilibrium manifold, to a
  relative residual of 1e-12) and replay_springs_s (the dynamic option: spring mode settled to
  its tolerance), for the first reference-input direction at amplitude 1e-2, set-up excluded,
  with replay_springs_step_s per simulated step;
- cli: ``graspkit analyze`` on the seed example as a whole process (start_s, the median of 5)
  against the import of the libraries it needs (import_floor_s: numpy, mujoco, scipy.linalg and
  scipy.spatial in a bare interpreter);
- sweep: random spatial hands of #q = 10 .. 200 joints (5 per finger, 2 contacts per finger):
  each stage's time and a bare LU of Phi_d of the same size (the minimum over 10 rounds of
  ``--repeat`` / 20 runs each, alternating the two), with growth exponents fitted to log time
  against log #q over #q >= 50 (below it fixed per-call costs hide the growth);
- contacts: contacts mode on the rolling seed grasps (MuJoCo's own contacts): per replay of every
  unit input at amplitude 1e-3 (settled to 1e-7 of the response, the baseline run excluded), its
  steps, and the whole default validation (every unit input at three amplitudes, with baseline);
- mujoco: the default validation of the Shadow power grasp in mujoco mode (the MJCF's hand as
  MuJoCo simulates it: 8 unit inputs at three amplitudes, with the baseline) on every core and on
  one; the floor is the baseline (every replay is compared with it as it runs, so it runs first)
  plus the one-core run's replays shared perfectly over the cores;
- threads: the BLAS libraries and their thread counts outside graspkit's calls (graspkit runs its
  small dense algebra on one BLAS thread, graspkit._threads; floors and analyses are timed so).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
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
from graspkit.scene.contact_models import selection
from graspkit.scene.extraction import Kinematics, MaterialContact, extract
from graspkit.scene.grasp import load_grasp
from graspkit.sim.contacts import ContactReplay
from graspkit.sim.manifold import Manifold, solve_equilibrium
from graspkit.sim.springs import SpringReplay
from graspkit.sim.validation import make_replay, unit_cases, validate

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
MUJOCO = {"shadow_hand_grasp": ROOT / "models" / "shadow_hand_grasp.toml"}
SWEEP = (10, 20, 50, 100, 200)
ROUNDS = 10  # runs come in rounds that alternate the analysis and its floor (or the bare LU)


def best(fn, repeat: int) -> float:
    times = []
    with one_blas_thread():
        for _ in range(repeat):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
    return min(times)


def phi_d(model: GraspModel) -> np.ndarray:
    fgm = assemble_fgm(model)
    dependent, _ = split_columns(fgm, ("w", model.actuation.reference))
    return fgm.columns(dependent.names)


def floor(kin: Kinematics, contacts, model: GraspModel, repeat: int) -> float:
    """The least work (see the module doc) for the contacts of ``kin``'s model."""
    m, d = kin.model, mujoco.MjData(kin.model)
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    points = [np.zeros(3) for _ in contacts]
    A = phi_d(model)
    d.qpos[:] = kin.qpos_ref

    def run():
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        for c, p in zip(contacts, points):
            mujoco.mj_jac(m, d, jacp, jacr, p, c.hand_body)
            mujoco.mj_jac(m, d, jacp, jacr, p, c.object_body)
        scipy.linalg.lu_factor(A, check_finite=False)

    return best(run, repeat)


def stages(kin: Kinematics, contacts, fc, model: GraspModel, repeat: int, differences: bool = True,
           **conventions) -> dict:
    """graspkit's warm analysis of a grasp, each run on fresh objects (nothing cached between
    runs): the whole and each stage inside it, minimum over ``repeat`` runs."""
    params = {k: v for k, v in model.parameters().items() if k not in ("G", "J", "Qj", "Uj", "Ug")}
    names = ("extraction", "model_and_fgm", "canonical", "decompose")
    whole, parts = [], {k: [] for k in names}
    with one_blas_thread():
        for _ in range(repeat):
            t0 = time.perf_counter()
            ex = extract(kin, contacts, fc, **conventions)
            t1 = time.perf_counter()
            fgm = assemble_fgm(GraspModel(G=ex.G, J=ex.J, Qj=ex.Qj, Uj=ex.Uj, Ug=ex.Ug, **params,
                                          contact_sizes=model.contact_sizes, actuation=model.actuation))
            t2 = time.perf_counter()
            cf = canonical_form(fgm)
            t3 = time.perf_counter()
            for sub in decompose(fgm, canonical=cf).subspaces.values():
                sub.basis  # presented when first read: a full analysis presents every basis
            t4 = time.perf_counter()
            whole.append(t4 - t0)
            for k, dt in zip(names, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
                parts[k].append(dt)
    out = {"graspkit_s": min(whole), "stages_s": {k: min(v) for k, v in parts.items()}}
    if differences:
        out["differences_s"] = best(lambda: extract(kin, contacts, fc, method="differences", **conventions),
                                    max(1, repeat // 4))
    return out


def merged(a: dict | None, b: dict) -> dict:
    """Two :func:`stages` results as one: the minimum of each figure."""
    if a is None:
        return b
    return {"graspkit_s": min(a["graspkit_s"], b["graspkit_s"]),
            "stages_s": {k: min(v, b["stages_s"][k]) for k, v in a["stages_s"].items()}}


def replays(grasp, repeat: int) -> dict:
    """The statics and spring-mode replays of the first unit case at amplitude 1e-2 [s]."""
    _, dw, dref = unit_cases(grasp)[0]
    springs, manifold = SpringReplay(grasp), Manifold(grasp)
    steps = springs.run(dw=1e-2 * dw, dref=1e-2 * dref).settle.steps
    t_springs = best(lambda: springs.run(dw=1e-2 * dw, dref=1e-2 * dref), min(repeat, 3))
    t_statics = best(lambda: solve_equilibrium(manifold, w=1e-2 * dw, reference=1e-2 * dref), repeat)
    return {"replay_statics_s": t_statics, "replay_springs_s": t_springs, "replay_springs_steps": int(steps),
            "replay_springs_step_s": t_springs / max(steps, 1)}


def process_seconds(argv, runs: int = 5, env=None) -> float:
    """Median wall time of a whole process."""
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def cli_start() -> dict:
    """``graspkit analyze`` of the seed example as a process, against the imports it needs."""
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}  # the CLI's own choice (no GL)
    start = process_seconds([sys.executable, "-m", "graspkit", "analyze", str(ROOT / "models" / "seed_power_grasp.toml")],
                            env=env)
    imports = process_seconds([sys.executable, "-c", "import numpy, mujoco, scipy.linalg, scipy.spatial"],
                              env={**env, "MUJOCO_GL": "disable"})
    return {"start_s": start, "import_floor_s": imports, "ratio": start / imports}


def _sweep_hand(nq: int, seed: int = 0):
    """A random spatial hand of ``nq`` joints (tests/spatial.py), its kinematics, contacts and model."""
    sys.path.insert(0, str(ROOT / "tests"))
    from spatial import hand_mjcf, random_spatial_hand

    rng = np.random.default_rng(seed)
    fingers = nq // 5
    hand = random_spatial_hand(rng, fingers=fingers, joints=5)
    m = mujoco.MjModel.from_xml_string(hand_mjcf(hand))
    body = {"object": mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")}
    names = {3: "hard_finger", 4: "soft_finger", 6: "complete"}
    contacts = [MaterialContact(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"f{c.finger}l{c.link}"), body["object"],
                                np.asarray(c.local, float), hand._reference_point(c) - hand.origin, c.frame,
                                selection(names[c.size])) for c in hand.contacts]
    hand_dofs = [m.jnt_dofadr[m.joint(f"f{f}j{j}").id] for f in range(fingers) for j in range(5)]
    object_dofs = [m.jnt_dofadr[m.joint(n).id] for n in ("ux", "uy", "uz", "urx", "ury", "urz")]
    kin = Kinematics(m, m.qpos0, hand_dofs, object_dofs)
    fc = np.concatenate([c.preload for c in hand.contacts])
    ex = extract(kin, contacts, fc)
    sizes = [c.size for c in contacts]
    ns = 2
    model = GraspModel(G=ex.G, J=ex.J, Qj=ex.Qj, Uj=ex.Uj, Ug=ex.Ug, contact_sizes=sizes,
                       Kc=[np.diag(rng.uniform(100, 1000, size=s)) for s in sizes], Kq=rng.uniform(1, 20, size=nq),
                       S=rng.normal(size=(nq, ns)), Ks=np.diag(rng.uniform(1, 10, size=ns)))
    return kin, contacts, fc, model


def sweep(repeat: int) -> dict:
    """Stage times and a bare LU against #q (see the module doc), with growth exponents."""
    rows = []
    runs = max(1, repeat // (2 * ROUNDS))
    for nq in SWEEP:
        kin, contacts, fc, model = _sweep_hand(nq)
        A = phi_d(model)
        t, lu = None, np.inf
        for _ in range(ROUNDS):  # alternating rounds: the analysis and the LU see the same spells of the machine
            t = merged(t, stages(kin, contacts, fc, model, runs, differences=False))
            lu = min(lu, best(lambda: scipy.linalg.lu_factor(A, check_finite=False), runs))
        rows.append({"q": nq, "contacts": len(contacts), "phi_d": A.shape[0], **t["stages_s"], "graspkit": t["graspkit_s"],
                     "lu": lu})
    large = [r for r in rows if r["q"] >= 50]  # past the fixed per-call costs: the growth that stays
    q = np.log([r["q"] for r in large])
    exponents = {k: float(np.polyfit(q, np.log([r[k] for r in large]), 1)[0])
                 for k in ("extraction", "model_and_fgm", "canonical", "decompose", "graspkit", "lu")}
    return {"rows": rows, "growth_exponents": exponents}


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
            "agrees": not v.disagreements() and not v.unconfirmed() and v.all_settled, "time_step_s": replay.timestep}


def mujoco_mode(spec) -> dict:
    """The default validation in mujoco mode on every core and on one (see the module doc)."""
    from graspkit.sim.parallel import available_cores

    grasp = load_grasp(spec, progress=lambda s: None)
    out = {"cores": available_cores()}
    start = time.perf_counter()
    make_replay(grasp, "mujoco").prepare()  # the baseline every replay is compared with: it runs first
    out["baseline_s"] = time.perf_counter() - start
    for workers, key in ((None, "validation_s"), (1, "one_core_s")):
        start = time.perf_counter()
        v = validate(grasp, mode="mujoco", workers=workers)
        out[key] = time.perf_counter() - start
    out["floor_s"] = out["baseline_s"] + (out["one_core_s"] - out["baseline_s"]) / out["cores"]
    out["ratio"] = out["validation_s"] / out["floor_s"]
    out["replays"], out["failed"] = sum(len(c.amplitudes) for c in v.cases) + len(v.failed), len(v.failed)
    out["agrees"] = not v.disagreements() and not v.unconfirmed() and v.all_settled
    return out


def batches(spec, qpos, engine: str) -> dict:
    """grasps/s per core of ``graspkit batch`` on ``engine`` with 1 and 2 workers, and the
    engine's round trip per chunk (engine start-up excluded; the workers' first rows, which
    compile the analysis model, included)."""
    out = {}
    for workers in (1, 2):
        r = run_batch(spec, qpos, engine=engine, workers=workers)
        out[str(workers)] = {"grasps_per_s_per_core": r.rate / workers, "overhead_per_chunk_s": r.overhead,
                             "chunk_rows": float(np.median(r.chunk_rows)), "row_s": r.row_seconds}
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--repeat", type=int, default=100)
    parser.add_argument("--batch", type=int, default=400, help="configurations for the batch throughput (0: skip)")
    parser.add_argument("--no-sweep", action="store_true", help="skip the size sweep")
    parser.add_argument("--no-contacts", action="store_true", help="skip contacts mode")
    parser.add_argument("--no-mujoco", action="store_true", help="skip mujoco mode")
    args = parser.parse_args()
    say = (lambda *a: None) if args.json else print
    results, configurations = {}, {}
    for name, spec in CASES.items():
        if "shadow" in name and importlib.util.find_spec("gymnasium_robotics") is None:
            print(f"bench: skipping {name}: gymnasium-robotics is not installed (pip install graspkit[hands])",
                  file=sys.stderr)
            continue
        grasp = load_grasp(spec, progress=lambda s: None)
        scene, conv = grasp.scene, grasp.spec.conventions
        kin = Kinematics(scene.model, scene.qpos_ref, scene.hand_dofs, scene.object_dofs)
        contacts = list(grasp.material)
        runs, f, t = max(1, args.repeat // ROUNDS), np.inf, None
        for _ in range(ROUNDS):  # alternating rounds: the floor and the analysis see the same spells of the machine
            f = min(f, floor(kin, contacts, grasp.model, runs))
            t = merged(t, stages(kin, contacts, grasp.fc, grasp.model, runs, differences=False,
                                 point=conv.jacobian, wrench=conv.wrench))
        t["differences_s"] = best(lambda: extract(kin, contacts, grasp.fc, method="differences", point=conv.jacobian,
                                                  wrench=conv.wrench), max(1, args.repeat // 4))
        sz = grasp.model.sizes
        r = results[name] = {"floor_s": f, **t, "ratio": t["graspkit_s"] / f, "joints": sz["q"],
                             "contacts": len(grasp.contacts), "fc": sz["fc"], "fgm": list(assemble_fgm(grasp.model).shape)}
        r.update(replays(grasp, args.repeat))
        if args.batch:
            rng = np.random.default_rng(0)
            qpos = np.tile(scene.source_data.qpos, (args.batch, 1))
            hand = scene.source_model.jnt_qposadr[[scene.source_model.joint(j).id for j in grasp.joints]]
            qpos[:, hand] += rng.normal(scale=1e-4, size=(args.batch, hand.size))
            configurations[name] = (spec, qpos)
        st = r["stages_s"]
        say(f"{name:26s} floor {f * 1e3:6.3f} ms  graspkit {t['graspkit_s'] * 1e3:6.3f} ms  ratio {r['ratio']:5.2f}  "
            f"(extraction {st['extraction'] * 1e3:.3f}, model+FGM {st['model_and_fgm'] * 1e3:.3f}, canonical "
            f"{st['canonical'] * 1e3:.3f}, decompose {st['decompose'] * 1e3:.3f}; by differences the extraction takes "
            f"{t['differences_s'] * 1e3:.2f})  ({sz['q']} joints, {len(grasp.contacts)} contacts, FGM {r['fgm']})")
        say(f"{'':26s} replay statics {r['replay_statics_s'] * 1e3:.2f} ms, springs {r['replay_springs_s'] * 1e3:.1f} ms "
            f"({r['replay_springs_steps']} steps of {r['replay_springs_step_s'] * 1e6:.0f} us)")
    doc = {"cases": results, "cli": cli_start()}
    c = doc["cli"]
    say(f"cli: graspkit analyze (seed) {c['start_s']:.3f} s as a process; importing numpy, mujoco, scipy.linalg and "
        f"scipy.spatial takes {c['import_floor_s']:.3f} s (ratio {c['ratio']:.2f})")
    if not args.no_sweep:
        doc["sweep"] = sw = sweep(args.repeat)
        for row in sw["rows"]:
            say(f"sweep #q {row['q']:4d} ({row['contacts']} contacts, Phi_d {row['phi_d']}): graspkit "
                f"{row['graspkit'] * 1e3:8.3f} ms (extraction {row['extraction'] * 1e3:.3f}, model+FGM "
                f"{row['model_and_fgm'] * 1e3:.3f}, canonical {row['canonical'] * 1e3:.3f}, decompose "
                f"{row['decompose'] * 1e3:.3f}), bare LU {row['lu'] * 1e3:.3f} ms")
        say("growth exponents: " + ", ".join(f"{k} {v:.2f}" for k, v in sw["growth_exponents"].items()))
    if not args.no_contacts:
        doc["contacts"] = {}
        for name, spec in CONTACTS.items():
            doc["contacts"][name] = c = contacts_mode(spec)
            say(f"{name:34s} contacts mode: {c['replay_s'] * 1e3:7.1f} ms per replay ({c['replay_steps']} steps of "
                f"{c['time_step_s'] * 1e3:.2f} ms), validation {c['validation_s']:5.1f} s, "
                + ("agrees" if c["agrees"] else "DISAGREES"))
    if not args.no_mujoco and importlib.util.find_spec("gymnasium_robotics") is not None:
        doc["mujoco"] = {}
        for name, spec in MUJOCO.items():
            doc["mujoco"][name] = c = mujoco_mode(spec)
            say(f"{name:34s} mujoco mode: validation {c['validation_s']:5.1f} s on {c['cores']} cores ({c['replays']} "
                f"replays after a baseline of {c['baseline_s']:.1f} s, "
                f"{c['failed']} did not finish), {c['one_core_s']:5.1f} s on one (floor "
                f"{c['floor_s']:5.1f} s, ratio {c['ratio']:.2f}), " + ("agrees" if c["agrees"] else "does not agree"))
    # batches last: a Ray cluster's processes would share the 2 cores with every other measurement
    engines = ["local"] + (["ray"] if configurations and importlib.util.find_spec("ray") is not None else [])
    for engine in engines:
        if engine == "ray":
            import logging

            import ray

            ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False)
        for name, (spec, qpos) in configurations.items():  # one local cluster for every Ray measurement
            results[name].setdefault("batch", {})[engine] = batches(spec, qpos, engine)
    for name, r in results.items():
        if "batch" in r:
            r["grasps_per_s_per_core"] = r["batch"]["local"]["2"]["grasps_per_s_per_core"]
        for engine, by in r.get("batch", {}).items():
            say(f"{name:26s} batch {engine:5s} " + "   ".join(
                f"{w} worker(s) {b['grasps_per_s_per_core']:6.1f} grasps/s/core (chunks of {b['chunk_rows']:g}, "
                f"round trip {b['overhead_per_chunk_s'] * 1e3:.2f} ms)" for w, b in by.items()))
    doc["threads"] = threads = blas_threads()
    if args.json:
        print(json.dumps(doc, indent=1))
    else:
        print("threads: " + ", ".join(f"{t['library']} {t['num_threads']}" for t in threads)
              + " outside graspkit's calls; inside them one BLAS thread (graspkit._threads)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
