"""The rolling-contact model: the contact geometry MuJoCo's own contacts have.

The paper's contacts are material points (:mod:`graspkit.scene.extraction`). MuJoCo re-detects
its contacts at every step: the force acts at the point where the surfaces meet *now*, along the
normal they have *now*, and a hand link rolling on the object moves that point over both
surfaces. ``conventions.contact = "rolling"`` linearizes that model instead:

- at every configuration (q, u) the contact of each hand/object geom pair is re-detected by
  MuJoCo's collider (its midpoint p(q, u) and normal n(q, u), into the object);
- the contact frame follows: R_c(q, u) = Rot(a -> n) R_o(u) R_o(0)^T R_c(0), with a the reference
  normal carried by the object and Rot(a -> n) the smallest rotation taking a to n (for the
  default normal-first frame the first axis is n itself; world-aligned frames turn with it);
- fc has constant components in R_c(q, u) and acts at p(q, u) on both bodies.

J and G at the reference equal the material-point model's (the two points coincide there); the
preload terms Q_j, U_j, U_g differ by the curvature of the surfaces, which is what the
re-detection carries. Differencing needs a collider that is smooth to rounding: MuJoCo computes
sphere, capsule, box and plane pairs in closed form, and a cylinder's side contact with a sphere
or a capsule has one here (:mod:`graspkit.scene.refine`); every other pair goes through the
convex collider, whose points wander by ~1e-8 and would make the differences noise, so the
rolling model refuses it.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import InputError, SceneError, SpecError
from ..model.stiffness import STICKING_RATIO, as_stiffness, sticking, sticking_rows, sticking_structure
from .detection import DetectedContact
from .refine import refine
from .vectors import cross, skew

__all__ = ["CLOSED_FORM", "RollingContacts", "rotation_between", "rotations_between", "rolling_contacts",
           "sticking_stiffness", "nearest_contact", "nearest_contacts", "normal_components"]

_G = mujoco.mjtGeom
#: geom types whose pairs MuJoCo's collider computes in closed form
CLOSED_FORM = frozenset({int(_G.mjGEOM_PLANE), int(_G.mjGEOM_SPHERE), int(_G.mjGEOM_CAPSULE), int(_G.mjGEOM_BOX)})
_CYLINDER = int(_G.mjGEOM_CYLINDER)
_ROUND = {int(_G.mjGEOM_SPHERE), int(_G.mjGEOM_CAPSULE)}  # what refine.py pairs with a cylinder's side
#: the re-detection margin, times the model's extent (the pairs are known: no false contacts)
DETECTION_MARGIN = 1e-2


def rotations_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, 3, 3): the smallest rotation taking each unit vector ``a[i]`` to ``b[i]`` (shapes (n, 3))."""
    c = np.einsum("ij,ij->i", a, b)
    if np.any(c <= -1.0 + 1e-12):
        raise SceneError("a rolling contact's normal turned over (more than 180 degrees from the reference)")
    vx = skew(cross(a, b))
    return np.eye(3) + vx + (vx @ vx) / (1.0 + c)[:, None, None]


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking the unit vector ``a`` to the unit vector ``b``."""
    return rotations_between(np.asarray(a, float)[None], np.asarray(b, float)[None])[0]


def nearest_contacts(d: mujoco.MjData, pairs, points) -> tuple[np.ndarray, np.ndarray]:
    """For each (hand geom, object geom) pair i, the index into ``d.contact`` of its MuJoCo
    contact nearest ``points[i]`` (-1 where the pair has none) and that contact's normal into the
    object (zero where none): shapes (n,) and (n, 3), from one pass over MuJoCo's contacts."""
    ncon, n = d.ncon, len(pairs)
    if ncon == 0 or n == 0:
        return np.full(n, -1), np.zeros((n, 3))
    con = d.contact
    g1, g2 = con.geom1[:ncon][None, :], con.geom2[:ncon][None, :]
    ends = np.asarray(pairs, dtype=int).reshape(n, 2)
    hand, obj = ends[:, :1], ends[:, 1:]
    ours = ((g1 == hand) & (g2 == obj)) | ((g1 == obj) & (g2 == hand))  # (n, ncon)
    gap = np.sum((con.pos[:ncon][None, :, :] - np.asarray(points, float)[:, None, :]) ** 2, axis=2)
    gap[~ours] = np.inf
    k = np.argmin(gap, axis=1)  # the first of equal gaps, as a scan in contact order keeps
    found = ours[np.arange(n), k]
    normals = con.frame[k, :3] * np.where(con.geom2[k] == obj[:, 0], 1.0, -1.0)[:, None]
    return np.where(found, k, -1), np.where(found[:, None], normals, 0.0)


def nearest_contact(d: mujoco.MjData, hand_geom: int, object_geom: int, point: np.ndarray):
    """(MuJoCo's contact of the geom pair nearest ``point``, its normal into the object) among
    ``d.contact``, or None when the pair has none (:func:`nearest_contacts` of one pair)."""
    k, normals = nearest_contacts(d, [(hand_geom, object_geom)], np.asarray(point, float)[None])
    return None if k[0] < 0 else (d.contact[int(k[0])], normals[0])


def normal_components(mc, normal) -> np.ndarray:
    """The world ``normal`` in the components of the material contact ``mc`` (its frame and
    selection; zero in moment components)."""
    return mc.B @ np.concatenate([mc.frame.T @ np.asarray(normal, float), np.zeros(3)])


class RollingContacts:
    """Re-detects the contacts of a grasp at the configuration of a
    :class:`~graspkit.scene.extraction.Kinematics` (see the module doc).

    ``detected`` are the scene's contacts at the reference (their geoms, points and normals),
    ``contacts`` the matching material contacts (frames and component selections), ``margin`` the
    detection margin; ``names`` label contacts in messages.
    """

    def __init__(self, kin, detected, contacts, margin: float, names=None):
        m = kin.model
        self.kin, self.detected, self.contacts = kin, list(detected), list(contacts)
        self.names = list(names) if names is not None else [f"contact {i}" for i in range(len(self.detected))]
        for i, c in enumerate(self.detected):
            kinds = {int(m.geom_type[c.hand_geom]), int(m.geom_type[c.object_geom])}
            if kinds <= CLOSED_FORM:
                continue
            if _CYLINDER in kinds and len(kinds - {_CYLINDER}) == 1 and kinds - {_CYLINDER} <= _ROUND:
                continue  # cylinder side contacts are refined in closed form (checked at every detection)
            raise SceneError(
                f"conventions.contact = 'rolling': {self.names[i]} is between geoms of types "
                f"{', '.join(_type_name(k) for k in sorted(kinds))}, which MuJoCo's convex collider handles (its points "
                "move by ~1e-8, too rough to difference); the rolling model supports planes, spheres, capsules and boxes, "
                "and cylinder sides against spheres or capsules; use the material-point model (conventions.contact = "
                "'material')")
        # a difference step moves a point by up to ~1e-3 of the extent: keep the pair in range
        self.margin = max(float(margin), DETECTION_MARGIN * float(m.stat.extent))
        self._geoms = sorted({g for c in self.detected for g in (c.hand_geom, c.object_geom)})
        self.normal_ref = np.array([c.normal for c in self.detected])
        cs = self.detected
        self._pairs = [(c.hand_geom, c.object_geom) for c in cs]
        self._frames = np.array([mc.frame for mc in self.contacts])
        self._object_bodies = [c.object_body for c in cs]
        self._r_object = np.array([mc.r_object for mc in self.contacts]).reshape(-1, 3, 1)
        self._cylinders = [i for i, c in enumerate(cs) if _CYLINDER in (int(m.geom_type[c.hand_geom]),
                                                                        int(m.geom_type[c.object_geom]))]

    # --- detection -------------------------------------------------------------------------
    def _collide(self) -> None:
        """MuJoCo's collider at the current kinematics, on the contact geoms alone."""
        m, d = self.kin.model, self.kin.data
        saved = (m.geom_contype.copy(), m.geom_conaffinity.copy(), m.geom_margin.copy(), int(m.opt.disableflags))
        try:
            m.geom_contype[:] = 0
            m.geom_conaffinity[:] = 0
            hand = [c.hand_geom for c in self.detected]
            obj = [c.object_geom for c in self.detected]
            m.geom_contype[hand] = 1
            m.geom_conaffinity[obj] = 1
            m.geom_margin[self._geoms] = np.maximum(saved[2][self._geoms], self.margin)
            m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
            mujoco.mj_collision(m, d)
        finally:
            m.geom_contype[:], m.geom_conaffinity[:], m.geom_margin[:] = saved[:3]
            m.opt.disableflags = saved[3]

    def detect(self) -> tuple[np.ndarray, np.ndarray]:
        """(points (n, 3), normals (n, 3) into the object) at the current kinematics."""
        m, d = self.kin.model, self.kin.data
        self._collide()
        cs, bodies = self.detected, self._object_bodies
        material = d.xpos[bodies] + (d.xmat[bodies].reshape(-1, 3, 3) @ self._r_object)[..., 0]
        k, normals = nearest_contacts(d, self._pairs, material)
        if np.any(k < 0):
            raise SceneError(f"conventions.contact = 'rolling': {self.names[int(np.argmax(k < 0))]} separated within a "
                             "difference step (raise contacts.margin or lower extraction.step)")
        points = d.contact.pos[k].copy()
        for i in self._cylinders:  # MuJoCo's cylinder collider is iterative: its side contacts in closed form
            c, con = cs[i], d.contact[int(k[i])]
            tangent = np.array(con.frame[3:6]) * float(normals[i] @ con.frame[:3])
            exact = refine(m, d, DetectedContact(c.hand_body, c.object_body, c.hand_geom, c.object_geom, points[i].copy(),
                                                 normals[i].copy(), tangent, float(con.dist), c.solref))
            if exact is None:
                raise SceneError(f"conventions.contact = 'rolling': {self.names[i]} is not a cylinder side contact "
                                 "in closed form at a difference step (a rim or cap contact): use conventions.contact "
                                 "= 'material'")
            points[i], normals[i] = exact.point, exact.normal
        return points, normals

    def frames(self, normals: np.ndarray) -> np.ndarray:
        """(n, 3, 3) the contact frames R_c at the current kinematics (see the module doc)."""
        d, bodies = self.kin.data, self._object_bodies
        turn = d.xmat[bodies].reshape(-1, 3, 3) @ np.array([self.kin.R_object_ref[b].T for b in bodies])
        a = (turn @ self.normal_ref[..., None])[..., 0]
        return rotations_between(a, np.asarray(normals, float)) @ turn @ self._frames


def rolling_contacts(spec, scene, kin, material) -> RollingContacts | None:
    """The spec's rolling contacts on ``kin`` (None for the material-point model)."""
    if spec.conventions.contact != "rolling":
        return None
    names = [f"contact {i} ({scene.geom_name(c.hand_geom)} on {scene.geom_name(c.object_geom)})"
             for i, c in enumerate(scene.contacts)]
    try:
        return RollingContacts(kin, scene.contacts, material, spec.contacts.margin, names)
    except SceneError as exc:
        raise SpecError(f"{spec.path}: {exc}") from None


def sticking_stiffness(spec, scene, material, Kc, sources, notes, J=None, G=None) -> np.ndarray:
    """The rolling model's K_c: the normal springs of ``Kc``, friction (and torsion) sticking;
    with J and G, ``notes`` say where the sticking directions over-constrain the grasp."""
    sizes = [mc.size for mc in material]
    normals = [normal_components(mc, c.normal) for c, mc in zip(scene.contacts, material)]
    try:
        full = as_stiffness(Kc, name="stiffness.kc", block_sizes=sizes)
        moments = [np.argmax(mc.B, axis=1) >= 3 for mc in material]
        out, k = sticking(full, normals, sizes, moments, float(scene.model.stat.extent))
    except InputError as exc:
        raise SpecError(f"{spec.path}: {exc}") from None
    sources["Kc"] += (f"; rolling contacts: normal springs n^T K_c n ({', '.join(f'{x:.4g}' for x in k)}), the tangential "
                      f"and moment directions sticking (rigid: {STICKING_RATIO:g} x the stiffest normal spring, x extent^2 for moments)")
    notes.append("contacts: rolling-contact model (conventions.contact = 'rolling'): points and normals re-detected in "
                 "every difference step, friction and torsion sticking as MuJoCo's with noslip")
    if J is not None and G is not None:
        notes.extend(_constraint_notes(sticking_rows(J, G, normals, sizes), G.shape[0]))
    return out


def _constraint_notes(A: np.ndarray, nu: int) -> list[str]:
    """What the sticking directions A (rows over (q, u), the last ``nu`` the object's) leave:
    indeterminate forces, object directions that friction alone locks."""
    if not A.size:
        return []
    rng, _, locked = sticking_structure(A, nu)
    rows, rank = A.shape[0], rng.shape[1]
    out = []
    if rank < rows:
        out.append(f"contacts: the {rows} sticking directions have rank {rank}: {rows - rank} combination(s) of the friction "
                   "forces are statically indeterminate; the model resolves them by its equal sticking springs, MuJoCo "
                   "by its solver, so those parts of dfc are not MuJoCo's (contacts mode compares the others)")
    if locked:
        out.append(f"contacts: sticking friction alone locks {locked} of the object's {nu} directions (the motions it "
                   f"leaves move the object in {nu - locked}): there its displacements are those of the sticking springs, "
                   "not MuJoCo's (contacts mode compares the motions sticking allows)")
    return out


def _type_name(k: int) -> str:
    return mujoco.mjtGeom(k).name.removeprefix("mjGEOM_").lower()
