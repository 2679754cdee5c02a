"""The contact pairs of contacts mode: MuJoCo's own contacts with graspkit's normal stiffness.

The hand/object geom pairs of the grasp become explicit MuJoCo contact pairs (every other
collision off). With solref = (-K, -B) and a constant impedance solimp = (d, d, ...), MuJoCo's
static normal force is K depth / ((1 - d) A), A the constraint's ``efc_diagA`` at the reference,
so K = k_n (1 - d) A gives the normal stiffness k_n = n^T K_c n; a pair margin of fc0_n / k_n
makes the reference carry the normal preload, and B damps the normal direction critically.
Elliptic cones, noslip iterations and a friction impedance ratio of :data:`IMPRATIO` make the
friction stick (:mod:`graspkit.sim.contacts`).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import SimulationError
from ..scene.grasp import Grasp
from ..scene.mjcf import subtree

__all__ = ["contact_pairs_model", "CONDIM", "IMPRATIO", "NOSLIP_TOLERANCE", "SOLVER_TOLERANCE"]

NOSLIP_TOLERANCE, SOLVER_TOLERANCE = 1e-12, 1e-12
#: friction this much harder than the normal direction: its creep under a held load then vanishes
IMPRATIO = 1e7
CONDIM = {"hard_finger": 3, "soft_finger": 4, "complete": 6, "planar_hard_finger": 3, "planar_soft_finger": 4}


def contact_pairs_model(grasp: Grasp, *, impedance: float, friction: float, noslip: int,
                        keep_hand: bool = False) -> tuple[mujoco.MjModel, dict, list[str]]:
    """(model, pairs, notes): the scene's model with the grasp's geom pairs as calibrated contact
    pairs and every other collision off (with ``keep_hand``, only every other collision of the
    object: the hand's own, between its links and with the world, stay as the MJCF has them);
    ``pairs`` maps (hand geom, object geom) to the compiled pair's index. ``impedance`` is
    solimp's d, ``friction`` every pair's sliding coefficient, ``noslip`` the least noslip iterations."""
    scene = grasp.scene
    if scene.mjspec is None:
        raise SimulationError("contacts mode needs the scene's MjSpec (load the grasp with graspkit.scene.grasp.load_grasp)")
    spec = scene.mjspec.copy()
    if keep_hand:
        _exclude_object(spec, scene)
    else:
        for geom in spec.geoms:
            geom.contype, geom.conaffinity = 0, 0
        for pair in list(spec.pairs):  # the MJCF's own pairs (e.g. hand/hand): the model has none of them
            spec.delete(pair)
    pairs = {}
    for i, (c, info) in enumerate(zip(scene.contacts, grasp.contacts)):
        key = (c.hand_geom, c.object_geom)
        if key not in pairs:
            names = [_geom_name(spec, scene, g, i) for g in key]
            pair = spec.add_pair(geomname1=names[0], geomname2=names[1])
            pair.condim = CONDIM[info.model]
            # torsional and rolling friction as generous as the sliding one over the scene's extent: all stick
            reach = friction * float(scene.model.stat.extent)
            pair.friction = [friction, friction, reach, reach, reach]
            pair.solref = [-1.0, -1.0]
            pair.solimp = [impedance, impedance, 0.001, 0.5, 2.0]
            pairs[key] = len(pairs)
    try:
        m = spec.compile()
    except ValueError as exc:
        raise SimulationError(f"contacts mode could not build its contact pairs: {str(exc).strip()}") from None
    m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    m.opt.noslip_iterations = max(int(m.opt.noslip_iterations), noslip)
    m.opt.noslip_tolerance = min(float(m.opt.noslip_tolerance), NOSLIP_TOLERANCE)
    m.opt.tolerance = min(float(m.opt.tolerance), SOLVER_TOLERANCE)
    m.opt.impratio = max(float(m.opt.impratio), IMPRATIO)
    # the compiled model numbers its pairs in its own order: look each one up by its geoms
    found = {key: next(p for p in range(m.npair) if {int(m.pair_geom1[p]), int(m.pair_geom2[p])} == set(key))
             for key in pairs}
    notes = _calibrate(m, grasp, found, impedance)
    return m, found, notes


def _exclude_object(spec, scene) -> None:
    """Every collision of the object's bodies off (its explicit pairs deleted, its body pairs with
    every other body excluded) and their gravity compensated (the external wrench stands for every
    load on the object), the rest of the MJCF's as it is."""
    m = scene.model
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, scene.spec.object)
    tree = subtree(m, root)
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in tree}
    object_geoms = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(m.ngeom) if m.geom_bodyid[g] in tree}
    for pair in list(spec.pairs):
        if pair.geomname1 in object_geoms or pair.geomname2 in object_geoms:
            spec.delete(pair)
    others = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or ("world" if b == 0 else None)
              for b in range(m.nbody) if b not in tree]
    if None in others or None in names:
        raise SimulationError("mujoco mode excludes the object's collisions by body name: name every body of the scene")
    for a in sorted(names):
        spec.body(a).gravcomp = 1.0
        for b in others:
            spec.add_exclude(bodyname1=a, bodyname2=b)


def _normal(grasp: Grasp, i: int) -> tuple[float, float]:
    """(k_n, fc0_n): the normal stiffness and normal preload of contact i."""
    mc, info = grasp.material[i], grasp.contacts[i]
    start = sum(c.size for c in grasp.material[:i])
    block = grasp.model.Kc[start : start + mc.size, start : start + mc.size]
    K6 = mc.B.T @ block @ mc.B
    n = mc.frame.T @ np.asarray(info.normal)
    f6 = mc.B.T @ grasp.fc[start : start + mc.size]
    return float(n @ K6[:3, :3] @ n), float(n @ f6[:3])


def _calibrate(m: mujoco.MjModel, grasp: Grasp, pairs: dict, impedance: float) -> list[str]:
    """Each pair's solref and margin: K_c's normal stiffness and the normal preload at the reference (see the
    module doc); returns notes."""
    notes = []
    scene = grasp.scene
    d = mujoco.MjData(m)
    d.qpos[:] = scene.qpos_ref
    # detect the touching pairs for A (a scene may place its contacts at a distance: geom margins)
    reach = max([1e-3 * float(m.stat.extent)] + [2.0 * abs(float(c.distance)) for c in scene.contacts])
    for p in pairs.values():
        m.pair_margin[p] = reach
    mujoco.mj_forward(m, d)
    done = set()
    for i, c in enumerate(scene.contacts):
        p = pairs[(c.hand_geom, c.object_geom)]
        if p in done:
            continue
        done.add(p)
        hits = [k for k in range(d.ncon) if {int(d.contact[k].geom1), int(d.contact[k].geom2)} == {c.hand_geom, c.object_geom}]
        if not hits:
            raise SimulationError(f"contacts mode: MuJoCo finds no contact for pair {p} (contact {i}) at the reference")
        k_n, f_n = _normal(grasp, i)
        if k_n <= 0:
            raise SimulationError(f"contacts mode: contact {i} has no normal stiffness (n^T K_c n = {k_n:g})")
        A = float(d.efc_diagA[d.contact[hits[0]].efc_address])
        dist = float(d.contact[hits[0]].dist)
        K = k_n * (1.0 - impedance) * A
        # critical damping of the normal direction (effective mass 1 / A), in solref's units
        B = 2.0 * (1.0 - impedance) * np.sqrt(k_n * A)
        m.pair_solref[p] = [-K, -B]
        m.pair_margin[p] = dist + f_n / k_n
        if f_n < 0:
            notes.append(f"contact {i} has a pulling normal preload ({f_n:g}); MuJoCo's contacts only push")
    return notes


def _geom_name(spec, scene, g: int, i: int) -> str:
    m = scene.model
    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
    if name:
        return name
    body = spec.body(scene.body_name(int(m.geom_bodyid[g])))
    if body is None:
        raise SimulationError(f"contacts mode: contact {i}'s geom {g} is unnamed, on an unnamed body; name them")
    geom = body.geoms[g - int(m.body_geomadr[m.geom_bodyid[g]])]
    geom.name = f"graspkit_geom{g}"
    return geom.name
