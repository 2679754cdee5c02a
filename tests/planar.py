"""Closed-form planar serial-chain hands, independent of graspkit's engine.

Every joint is a revolute joint about +z at a world position p_j (reference configuration);
link j is the body that joint j moves, fingers are serial chains from a fixed palm. A contact
is a material point p_c on a link, with preload f_c (force by the hand on the object) in the
object-attached contact frame, world-aligned at the reference. With F_c = R(alpha) f_c and
r_{c,m} = p_c - p_m, the terms of MODEL_CONVENTIONS.md have the closed forms

    J[c, j]      = z x r_{c,j}                     (force rows), 1 (moment row of a soft contact)
    Q_j[j, k]    = -sum_c r_{c, max(j,k)} . F_c    (both joints upstream of c's link)
    U_j[j, alpha] = sum_c r_{c,j} . F_c
    U_g[:, alpha] = (-sum F_y, sum F_x, 0)
    G column     = (e, (p_c - o) x e) per force axis e, (0, 0, 1) for a moment

derived by differentiating tau_j = sum_c r_{c,j} x F_c and G(u) f_c by hand.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# the team's shared reference beside the repository, else the copy shipped with the tests
_SHARED = Path(__file__).resolve().parents[2] / "shared" / "reference" / "seed_power_grasp.json"
REFERENCE = _SHARED if _SHARED.is_file() else Path(__file__).resolve().parent / "data" / "seed_power_grasp.json"


@dataclass
class PlanarContact:
    finger: int
    link: int  # index of the joint whose link carries the contact, within its finger
    point: tuple[float, float]
    preload: tuple[float, ...]  # (fx, fy) or (fx, fy, mz)

    @property
    def size(self) -> int:
        return len(self.preload)


def cross2(a, b) -> float:
    return a[0] * b[1] - a[1] * b[0]


def planar_terms(fingers: list[list[tuple[float, float]]], contacts: list[PlanarContact], origin=(0.0, 0.0)):
    """G, J, Qj, Uj, Ug and contact sizes of a planar hand at its reference configuration."""
    joints = [(f, j, np.asarray(p, float)) for f, finger in enumerate(fingers) for j, p in enumerate(finger)]
    nq = len(joints)
    c = sum(k.size for k in contacts)
    G = np.zeros((3, c))
    J = np.zeros((c, nq))
    Qj = np.zeros((nq, nq))
    Uj = np.zeros((nq, 3))
    Ug = np.zeros((3, 3))
    o = np.asarray(origin, float)
    row = 0
    for k in contacts:
        p = np.asarray(k.point, float)
        F = np.asarray(k.preload[:2], float)
        for axis in range(2):
            e = np.eye(2)[axis]
            G[:, row + axis] = [e[0], e[1], cross2(p - o, e)]
        if k.size == 3:
            G[:, row + 2] = [0.0, 0.0, 1.0]
        for a, (fa, ja, pa) in enumerate(joints):
            if fa != k.finger or ja > k.link:
                continue
            r = p - pa
            J[row : row + 2, a] = [-r[1], r[0]]
            if k.size == 3:
                J[row + 2, a] = 1.0
            Uj[a, 2] += r @ F
            for b, (fb, jb, pb) in enumerate(joints):
                if fb != k.finger or jb > k.link:
                    continue
                m = pa if ja >= jb else pb
                Qj[a, b] -= (p - m) @ F
        Ug[0, 2] -= F[1]
        Ug[1, 2] += F[0]
        row += k.size
    return {"G": G, "J": J, "Qj": Qj, "Uj": Uj, "Ug": Ug, "contact_sizes": [k.size for k in contacts]}


def load_reference() -> dict:
    return json.loads(REFERENCE.read_text())


def seed_power_grasp_terms(ref: dict | None = None) -> dict:
    """The paper's Sec. 7 power grasp from the reconstructed geometry in shared/reference."""
    ref = ref or load_reference()
    positions = ref["hand"]["joint_positions"]
    order = ref["hand"]["joint_order"]
    fingers = [[tuple(positions[n]) for n in order if n.startswith(f)] for f in ("f1", "f2")]
    contacts = []
    for entry in ref["contacts"]["order"]:
        name = entry["hand_link"].split()[-1]  # "link of f1j4" -> "f1j4"
        contacts.append(PlanarContact(int(name[1]) - 1, int(name[3]) - 1, tuple(entry["point"]), tuple(entry["preload"])))
    return planar_terms(fingers, contacts, tuple(ref["object"]["center"]))


def random_planar_hand(rng, *, fingers=2, joints=3, soft=False, grid=None):
    """A random planar hand: fingers of revolute-z joints, one or two contacts per finger.

    With ``grid``, every position and preload is a multiple of it, so that every term is an
    exact binary fraction (exact rational arithmetic then sees the true dependencies)."""
    snap = (lambda x: np.round(np.asarray(x) / grid) * grid) if grid else (lambda x: np.asarray(x))
    chains, contacts = [], []
    for f in range(fingers):
        base = np.array([np.cos(2 * np.pi * f / fingers), np.sin(2 * np.pi * f / fingers)]) * 2.0
        chain = [tuple(snap(base + rng.normal(scale=0.8, size=2))) for _ in range(joints)]
        chains.append(chain)
        for link in sorted({joints - 1, int(rng.integers(0, joints))}):
            point = snap(np.asarray(chain[link]) + rng.normal(scale=0.5, size=2))
            size = 3 if soft and rng.random() < 0.5 else 2
            contacts.append(PlanarContact(f, link, tuple(point), tuple(snap(rng.normal(size=size)))))
    return planar_terms(chains, contacts, tuple(snap(rng.normal(scale=0.3, size=2))))
