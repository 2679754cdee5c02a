"""graspkit's model of the hand against the forces MuJoCo applies to it.

Two questions, asked of every spec:

- **What does MuJoCo apply that the model does not hold?** :func:`unmodelled` sorts the
  elements of :func:`graspkit.scene.hand_forces.hand_elements` into those the actuation chain
  reads (position actuators' kp and joint springs as K_q or K_e, tendon actuators as K_t, joint
  equality couplings as a hard synergy; or everything, with ``stiffness.kq = "mujoco"``) and those
  it does not (tendon and weld/connect equalities, active joint and tendon limits, tendon
  springs, contacts between hand links, actuators whose force changes with the configuration in
  another way). :func:`refuse_unmodelled` makes the second kind an error that names them, unless
  the spec's ``leave_out`` lists them; gravity on the hand and dry friction are never refused
  (their share is reported).
- **How far is the model's hand stiffness from MuJoCo's?** :func:`check_hand` compares the
  chain's joint compliance C (:func:`graspkit.algebra.joint_compliance.joint_compliance`) with
  MuJoCo's K = -d tau/dq (:func:`~graspkit.scene.hand_forces.hand_forces`): the largest relative
  difference of the stiffness along any joint direction (generalized eigenvalues of K C), the
  grasp compliance the model predicts against the one a hand with MuJoCo's K would give (same
  G, J, K_c and preload terms), and how well MuJoCo's hand forces balance J^T fc at the reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..algebra.canonical import canonical_form
from ..algebra.fgm import assemble_fgm
from ..algebra.joint_compliance import compliance_mismatch, joint_compliance
from ..errors import GraspkitError, SpecError
from ..model.actuation import actuation
from ..model.grasp_model import GraspModel
from .couplings import position_kps
from .hand_forces import HandElement, HandForces, hand_forces, source_hand_joints

__all__ = ["HandCheck", "check_hand", "unmodelled", "refuse_unmodelled", "THRESHOLD", "NEVER_REFUSED"]

#: above this relative difference, analyze warns that the model is not the hand MuJoCo simulates
THRESHOLD = 0.05
#: element kinds reported but never refused: the model leaves them out by design
NEVER_REFUSED = ("gravity", "gravity_compensation", "dry_friction")
#: the order a refusal names what the model does not hold: couplings first, the hand's own actuators last
_REFUSAL_ORDER = ("equality", "tendon_limit", "joint_limit", "contact", "tendon_spring", "joint_spring", "actuator")


def unmodelled(scene, elements, sources: dict, parts) -> list[HandElement]:
    """The elements (stiff ones, acting on the hand) that the chain ``parts`` with its matrices
    from ``sources`` (``Grasp.sources``) does not hold."""
    if str(sources.get("Kq", "")).startswith("from MuJoCo"):
        return []
    m = scene.source_model
    hand = source_hand_joints(scene)
    joint_kp = position_kps(m, mujoco.mjtTrn.mjTRN_JOINT)
    tendon_kp = position_kps(m, mujoco.mjtTrn.mjTRN_TENDON)
    couplings_read = "joint equality couplings" in str(sources.get("S", ""))
    masters = set()
    if couplings_read and "Ks" in sources:  # the synergy joints of rigid couplings: K_sigma holds their actuators
        followers = {int(m.eq_obj1id[e]) for e in range(m.neq)
                     if int(m.eq_type[e]) == int(mujoco.mjtEq.mjEQ_JOINT) and m.eq_active0[e]}
        masters = set(hand) - followers
    out = []
    for e in elements:
        if not e.stiff or e.kind in NEVER_REFUSED:
            continue
        if e.kind == "actuator":
            a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, e.name)
            target = int(m.actuator_trnid[a, 0])
            trn = int(m.actuator_trntype[a])
            if trn == int(mujoco.mjtTrn.mjTRN_JOINT) and target in hand and joint_kp[target] > 0 and (
                    ("Kq" in sources and "compliant_joints" in parts) or target in masters):
                if _only_position_stiffness(m, a):
                    continue
            if trn == int(mujoco.mjtTrn.mjTRN_TENDON) and tendon_kp[target] > 0 and "Kt" in sources:
                if _only_position_stiffness(m, a):
                    continue
        elif e.kind == "joint_spring":
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, e.name)
            if j in hand and ("Ke" in sources and sources["Ke"] != "zero (no return springs)" or "Kq" in sources):
                continue
        elif e.kind == "equality" and couplings_read:
            q = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, e.name)
            if q >= 0 and int(m.eq_type[q]) == int(mujoco.mjtEq.mjEQ_JOINT):
                continue
        out.append(e)
    return out


def _only_position_stiffness(m, a: int) -> bool:
    """A fixed gain with an affine bias whose only configuration term is -kp (what
    :func:`~graspkit.scene.couplings.position_kps` reads)."""
    return (int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED) and m.actuator_gainprm[a, 1] == 0
            and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE))


def refuse_unmodelled(spec, elements, missing: list[HandElement], m=None) -> list[HandElement]:
    """Raise a :class:`SpecError` naming what MuJoCo applies and the model does not hold (and is
    not in ``spec.leave_out``); a ``leave_out`` key that names no element of the MJCF (``m``; of
    ``elements`` without it) is an error too, one that is merely inactive here (a contact, a limit,
    at another configuration of a batch) is not. Returns the elements left out."""
    keys = {e.key for e in elements}
    unknown = [k for k in spec.leave_out if k not in keys and (m is None or not _names_an_element(m, k))]
    if unknown:
        valid = ", ".join(sorted(keys)) or "none"
        raise SpecError(f"{spec.path}: leave_out names {', '.join(map(repr, unknown))}, which is no element of the MJCF "
                        f"that can act on the hand; the elements acting at the reference are {valid}")
    left = [e for e in missing if e.key in spec.leave_out]
    refused = sorted((e for e in missing if e.key not in spec.leave_out), key=lambda e: _REFUSAL_ORDER.index(e.kind))
    if refused:
        shown = "; ".join(e.describe() for e in refused[:6]) + (f"; and {len(refused) - 6} more" if len(refused) > 6 else "")
        keys = ", ".join(f'"{e.key}"' for e in refused)
        raise SpecError(
            f"{spec.path}: MuJoCo applies to the hand what graspkit's model of it does not hold: {shown}. Give "
            "stiffness.kq = \"mujoco\" to take the hand's stiffness from MuJoCo's own forces (every element), or list "
            f"them in leave_out = [{keys}] (the analysis is then not of the hand MuJoCo simulates; reports list them)")
    return left


#: leave_out kinds -> the MuJoCo object their name is of
_KIND_OBJECTS = {"equality": mujoco.mjtObj.mjOBJ_EQUALITY, "joint_limit": mujoco.mjtObj.mjOBJ_JOINT,
                 "joint_spring": mujoco.mjtObj.mjOBJ_JOINT, "tendon_limit": mujoco.mjtObj.mjOBJ_TENDON,
                 "tendon_spring": mujoco.mjtObj.mjOBJ_TENDON, "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR}


def _names_an_element(m, key: str) -> bool:
    kind, _, name = key.partition(":")
    if kind == "contact":
        geoms = name.split("/")
        return len(geoms) == 2 and all(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) >= 0 for g in geoms)
    return kind in _KIND_OBJECTS and mujoco.mj_name2id(m, _KIND_OBJECTS[kind], name) >= 0


@dataclass(frozen=True)
class HandCheck:
    """graspkit's hand against MuJoCo's: see the module's docstring. The relative differences
    are of the grasp compliance C_g (``grasp``), of the contact-force transmission W_f
    (``transmission``: dfc per dw), both against the same grasp with MuJoCo's hand stiffness,
    and of the hand's balance at the reference (``balance``); ``joints`` is the largest relative
    difference of the joints' stiffness along any direction (``joint`` the joint most in it),
    reported beside them (a direction the contacts do not load can differ without consequence)."""

    joints: float
    joint: str
    grasp: float | None
    transmission: float | None
    balance: float
    unbalanced: str
    forces: HandForces
    level: str
    left_out: tuple[HandElement, ...]
    notes: tuple[str, ...] = ()

    @property
    def difference(self) -> float:
        return max(self.grasp or 0.0, self.transmission or 0.0, self.balance)

    @property
    def agrees(self) -> bool:
        return self.difference <= THRESHOLD

    def lines(self) -> list[str]:
        def g(x):
            return "n/a" if x is None else f"{x:.2g}"
        out = [f"hand model vs MuJoCo's forces: max relative difference {self.difference:.2g} (grasp compliance "
               f"{g(self.grasp)}, contact-force transmission {g(self.transmission)}, hand balance at the reference "
               f"{self.balance:.2g}; {self.level} stiffness {g(self.joints)}, largest along {self.joint})"]
        if not self.agrees:
            big = sorted((e for e in self.forces.elements if e.stiffness > 0 and e.key in self._unheld()),
                         key=lambda e: -e.stiffness)
            what = ", ".join(f"{e.describe()} ({e.stiffness:.3g})" for e in big[:5])
            out.append(f"WARNING: graspkit's model of the hand is not the hand MuJoCo simulates (a difference above "
                       f"{THRESHOLD:g})" + (f"; MuJoCo's stiffness it leaves out comes from {what}" if what else "")
                       + (f"; MuJoCo's static forces on the hand do not balance the preload J^T fc (most at "
                          f"{self.unbalanced}): the springs' springref and the actuators' ctrl set what they push "
                          "with (preload.source = \"measured\" takes MuJoCo's contact forces), and what else holds the "
                          "hand there is outside the linear model (friction between hand links, dry friction: "
                          "MuJoCo's regularized friction creeps), or the reference is not at rest"
                          if self.balance > THRESHOLD else "")
                       + ("; stiffness.kq = \"mujoco\" takes the hand's stiffness from MuJoCo's forces"
                          if max(self.grasp or 0.0, self.transmission or 0.0) > THRESHOLD else ""))
        out.extend(f"  note: {n}" for n in self.notes)
        return out

    def _unheld(self) -> set[str]:
        return {e.key for e in self.left_out} | {e.key for e in self.forces.elements if e.kind in NEVER_REFUSED}

    def to_dict(self) -> dict:
        return {
            "max_relative_difference": self.difference,
            "grasp_compliance": self.grasp,
            "contact_force_transmission": self.transmission,
            "balance": self.balance,
            "least_balanced_joint": self.unbalanced,
            "joint_stiffness": self.joints,
            "compared_level": self.level,
            "largest_along": self.joint,
            "threshold": THRESHOLD,
            "agrees": self.agrees,
            "finite_difference": {"step": self.forces.step, "error": self.forces.error},
            "elements": [{"key": e.key, "force": e.force, "stiffness": e.stiffness} for e in self.forces.elements],
            "left_out": [e.key for e in self.left_out],
            "notes": list(self.notes),
        }


#: where a chain's synergy level is graspkit's own (a controller of MuJoCo's joint references),
#: only its joints' stiffness is MuJoCo's to compare
_OWN_SYNERGY = ("from the spec", "identity (default)", "from the spec's synergy.function")


def check_hand(grasp, *, forces: HandForces | None = None) -> HandCheck:
    """Compare ``grasp``'s model of the hand with MuJoCo's forces (see the module's docstring)."""
    scene, model = grasp.scene, grasp.model
    hf = forces if forces is not None and forces.parts else hand_forces(scene)  # with each element's share
    notes = []
    K = hf.K
    parts = model.actuation.parts
    own = parts[0] == "compliant_joints" and len(parts) > 1 and (
        str(grasp.sources.get("S", "")).startswith(_OWN_SYNERGY) or "adaptive_synergy" in parts
        and grasp.sources.get("R") == "from the spec")
    level = "joint" if own else "chain"
    try:
        C = np.linalg.inv(model.Kq) if own else joint_compliance(assemble_fgm(model))
        joints, direction = compliance_mismatch(C, K)
        joint = grasp.joints[int(np.argmax(np.abs(direction)))] if direction.size else "-"
    except GraspkitError as exc:
        joints, joint = None, "-"
        notes.append(f"the model's joint compliance: {exc}")
    if own:
        notes.append(f"the {' -> '.join(parts[1:])} beyond the joints is graspkit's (the spec's synergy over the joints' "
                     "references): compared are the joints' springs K_q and the grasp with them alone")
    grasp_diff = transmission = None
    sym = 0.5 * (K + K.T)
    if np.linalg.eigvalsh(sym).min() <= 1e-12 * max(float(np.abs(sym).max()), 1e-300):
        notes.append("MuJoCo's hand stiffness is not positive definite at the reference (a joint direction held by the "
                     "contacts alone): no grasp compliance to compare")
    else:
        try:
            joints_only = actuation(["compliant_joints"])
            mine = _canonical(model, joints_only if own else model.actuation, model.Kq if own else None)
            theirs = _canonical(model, joints_only, sym)
            grasp_diff = _relative(mine.grasp_compliance, theirs.grasp_compliance)
            transmission = _relative(mine.contact_force_transmission, theirs.contact_force_transmission)
        except GraspkitError as exc:
            notes.append(f"grasp compliance not compared: {exc}")
    tau_fc = grasp.extraction.J.T @ grasp.fc
    scale = max(float(np.linalg.norm(tau_fc)), float(np.linalg.norm(hf.tau0)))
    balance = float(np.linalg.norm(hf.tau0 - tau_fc)) / scale if scale > 0 else 0.0
    unbalanced = grasp.joints[int(np.argmax(np.abs(hf.tau0 - tau_fc)))] if tau_fc.size else "-"
    if hf.asymmetry > 1e-6:
        notes.append(f"MuJoCo's hand stiffness is not symmetric (||K - K^T|| / ||K|| = {hf.asymmetry:.1e}): the grasp "
                     "compliance and force transmission compare its symmetric part (a K_q), the joint stiffness K whole")
    gravity = [e for e in hf.elements if e.kind == "gravity" and e.stiffness > 0]
    if gravity and not str(grasp.sources.get("Kq", "")).startswith("from MuJoCo"):
        notes.append(f"gravity on the hand links adds a stiffness of {gravity[0].stiffness:.3g} (norm) that graspkit's "
                     "chain does not hold")
    if hf.kinks:
        notes.append(f"{', '.join(hf.kinks)} switch on or off within the differences' step at the reference (at the "
                     "boundary of a one-sided force): MuJoCo's stiffness there differs by side, and K is the mean of the two")
    if any(e.kind == "dry_friction" for e in hf.elements):
        notes.append("dry friction (frictionloss) is 0 in the linear model: MuJoCo's regularized dry friction has no "
                     "position term, so at rest it creeps to the frictionless equilibrium")
    return HandCheck(joints, joint, grasp_diff, transmission, balance, unbalanced, hf, level, tuple(grasp.left_out),
                     tuple(notes))


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    scale = max(float(np.linalg.norm(b, 2)), float(np.linalg.norm(a, 2)))
    return float(np.linalg.norm(a - b, 2)) / scale if scale > 0 else 0.0


def _canonical(model: GraspModel, act, Kq):
    if Kq is not None:
        fields = {n: getattr(model, n) for n in ("G", "J", "Kc", "Qj", "Uj", "Ug", "Qg") if getattr(model, n, None) is not None}
        model = GraspModel(**fields, contact_sizes=model.contact_sizes, Kq=Kq, actuation=act)
    return canonical_form(assemble_fgm(model))
