"""Actuation couplings an MJCF defines natively, read as graspkit actuation parts.

- **Position-actuated fixed tendons** (a ``<fixed>`` tendon over hand joints driven by a
  ``<position>`` actuator, i.e. gain kp and bias -kp on the tendon length) make an adaptive
  synergy: each tendon is a row of R (its joint coefficients), its actuator's kp gear^2 the
  series stiffness K_t, and the joints' ``stiffness`` the return springs K_e.
- **Joint equality couplings** (``<equality><joint joint1 joint2 polycoef>``, MuJoCo's
  ``y - y0 = a0 + a1 (x - x0) + ... + a4 (x - x0)^4`` with y0, x0 the joints' qpos0) make a
  hard synergy on rigid joints: every hand joint that is not a ``joint1`` is a synergy (its
  own displacement), and each ``joint1`` follows its ``joint2`` through the polynomial. The
  polynomial is the synergy map psi, so a non-linear polycoef is a configuration-dependent
  synergy (Sigma != 0). Position actuators on the synergy joints give K_sigma (a compliant
  synergy after the hard one).

:func:`mjcf_coupling` returns None when the MJCF defines neither; a spec's ``[actuation]``,
``[synergy]``, ``[tendon]`` and ``[stiffness]`` override what it reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..errors import SceneError
from ..model.synergy import SynergyMap

__all__ = ["Coupling", "mjcf_coupling", "position_kps", "actuated_tendons"]


@dataclass(frozen=True)
class Coupling:
    """What an MJCF's couplings give: the chain, its matrices and where they came from."""

    parts: tuple[str, ...]
    source: str
    names: tuple[str, ...]  # the tendons, or the synergy (master) joints
    R: np.ndarray | None = None
    Kt: np.ndarray | None = None
    Ke: np.ndarray | None = None
    synergy: SynergyMap | None = None
    Ks: np.ndarray | None = None
    notes: tuple[str, ...] = field(default=())


def position_kps(m: mujoco.MjModel, trntype: int) -> np.ndarray:
    """The summed stiffness kp gear^2 of the position actuators (gain kp, bias -kp) on every
    joint (``mjTRN_JOINT``: shape (njnt,)) or tendon (``mjTRN_TENDON``: (ntendon,)); 0 where
    there are none."""
    gain, gear = m.actuator_gainprm[:, 0], m.actuator_gear[:, 0]
    bias = m.actuator_biasprm[:, 1]
    position = ((m.actuator_trntype == trntype) & (m.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE)
                & (gain > 0) & (np.abs(bias + gain) <= 1e-8 + 1e-5 * gain))  # bias = -gain (numpy's isclose)
    out = np.zeros(m.ntendon if trntype == mujoco.mjtTrn.mjTRN_TENDON else m.njnt)
    np.add.at(out, m.actuator_trnid[position, 0], gain[position] * gear[position] ** 2)
    return out


def _name(m, obj, i) -> str:
    return mujoco.mj_id2name(m, obj, i) or f"{obj.name[6:].lower()}{i}"


def mjcf_coupling(m: mujoco.MjModel, hand_joints, qpos_ref, *, where: str = "") -> Coupling | None:
    """The coupling the model ``m`` defines over ``hand_joints`` (joint ids, q order) at
    ``qpos_ref`` (the model's qpos), or None; ``where`` prefixes error messages."""
    hand = [int(j) for j in hand_joints]
    col = {j: i for i, j in enumerate(hand)}
    tendons = actuated_tendons(m, col, where)
    couplings = _joint_couplings(m, col, where)
    if tendons and couplings:
        raise SceneError(
            f"{where}the MJCF couples hand joints both by actuated tendons and by joint equalities; graspkit reads "
            "one kind: state [actuation] parts and the matrices in the spec"
        )
    if tendons:
        return _adaptive(m, hand, col, tendons, where)
    if couplings:
        return _rigid(m, hand, col, couplings, qpos_ref, where)
    return None


def actuated_tendons(m, col, where) -> list[tuple[int, np.ndarray, float]]:
    """(tendon, its row of R over the hand joints ``col`` {joint: column}, its kp gear^2) for
    every position-actuated tendon; a tendon that is not fixed, or spans a joint not in ``col``,
    is an error naming it (``where`` prefixes it)."""
    out = []
    kps = position_kps(m, mujoco.mjtTrn.mjTRN_TENDON)
    for t in range(m.ntendon):
        kp = float(kps[t])
        if kp <= 0:
            continue
        adr, num = m.tendon_adr[t], m.tendon_num[t]
        row = np.zeros(len(col))
        for k in range(adr, adr + num):
            joint = int(m.wrap_objid[k])
            if m.wrap_type[k] != mujoco.mjtWrap.mjWRAP_JOINT:
                raise SceneError(
                    f"{where}tendon {_name(m, mujoco.mjtObj.mjOBJ_TENDON, t)!r} is actuated but is not a fixed tendon "
                    "(it wraps sites or geoms); graspkit reads fixed tendons only: give [tendon] R in the spec"
                )
            if joint not in col:
                raise SceneError(
                    f"{where}tendon {_name(m, mujoco.mjtObj.mjOBJ_TENDON, t)!r} spans joint "
                    f"{_name(m, mujoco.mjtObj.mjOBJ_JOINT, joint)!r}, which is not a hand joint"
                )
            row[col[joint]] += float(m.wrap_prm[k])
        out.append((t, row, kp))
    return out


def _adaptive(m, hand, col, tendons, where) -> Coupling:
    joint_kp = position_kps(m, mujoco.mjtTrn.mjTRN_JOINT)
    own = [_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in hand if joint_kp[j] > 0]
    if own:
        raise SceneError(
            f"{where}hand joint(s) {', '.join(own)} have position actuators of their own besides the actuated tendons; "
            "graspkit cannot read that chain from the MJCF: state [actuation] parts in the spec"
        )
    R = np.array([row for _, row, _ in tendons])
    Kt = np.diag([kp for _, _, kp in tendons])
    Ke = np.diag([float(m.jnt_stiffness[j]) for j in hand])
    names = tuple(_name(m, mujoco.mjtObj.mjOBJ_TENDON, t) for t, _, _ in tendons)
    return Coupling(
        ("adaptive_synergy",), f"the MJCF's position-actuated fixed tendons {', '.join(names)}", names,
        R=R, Kt=Kt, Ke=Ke,
    )


def _joint_couplings(m, col, where) -> dict[int, tuple[int | None, np.ndarray]]:
    out = {}
    for e in range(m.neq):
        if m.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT or not m.eq_active0[e]:
            continue
        j1, j2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
        if j1 not in col:
            continue
        if j2 >= 0 and j2 not in col:
            raise SceneError(
                f"{where}equality {_name(m, mujoco.mjtObj.mjOBJ_EQUALITY, e)!r} couples hand joint "
                f"{_name(m, mujoco.mjtObj.mjOBJ_JOINT, j1)!r} to {_name(m, mujoco.mjtObj.mjOBJ_JOINT, j2)!r}, "
                "which is not a hand joint"
            )
        if j1 in out:
            raise SceneError(f"{where}hand joint {_name(m, mujoco.mjtObj.mjOBJ_JOINT, j1)!r} is joint1 of two equalities")
        out[j1] = (j2 if j2 >= 0 else None, np.array(m.eq_data[e, :5], dtype=float))
    for j1, (j2, _) in out.items():
        if j2 in out:
            raise SceneError(
                f"{where}joint {_name(m, mujoco.mjtObj.mjOBJ_JOINT, j1)!r} follows "
                f"{_name(m, mujoco.mjtObj.mjOBJ_JOINT, j2)!r}, which follows another joint; graspkit reads one level "
                "of joint couplings (joint2 must be free)"
            )
    return out


def _rigid(m, hand, col, couplings, qpos_ref, where) -> Coupling:
    masters = [j for j in hand if j not in couplings]
    if not masters:
        raise SceneError(f"{where}every hand joint follows another through a joint equality; no synergy is left")
    k_of = {j: k for k, j in enumerate(masters)}
    nq, ns = len(hand), len(masters)
    qadr = m.jnt_qposadr
    # each follower: (row, synergy index or None, polynomial in x - x0, x_ref - x0)
    followers = []
    for j1, (j2, poly) in couplings.items():
        if j2 is None:
            followers.append((col[j1], None, poly, 0.0))
        else:
            followers.append((col[j1], k_of[j2], poly, float(qpos_ref[qadr[j2]] - m.qpos0[qadr[j2]])))
    value = np.polynomial.polynomial.polyval
    deriv = np.polynomial.polynomial.polyder

    def S(dsigma):
        out = np.zeros((nq, ns))
        for j, k in k_of.items():
            out[col[j], k] = 1.0
        for row, k, poly, x in followers:
            if k is not None:
                out[row, k] = value(x + dsigma[k], deriv(poly))
        return out

    def dS(dsigma):
        out = np.zeros((nq, ns, ns))
        for row, k, poly, x in followers:
            if k is not None:
                out[row, k, k] = value(x + dsigma[k], deriv(poly, 2))
        return out

    def psi(dsigma):
        out = np.zeros(nq)
        for j, k in k_of.items():
            out[col[j]] = dsigma[k]
        for row, k, poly, x in followers:
            if k is not None:
                out[row] = value(x + dsigma[k], poly) - value(x, poly)
        return out

    notes = []
    joint_kp = position_kps(m, mujoco.mjtTrn.mjTRN_JOINT)
    kps = joint_kp[np.asarray(masters, dtype=int)]
    driven = [_name(m, mujoco.mjtObj.mjOBJ_JOINT, hand[row]) for row, *_ in followers if joint_kp[hand[row]] > 0]
    if driven:
        raise SceneError(
            f"{where}joint(s) {', '.join(driven)} follow other joints through equalities and have position actuators "
            "of their own; graspkit cannot read that chain from the MJCF: state [actuation] parts in the spec"
        )
    stiff = [_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in hand if m.jnt_stiffness[j] > 0]
    if stiff:
        notes.append(f"joint stiffness of {', '.join(stiff)} is not part of the hard-synergy chain and is ignored")
    names = tuple(_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in masters)
    eqs = ", ".join(_name(m, mujoco.mjtObj.mjOBJ_JOINT, hand[row]) for row, *_ in followers)
    return Coupling(
        ("hard_synergy", "compliant_synergy"), f"the MJCF's joint equality couplings (followers {eqs})", names,
        synergy=SynergyMap(S, ns, derivative=dS, map=psi, name="the MJCF's joint couplings"),
        Ks=np.diag(kps) if np.all(kps > 0) else None,
        notes=tuple(notes),
    )
