"""The forces MuJoCo applies to the hand, at rest: what they are, and their linearization.

At a static equilibrium of MuJoCo's dynamics (qvel = 0, qacc = 0) every term of the hand's
generalized force is a function of the configuration and the actuators' inputs alone:

- actuators (``qfrc_actuator``, any gain and bias type; an actuator with activation dynamics
  pushes with its activation ``act``, which at rest is its ctrl for a filter and the integrated
  ctrl for an integrator such as ``intvelocity``);
- passive forces at rest (``qfrc_passive``: joint and tendon springs toward their springref,
  gravity compensation) and gravity (``-qfrc_bias`` at qvel = 0);
- MuJoCo's soft constraints: with qacc = 0 its solver's optimality condition gives each row the
  force f = D aref = -D K I (pos - margin) (``efc_D``, ``efc_aref`` at qvel = 0), unclipped for
  equalities (joint, tendon, weld, connect between hand bodies) and clipped at 0 for one-sided
  rows (joint and tendon limits, the normals of contacts between hand links or with the world).
  Dry friction (``frictionloss``) and contact friction have no position term in MuJoCo: their
  static force is 0 (under a held load MuJoCo creeps toward that equilibrium).

The object's own contacts are left out: they are graspkit's contacts (J^T fc). The sum is
``tau(q, x)`` (x the actuators' ctrl, or act where they have activation dynamics);
:func:`hand_forces` returns tau at the reference, K = -d tau/dq and B = d tau/dx by central
differences (step ``step`` [rad or m], repeated at twice the step: Richardson extrapolation and
an error estimate; B in closed form, moment times gain, for the actuators whose force is linear in
their ctrl there), and
every element of the MJCF that contributes, by name (:class:`HandElement`).

Nothing here models anything: it reads what MuJoCo computes, so that graspkit's model of the
hand (its actuation chain) can be checked against it (:mod:`graspkit.scene.hand_check`) or
built from it (``stiffness.kq = "mujoco"``).
"""

from __future__ import annotations

import copy
from contextlib import contextmanager
from dataclasses import dataclass

import mujoco
import numpy as np

from .detection import CCD_ITERATIONS, CCD_TOLERANCE
from .hand_terms import actuator_moments, actuator_stiffness, dry_friction_rows, efc_jacobian, object_contact_rows, springs
from .mjcf import mj_name, subtree

__all__ = ["HandElement", "HandForces", "hand_forces", "model_hand_forces", "hand_elements", "source_hand_joints", "STEP"]

_OBJ = mujoco.mjtObj
_C = mujoco.mjtConstraint
#: the central-difference step of the linearization [rad, or m for slides]: well inside the
#: width of MuJoCo's default impedance curve (solimp width 1e-3), well above rounding
STEP = 1e-6
#: kinds of element, in report order
KINDS = ("actuator", "joint_spring", "tendon_spring", "gravity", "gravity_compensation", "equality", "joint_limit",
         "tendon_limit", "contact", "dry_friction")
_WHAT = {
    "actuator": "actuator", "joint_spring": "joint spring", "tendon_spring": "tendon spring", "gravity": "gravity",
    "gravity_compensation": "gravity compensation", "equality": "equality", "joint_limit": "joint limit (active)",
    "tendon_limit": "tendon limit (active)", "contact": "contact between hand links or with the world",
    "dry_friction": "dry friction (frictionloss)",
}


@dataclass(frozen=True)
class HandElement:
    """One element of the MJCF that acts on the hand at the reference.

    ``key`` is how a spec names it (``"equality:E_index32_cpl"``, ``"tendon_limit:T_FFJ1c"``,
    ``"contact:geom_a/geom_b"``, ...); ``force`` [N m or N] is the norm of its generalized force
    on the hand dofs at the reference, ``stiffness`` the spectral norm of its share of K (0 where
    the linearization was not computed, :func:`hand_elements`)."""

    kind: str
    name: str
    force: float
    stiffness: float = 0.0
    #: whether its force at rest changes with the configuration (False: a motor's constant push,
    #: dry friction), i.e. whether a linear model of the hand must hold it
    stiff: bool = True

    @property
    def key(self) -> str:
        return f"{self.kind}:{self.name}" if self.kind not in ("gravity", "gravity_compensation") else self.kind

    def describe(self) -> str:
        return f"{_WHAT[self.kind]} {self.name!r}" if self.kind not in ("gravity", "gravity_compensation") else _WHAT[self.kind]


@dataclass(frozen=True)
class HandForces:
    """MuJoCo's static forces on the hand at the reference, linearized.

    ``tau0`` (#q,) the generalized force on the hand dofs (q order), ``K`` (#q, #q) = -d tau/dq,
    ``B`` (#q, nu) = d tau/dx over the actuators' inputs (``inputs`` names them: ``ctrl`` or
    ``act``), ``error`` the step-doubling estimate of K's error relative to its norm,
    ``elements`` what contributes, ``parts`` each element's share of K by key, ``kinks`` the
    one-sided elements at their boundary."""

    tau0: np.ndarray
    K: np.ndarray
    B: np.ndarray
    inputs: tuple[str, ...]
    step: float
    error: float
    elements: tuple[HandElement, ...]
    parts: dict
    #: limits and contacts that switch on or off within the step: at the boundary of their
    #: one-sided force, where MuJoCo's stiffness differs by side and K is the mean of the two
    kinks: tuple[str, ...] = ()

    @property
    def asymmetry(self) -> float:
        """||K - K^T|| / ||K|| (spectral norms): 0 for a conservative force field."""
        n = float(np.linalg.norm(self.K, 2))
        return float(np.linalg.norm(self.K - self.K.T, 2)) / n if n > 0 else 0.0


def source_hand_joints(scene) -> list[int]:
    """The source model's ids of the scene's hand joints (q order)."""
    m, am = scene.source_model, scene.model
    obj_tree = subtree(m, scene.object_body)
    source = [j for j in range(m.njnt) if m.jnt_bodyid[j] not in obj_tree]
    analysis = [j for j in range(am.njnt) if j not in scene.chain_joints]
    mapping = dict(zip(analysis, source))
    return [mapping[j] for j in scene.hand_joints]


class _Evaluator:
    """Evaluates tau(q, x) on a private copy of ``d`` (the reference state of ``m``; or ``d``'s state
    in the data ``scratch``) for the hinge and slide ``joints`` (ids, q order); contacts touching
    ``object_bodies`` are left out.

    Each call sets qpos and the inputs, zeroes qvel, and runs ``mj_fwdPosition`` (kinematics,
    collisions, constraint rows with their impedance and D), ``mj_fwdVelocity`` (aref, passive
    forces, qfrc_bias = gravity at rest) and ``mj_fwdActuation``: no constraint solve, no step."""

    def __init__(self, m, d, joints, object_bodies=frozenset(), scratch=None):
        self.m = m
        if scratch is None:
            self.d = copy.copy(d)
        else:  # a data of m's to reuse (allocating one costs about a millisecond): d's state into it
            self.d = scratch
            state = np.zeros(mujoco.mj_stateSize(m, _STATE))
            mujoco.mj_getState(m, d, state, _STATE)
            mujoco.mj_setState(m, scratch, state, _STATE)
        self.d.qvel[:] = 0.0
        self.qpos0 = np.array(d.qpos)
        self.ctrl0 = np.array(d.ctrl)
        self.act0 = np.array(d.act)
        self.qadr = np.array([m.jnt_qposadr[j] for j in joints], dtype=int)
        self.dofs = np.array([m.jnt_dofadr[j] for j in joints], dtype=int)
        self.is_object = np.zeros(m.nbody, dtype=bool)
        self.is_object[list(object_bodies)] = True
        self.actuator_keys = [f"actuator:{mj_name(m, _OBJ.mjOBJ_ACTUATOR, a, 'actuator')}" for a in range(m.nu)]
        #: the input of every actuator: its activation where it has one, else its ctrl
        self.act_of = np.full(m.nu, -1, dtype=int)
        for a in range(m.nu):
            if m.actuator_actnum[a] > 0:
                self.act_of[a] = m.actuator_actadr[a] + m.actuator_actnum[a] - 1
        self.inputs = tuple("act" if i >= 0 else "ctrl" for i in self.act_of)

    def set(self, dq=None, dx=None) -> None:
        m, d = self.m, self.d
        d.qpos[:] = self.qpos0
        if dq is not None:
            d.qpos[self.qadr] += dq
        d.ctrl[:] = self.ctrl0
        d.act[:] = self.act0
        if dx is not None:
            plain = self.act_of < 0
            d.ctrl[plain] += dx[plain]
            d.act[self.act_of[~plain]] += dx[~plain]
        d.qvel[:] = 0.0
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        mujoco.mj_fwdActuation(m, d)

    def row_forces(self) -> np.ndarray:
        """f = D aref per constraint row at rest, one-sided rows clipped at 0, the object's
        contacts left out. Friction rows (dry friction, contact friction) have aref = -B v = 0."""
        d = self.d
        types = np.asarray(d.efc_type)
        f = np.asarray(d.efc_D) * np.asarray(d.efc_aref)
        f = np.where(types == int(_C.mjCNSTR_EQUALITY), f, np.maximum(f, 0.0))
        f[~self._rows()] = 0.0
        return f

    def _rows(self) -> np.ndarray:
        """Which constraint rows are the hand's: not dry friction, not a contact on the object."""
        return ~dry_friction_rows(self.d) & ~object_contact_rows(self.m, self.d, self.is_object)

    def generalized(self, f: np.ndarray) -> np.ndarray:
        out = np.zeros(self.m.nv)
        if f.size:
            mujoco.mj_mulJacTVec(self.m, self.d, out, f)
        return out

    def groups(self) -> dict[str, np.ndarray]:
        """Each element's generalized force on every dof (nv,), by key (see :class:`HandElement`)."""
        m, d = self.m, self.d
        out: dict[str, np.ndarray] = {}
        moment = actuator_moments(m, d)
        for a in range(m.nu):
            out[self.actuator_keys[a]] = moment[a] * d.actuator_force[a]
        out.update(springs(m, d))
        out["gravity"] = -np.asarray(d.qfrc_bias)  # at rest: gravity alone
        if np.any(d.qfrc_gravcomp):
            out["gravity_compensation"] = np.array(d.qfrc_gravcomp)
        keys = self.row_keys()
        if keys:
            J = efc_jacobian(m, d)
            f = self.row_forces()
            for key, rows in keys.items():
                out[key] = J[rows].T @ f[rows]
        return out

    def row_keys(self) -> dict[str, np.ndarray]:
        """The constraint rows by element key: equalities, active limits, and the contacts not
        on the object (friction rows included, and rows whose force at rest is 0)."""
        d = self.d
        keep = np.flatnonzero(self._rows())
        if not keep.size:
            return {}
        types, ids = np.asarray(d.efc_type)[keep], np.asarray(d.efc_id)[keep]
        contact = types >= int(_C.mjCNSTR_CONTACT_FRICTIONLESS)
        pairs = np.sort(np.asarray(d.contact.geom)[ids[contact]], axis=1) if np.any(contact) else np.zeros((0, 2), int)
        labels = np.zeros(keep.size, dtype=object)
        labels[~contact] = [self._row_key(int(k), int(i)) for k, i in zip(types[~contact], ids[~contact])]
        labels[contact] = [self._contact_key(int(a), int(b)) for a, b in pairs]
        out: dict[str, list] = {}
        for row, label in zip(keep, labels):
            out.setdefault(label, []).append(int(row))
        return {k: np.asarray(v) for k, v in out.items()}

    def reach(self) -> dict[str, bool]:
        """Per constraint element and actuator: whether it acts on a hand dof at all (its
        Jacobian, or moment arm, is non-zero there)."""
        out = {}
        keys = self.row_keys()
        if keys:
            J = efc_jacobian(self.m, self.d)[:, self.dofs]
            out = {key: bool(np.any(J[rows])) for key, rows in keys.items()}
        moment = actuator_moments(self.m, self.d)
        for a in range(self.m.nu):
            out[self.actuator_keys[a]] = bool(np.any(moment[a, self.dofs]))
        return out

    def _row_key(self, kind: int, i: int) -> str:
        m = self.m
        if kind == _C.mjCNSTR_EQUALITY:
            return f"equality:{mj_name(m, _OBJ.mjOBJ_EQUALITY, i, 'equality')}"
        if kind == _C.mjCNSTR_LIMIT_JOINT:
            return f"joint_limit:{mj_name(m, _OBJ.mjOBJ_JOINT, i, 'joint')}"
        return f"tendon_limit:{mj_name(m, _OBJ.mjOBJ_TENDON, i, 'tendon')}"

    def _contact_key(self, g1: int, g2: int) -> str:
        m = self.m
        return f"contact:{mj_name(m, _OBJ.mjOBJ_GEOM, g1, 'geom')}/{mj_name(m, _OBJ.mjOBJ_GEOM, g2, 'geom')}"

    def total(self) -> np.ndarray:
        """tau on the hand dofs: every force of :meth:`groups`, summed (without the per-element split)."""
        d = self.d
        tau = np.asarray(d.qfrc_actuator) + np.asarray(d.qfrc_passive) - np.asarray(d.qfrc_bias)
        f = self.row_forces()
        self.pushing = self._one_sided(f)
        return (tau + self.generalized(f))[self.dofs]

    def _one_sided(self, f: np.ndarray) -> frozenset:
        """The one-sided elements (limits, contacts) that push (f > 0) in this evaluation, by key."""
        d = self.d
        rows = np.flatnonzero((f > 0) & (np.asarray(d.efc_type) != int(_C.mjCNSTR_EQUALITY)))
        if not rows.size:
            return frozenset()
        types, ids = np.asarray(d.efc_type)[rows], np.asarray(d.efc_id)[rows]
        contact = types >= int(_C.mjCNSTR_CONTACT_FRICTIONLESS)
        out = {self._row_key(int(t), int(i)) for t, i in zip(types[~contact], ids[~contact])}
        if np.any(contact):
            out |= {self._contact_key(int(a), int(b)) for a, b in np.sort(np.asarray(d.contact.geom)[ids[contact]], axis=1)}
        return frozenset(out)


#: the state an evaluator takes from the reference data
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _scene_evaluator(scene, scratch=None) -> _Evaluator:
    return _Evaluator(scene.source_model, scene.source_data, source_hand_joints(scene),
                      subtree(scene.source_model, scene.object_body), scratch)


@contextmanager
def _tight_collider(m):
    """MuJoCo's convex collider at the tight tolerance of graspkit's contact detection while the
    differences run (at its default 1e-6 a mesh contact's distance is noise at their step)."""
    saved = float(m.opt.ccd_tolerance), int(m.opt.ccd_iterations)
    m.opt.ccd_tolerance = min(saved[0], CCD_TOLERANCE * float(m.stat.extent))
    m.opt.ccd_iterations = max(saved[1], CCD_ITERATIONS)
    try:
        yield
    finally:
        m.opt.ccd_tolerance, m.opt.ccd_iterations = saved


def hand_elements(scene, *, scratch=None) -> tuple[HandElement, ...]:
    """What MuJoCo applies to the hand at the reference (no linearization: one evaluation);
    ``scratch``, a data of the scene's source model to evaluate in."""
    ev = _scene_evaluator(scene, scratch)
    ev.set()
    return _elements(ev, ev.groups(), {})


def _elements(ev: _Evaluator, groups: dict, stiffness: dict) -> tuple[HandElement, ...]:
    m = ev.m
    reach = ev.reach()
    out = []
    for key in dict.fromkeys([*groups, *reach]):
        kind, _, name = key.partition(":")
        g = groups.get(key)
        force = float(np.linalg.norm(g[ev.dofs])) if g is not None else 0.0
        k = float(stiffness.get(key, 0.0))
        if not reach.get(key, force > 0 or k > 0):
            continue
        stiff = actuator_stiffness(m, name, force) if kind == "actuator" else True
        out.append(HandElement(kind, name or kind, force, k, stiff))
    if np.any(m.dof_frictionloss[ev.dofs] > 0):
        joints = [mj_name(m, _OBJ.mjOBJ_JOINT, int(m.dof_jntid[v]), "joint") for v in ev.dofs if m.dof_frictionloss[v] > 0]
        out.append(HandElement("dry_friction", ", ".join(joints), 0.0, 0.0, False))
    order = {k: i for i, k in enumerate(KINDS)}
    return tuple(sorted(out, key=lambda e: order[e.kind]))


def hand_forces(scene, *, step: float = STEP, parts: bool = True, scratch=None) -> HandForces:
    """MuJoCo's static forces on the hand at the scene's reference (its source model, the MJCF as
    written), linearized by central differences over the hand joints and the actuators' inputs
    (see the module's docstring). Without ``parts`` each element's share of K is not computed
    (``HandForces.parts`` empty, every element's stiffness 0): K and B at a quarter of the cost."""
    with _tight_collider(scene.source_model):
        return _linearize(_scene_evaluator(scene, scratch), step, parts)


def model_hand_forces(m: mujoco.MjModel, d: mujoco.MjData, joints, *, object_bodies=(), step: float = STEP) -> HandForces:
    """:func:`hand_forces` for any model ``m`` at the state ``d`` (its qvel is taken as 0) over the
    hinge and slide ``joints`` (ids, in the order of tau), leaving out the contacts that touch
    ``object_bodies`` (ids)."""
    with _tight_collider(m):
        return _linearize(_Evaluator(m, d, [int(j) for j in joints], {int(b) for b in object_bodies}), step, True)


def _linear_inputs(ev: _Evaluator, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The actuators whose force is exactly linear in their ctrl near the reference (a fixed gain,
    no activation dynamics, ctrl and force inside their ranges by more than the step), and for
    them d tau/dctrl = moment * gain, without differences. Returns (mask (nu,), B (#q, nu))."""
    m, d = ev.m, ev.d
    ev.set()
    moment = actuator_moments(m, d)[:, ev.dofs]
    gain = m.actuator_gainprm[:, 0]
    exact = (np.asarray(m.actuator_gaintype) == int(mujoco.mjtGain.mjGAIN_FIXED)) & (ev.act_of < 0)
    ctrl, force = np.asarray(d.ctrl), np.asarray(d.actuator_force)
    low, high = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    clamped = _limited(m.actuator_ctrllimited, m.opt.disableflags, mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
    exact &= ~clamped | ((ctrl > low + 2 * step) & (ctrl < high - 2 * step))
    flow, fhigh = m.actuator_forcerange[:, 0], m.actuator_forcerange[:, 1]
    margin = 2 * step * np.abs(gain)
    exact &= (m.actuator_forcelimited == 0) | ((force > flow + margin) & (force < fhigh - margin))
    return exact, (moment * gain[:, None]).T


def _limited(flags, disableflags, bit) -> np.ndarray:
    """MuJoCo's limited attribute (0 false, 1 true, 2 auto: true here, the compiler resolved it)
    unless the limits are disabled by ``bit``."""
    if int(disableflags) & int(bit):
        return np.zeros(len(flags), dtype=bool)
    return np.asarray(flags) != 0


def _linearize(ev: _Evaluator, step: float, with_parts: bool) -> HandForces:
    ev.set()
    groups0 = ev.groups()
    tau0 = ev.total()
    nq, nu = ev.dofs.size, ev.m.nu

    kinks: set[str] = set()  # one-sided elements that switch on or off within the differences' span

    def jacobian(n, setter, with_parts=False, columns=None):
        K, K2 = np.zeros((nq, n)), np.zeros((nq, n))
        parts: dict[str, np.ndarray] = {}
        for k in (range(n) if columns is None else columns):
            cols = []
            for h in (step, 2 * step):
                e = np.zeros(n)
                e[k] = h
                split = with_parts and h == step
                setter(e)
                plus_groups, plus, pushing = (ev.groups() if split else None), ev.total(), ev.pushing
                setter(-e)
                minus_groups, minus = (ev.groups() if split else None), ev.total()
                kinks.update(pushing ^ ev.pushing)
                cols.append((plus - minus) / (2 * h))
                if split:
                    for key in set(plus_groups) | set(minus_groups):
                        zero = np.zeros(ev.m.nv)
                        col = (plus_groups.get(key, zero) - minus_groups.get(key, zero))[ev.dofs] / (2 * h)
                        if np.any(col):
                            parts.setdefault(key, np.zeros((nq, n)))[:, k] = col
            K[:, k], K2[:, k] = cols
        return K, K2, parts

    dK, dK2, parts = jacobian(nq, lambda e: ev.set(dq=e), with_parts)
    exact, B_exact = _linear_inputs(ev, step)
    B, B2, _ = jacobian(nu, lambda e: ev.set(dx=e), columns=np.flatnonzero(~exact))
    ev.set()
    K = -(4.0 * dK - dK2) / 3.0  # Richardson: the O(h^2) terms cancel
    B = np.where(exact, B_exact, (4.0 * B - B2) / 3.0)
    norm = float(np.linalg.norm(K, 2))
    error = float(np.linalg.norm(dK - dK2, 2)) / (3.0 * norm) if norm > 0 else 0.0  # the step-h estimate's
    stiffness = {key: float(np.linalg.norm(p, 2)) for key, p in parts.items()}
    elements = _elements(ev, groups0, stiffness)
    return HandForces(tau0, K, B, ev.inputs, step, error, elements, {k: -p for k, p in parts.items()},
                      tuple(sorted(kinks)))
