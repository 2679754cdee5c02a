"""Hand/object contacts at the reference: detected once by MuJoCo's collider (every geom margin
raised to the spec's margin, so touching geoms count), oriented into the object, ordered as the
spec asks; and what MuJoCo's own contacts say of a pair (its normal stiffness, its wrench)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import SceneError
from .mjcf import mj_name as _name
from .mjcf import subtree as _subtree
from .refine import refine
from .vectors import cross

__all__ = ["DetectedContact", "detect_contacts", "moved_bodies", "normal_stiffnesses", "pair_wrench", "pair_wrenches"]

_OBJ = mujoco.mjtObj
#: the detection margin graspkit accepts, as a fraction of the model's extent
MAX_MARGIN = 0.05
#: the convex collider's tolerance (times the model's extent) and iterations when detecting
CCD_TOLERANCE, CCD_ITERATIONS = 1e-12, 1000


@dataclass(frozen=True)
class DetectedContact:
    """A hand/object contact at the reference (analysis-model ids, world coordinates)."""

    hand_body: int
    object_body: int
    hand_geom: int
    object_geom: int
    point: np.ndarray
    normal: np.ndarray  # into the object
    tangent: np.ndarray
    distance: float
    solref: np.ndarray
    diag_a: float = float("nan")  # efc_diagA of the normal row in the detection pass
    impedance: float = float("nan")  # the constraint impedance d there (efc_KBIP)


def normal_stiffnesses(m: mujoco.MjModel, d: mujoco.MjData, contacts) -> list[tuple[float, str]]:
    """MuJoCo's incremental normal stiffness of every contact [N/m], with where it came from:
    with solref = (-K, -B) a contact pushes with K depth / ((1 - d) A) at rest (A the normal row's
    efc_diagA, d its impedance), so the stiffness is K / ((1 - d) A). A and d come from the model's
    own first contact of the same geom pair in ``d`` (the reference state), else from the detection
    pass."""
    ncon = d.ncon
    first: dict[tuple[int, int], int] = {}  # geom pair, either order -> its first contact's efc address
    for g1, g2, efc in zip(d.contact.geom1[:ncon].tolist(), d.contact.geom2[:ncon].tolist(),
                           d.contact.efc_address[:ncon].tolist()):
        if efc >= 0:
            first.setdefault((g1, g2), efc)
            first.setdefault((g2, g1), efc)
    out = []
    for c in contacts:
        K = -float(c.solref[0])
        adr = first.get((int(c.hand_geom), int(c.object_geom)))
        if adr is not None:
            out.append((K / ((1.0 - float(d.efc_KBIP[adr, 2])) * float(d.efc_diagA[adr])), "reference contact"))
        elif np.isfinite(c.diag_a) and np.isfinite(c.impedance):
            out.append((K / ((1.0 - c.impedance) * c.diag_a), "detection pass"))
        else:
            out.append((K, "solref alone"))
    return out


def pair_wrench(m: mujoco.MjModel, d: mujoco.MjData, hand_geom: int, object_geom: int, point) -> tuple[np.ndarray, np.ndarray]:
    """(F, M): the world force on the object from every MuJoCo contact between the two geoms,
    and its moment about ``point`` (``mj_contactForce``; frame^T f acts on geom2)."""
    F, M = pair_wrenches(m, d, [(hand_geom, object_geom)], [point])
    return F[0], M[0]


def pair_wrenches(m: mujoco.MjModel, d: mujoco.MjData, pairs, points) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pair_wrench` of every (hand geom, object geom) pair about its point, from one pass
    over MuJoCo's contacts: (F, M), each of shape (len(pairs), 3)."""
    n, ncon = len(pairs), d.ncon
    F, M = np.zeros((n, 3)), np.zeros((n, 3))
    if n == 0 or ncon == 0:
        return F, M
    con = d.contact
    g1, g2 = con.geom1[:ncon][None, :], con.geom2[:ncon][None, :]
    ends = np.asarray(pairs, dtype=int).reshape(n, 2)
    hand, obj = ends[:, :1], ends[:, 1:]
    forward = (g1 == hand) & (g2 == obj)  # the sign: +1 where the object is geom2
    ours = (forward | ((g1 == obj) & (g2 == hand))) & (con.efc_address[:ncon] >= 0)[None, :]
    rows, cols = np.nonzero(ours)  # each pair's contacts in contact order
    if not rows.size:
        return F, M
    signs = np.where(forward[rows, cols], 1.0, -1.0)
    f6 = np.zeros((len(cols), 6))
    for j, k in enumerate(cols.tolist()):
        mujoco.mj_contactForce(m, d, k, f6[j])
    axes = con.frame[cols].reshape(-1, 3, 3)
    sign = signs[:, None]
    Fk = sign * np.einsum("kji,kj->ki", axes, f6[:, :3])  # frame^T f acts on geom2
    Tk = sign * np.einsum("kji,kj->ki", axes, f6[:, 3:])
    lever = con.pos[cols] - np.asarray(points, dtype=float).reshape(-1, 3)[rows]
    np.add.at(F, rows, Fk)  # each pair's in contact order, as a running sum
    np.add.at(M, rows, Tk + cross(lever, Fk))
    return F, M


def moved_bodies(m, hand) -> set[int]:
    """The bodies the ``hand`` joints move."""
    moved = set()
    for j in hand:
        moved |= _subtree(m, m.jnt_bodyid[j])
    return moved


def detect_contacts(spec, m, d, qpos, obj_tree, moved, notes) -> list[DetectedContact]:
    """The contacts between the object's bodies (``obj_tree``) and the bodies the hand moves
    (``moved``, :func:`moved_bodies`), at ``qpos``; excluded hand/hand and object/environment
    contacts are counted in ``notes``."""
    extent = float(m.stat.extent)
    if spec.contacts.margin > MAX_MARGIN * extent:
        raise SceneError(
            f"{spec.path}: contacts.margin {spec.contacts.margin:g} is large against the scene (extent {extent:.3g}): geoms "
            f"that far apart would count as touching; expected at most {MAX_MARGIN:g} x the extent "
            f"({MAX_MARGIN * extent:.3g})")
    margin = m.geom_margin.copy()
    m.geom_margin[:] = np.maximum(margin, spec.contacts.margin)
    tolerance, iterations = float(m.opt.ccd_tolerance), int(m.opt.ccd_iterations)
    try:
        d.qpos[:] = qpos
        coarse = _points(m, d)  # MuJoCo's own tolerance, to say what the tight one changed
        # the convex collider to (nearly) rounding: its default tolerance leaves points ~1e-7 off
        m.opt.ccd_tolerance, m.opt.ccd_iterations = CCD_TOLERANCE * extent, max(iterations, CCD_ITERATIONS)
        mujoco.mj_fwdPosition(m, d)
        found, hand_hand, environment = [], 0, 0
        con, ncon, body = d.contact, d.ncon, m.geom_bodyid
        for k, (g1, g2) in enumerate(zip(con.geom1[:ncon].tolist(), con.geom2[:ncon].tolist())):
            if g1 < 0 or g2 < 0:
                continue
            b1, b2 = int(body[g1]), int(body[g2])
            in1, in2 = b1 in obj_tree, b2 in obj_tree
            if in1 == in2:
                hand_hand += int(b1 in moved and b2 in moved)
                continue
            hand_geom, object_geom, sign = (g2, g1, -1.0) if in1 else (g1, g2, 1.0)
            if int(body[hand_geom]) not in moved:
                environment += 1
                continue
            frame = con.frame[k].reshape(3, 3)
            adr = int(con.efc_address[k])
            found.append(
                DetectedContact(
                    int(body[hand_geom]), int(body[object_geom]), hand_geom, object_geom,
                    con.pos[k].copy(), sign * frame[0], sign * frame[1], float(con.dist[k]), con.solref[k].copy(),
                    float(d.efc_diagA[adr]) if adr >= 0 else float("nan"),
                    float(d.efc_KBIP[adr, 2]) if adr >= 0 else float("nan"),
                )
            )
        if hand_hand:
            notes.append(f"contacts: {hand_hand} contact(s) between hand links are not grasp contacts (they act on the hand: "
                         "see what MuJoCo applies to the hand)")
        if environment:
            notes.append(f"contacts: {environment} contact(s) between the object and the environment excluded")
        if not found:
            raise SceneError(_no_contact_message(spec, m, d, obj_tree, moved))
        fine = _points(m, d, evaluate=False)  # the detection pass's own contacts
        both = [k for k in fine if k in coarse]
        shift = float(np.max(np.linalg.norm(np.array([fine[k] for k in both]) - np.array([coarse[k] for k in both]), axis=1),
                             initial=0.0)) if both else 0.0
        notes.append(f"contacts: points by MuJoCo's collider at ccd_tolerance {CCD_TOLERANCE * extent:.1e} "
                     f"({shift:.1e} from those at its default {tolerance:g})")
        exact = [(i, refine(m, d, c)) for i, c in enumerate(found)]
        exact = [(i, r) for i, r in exact if r is not None]
        if exact:
            moved = max(float(np.linalg.norm(r.point - found[i].point)) for i, r in exact)
            for i, r in exact:
                found[i] = r
            notes.append(f"contacts: {len(exact)} cylinder side contact(s) in closed form ({moved:.1e} from the "
                         "collider's points)")
    finally:
        m.geom_margin[:] = margin
        m.opt.ccd_tolerance, m.opt.ccd_iterations = tolerance, iterations
    return _order(spec, m, found)


def _points(m, d, *, evaluate: bool = True) -> dict:
    """Contact points by geom pair (after a position pass, unless ``evaluate`` is False)."""
    if evaluate:
        mujoco.mj_fwdPosition(m, d)
    out = {}
    pos = d.contact.pos[: d.ncon].copy()
    for g1, g2, p in zip(d.contact.geom1[: d.ncon].tolist(), d.contact.geom2[: d.ncon].tolist(), pos):
        out.setdefault((g1, g2), p)
    return out


def _no_contact_message(spec, m, d, obj_tree, moved) -> str:
    best = (np.inf, None, None)
    fromto = np.zeros(6)
    hand_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in moved]
    object_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in obj_tree]
    for g1 in hand_geoms:
        for g2 in object_geoms:
            dist = mujoco.mj_geomDistance(m, d, g1, g2, 1e6, fromto)
            if dist < best[0]:
                best = (dist, g1, g2)
    where = (
        f"the closest hand/object pair is {_name(m, _OBJ.mjOBJ_GEOM, best[1], 'geom')!r} / "
        f"{_name(m, _OBJ.mjOBJ_GEOM, best[2], 'geom')!r} at distance {best[0]:.4g}"
        if best[1] is not None
        else "the hand or the object has no geoms"
    )
    return (
        f"{spec.path}: no hand/object contact at the reference (margin {spec.contacts.margin:g}); {where}. "
        "Close the hand (another keyframe, or reference.source = 'settle') or raise contacts.margin"
    )


def _order(spec, m, found: list[DetectedContact]) -> list[DetectedContact]:
    order = spec.contacts.order
    if order is None:
        return found
    labels = [
        (_name(m, _OBJ.mjOBJ_BODY, c.hand_body, "body"), _name(m, _OBJ.mjOBJ_GEOM, c.hand_geom, "geom")) for c in found
    ]
    rank = []
    for names in labels:
        hits = [i for i, key in enumerate(order) if key in names]
        if not hits:
            raise SceneError(
                f"{spec.path}: contacts.order does not name the contact of hand body {names[0]!r} (geom {names[1]!r}); "
                f"the contacts are on {', '.join(n[0] for n in labels)}"
            )
        rank.append(hits[0])
    unused = [key for i, key in enumerate(order) if i not in rank]
    if unused:
        raise SceneError(
            f"{spec.path}: contacts.order names {', '.join(map(repr, unused))}, which touch no object; "
            f"the contacts are on hand bodies {', '.join(n[0] for n in labels)}"
        )
    return [found[i] for i in sorted(range(len(found)), key=lambda i: (rank[i], i))]
