"""MuJoCo's arrays, dense and by element, for :mod:`graspkit.scene.hand_forces`: the constraint
Jacobian, the actuators' moment arms, the passive springs' forces split by the joint or tendon
they belong to, which actuators' forces change with the configuration, and which constraint
rows are dry friction or a contact on the object."""

from __future__ import annotations

import mujoco
import numpy as np

from .mjcf import mj_name

__all__ = ["efc_jacobian", "actuator_moments", "springs", "actuator_stiffness", "dry_friction_rows", "object_contact_rows"]

_OBJ = mujoco.mjtObj
_C = mujoco.mjtConstraint


def dry_friction_rows(d) -> np.ndarray:
    """Mask over d's constraint rows: dry friction (``frictionloss`` of dofs and tendons)."""
    types = np.asarray(d.efc_type)
    return (types == int(_C.mjCNSTR_FRICTION_DOF)) | (types == int(_C.mjCNSTR_FRICTION_TENDON))


def object_contact_rows(m, d, is_object: np.ndarray) -> np.ndarray:
    """Mask over d's constraint rows: the rows of contacts with a geom on a body that ``is_object``
    (a mask over m's bodies) marks, their friction rows included."""
    rows = np.asarray(d.efc_type) >= int(_C.mjCNSTR_CONTACT_FRICTIONLESS)
    if np.any(rows):
        bodies = m.geom_bodyid[np.asarray(d.contact.geom)[np.asarray(d.efc_id)[rows]]]
        rows[rows] = is_object[bodies].any(axis=1)
    return rows


def efc_jacobian(m, d) -> np.ndarray:
    """The constraint Jacobian, dense (nefc, nv)."""
    if not mujoco.mj_isSparse(m):
        return np.asarray(d.efc_J)[: d.nefc * m.nv].reshape(d.nefc, m.nv)
    out = np.zeros((d.nefc, m.nv))
    mujoco.mju_sparse2dense(out, d.efc_J, d.efc_J_rownnz, d.efc_J_rowadr, d.efc_J_colind)
    return out


def actuator_moments(m, d) -> np.ndarray:
    """The actuators' moment arms, dense (nu, nv)."""
    out = np.zeros((m.nu, m.nv))
    if m.nu:
        mujoco.mju_sparse2dense(out, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
    return out


def springs(m, d) -> dict[str, np.ndarray]:
    """The passive springs' generalized forces by element (``qfrc_spring`` split): each joint's
    spring acts on its own dofs; a linear tendon spring (no stiffnesspoly, no plasticity) is
    ten_J^T (-k (L - L_spring)) outside its deadband. Where a nonlinear tendon spring shares
    dofs with joint springs, the springs stay one element named after all of them."""
    spring = np.asarray(d.qfrc_spring)
    if not np.any(spring):
        return {}
    joint_name = lambda j: mj_name(m, _OBJ.mjOBJ_JOINT, j, "joint")  # noqa: E731
    tendon_name = lambda t: mj_name(m, _OBJ.mjOBJ_TENDON, t, "tendon")  # noqa: E731
    tendons = [t for t in range(m.ntendon) if m.tendon_stiffness[t] > 0 or np.any(m.tendon_stiffnesspoly[t])]
    joints = [j for j in range(m.njnt) if m.jnt_stiffness[j] > 0 or np.any(m.jnt_stiffnesspoly[j])]
    linear = all(not np.any(m.tendon_stiffnesspoly[t]) and m.tendon_plasticadr[t] < 0 for t in tendons)
    if tendons and joints and not linear:
        names = [joint_name(j) for j in joints] + [tendon_name(t) for t in tendons]
        return {f"joint_spring:{', '.join(names)}": np.array(spring)}
    out, rest = {}, np.array(spring)
    if tendons:
        ten_J = np.zeros((m.ntendon, m.nv))
        mujoco.mju_sparse2dense(ten_J, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
        for t in tendons:
            if len(tendons) == 1 and not joints:
                f = np.array(spring)
            else:
                low, high = m.tendon_lengthspring[t]
                length = d.ten_length[t]
                stretch = length - high if length > high else (length - low if length < low else 0.0)
                f = ten_J[t] * (-m.tendon_stiffness[t] * stretch)
            out[f"tendon_spring:{tendon_name(t)}"] = f
            rest -= f
    for j in joints:
        f = np.zeros(m.nv)
        dofs = slice(m.jnt_dofadr[j], m.jnt_dofadr[j] + {0: 6, 1: 3}.get(int(m.jnt_type[j]), 1))
        f[dofs] = rest[dofs]
        out[f"joint_spring:{joint_name(j)}"] = f
    return out


def actuator_stiffness(m, name, force: float) -> bool:
    """Whether an actuator's force at rest changes with the configuration: a bias or gain that
    depends on its length, a gain or bias MuJoCo computes otherwise (muscle, user), or a moment
    arm that changes with the configuration (site, body, spatial tendon transmissions) under load."""
    a = mujoco.mj_name2id(m, _OBJ.mjOBJ_ACTUATOR, name)
    if a < 0:  # pragma: no cover - every actuator key comes from the model
        return True
    trn = mujoco.mjtTrn
    constant_arm = int(m.actuator_trntype[a]) in (int(trn.mjTRN_JOINT), int(trn.mjTRN_JOINTINPARENT)) or (
        int(m.actuator_trntype[a]) == int(trn.mjTRN_TENDON) and fixed_tendon(m, int(m.actuator_trnid[a, 0])))
    gain_fixed = int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
    bias_plain = int(m.actuator_biastype[a]) in (int(mujoco.mjtBias.mjBIAS_NONE), int(mujoco.mjtBias.mjBIAS_AFFINE))
    length_terms = bool(m.actuator_biasprm[a, 1] != 0 or m.actuator_gainprm[a, 1] != 0)
    return length_terms or not gain_fixed or not bias_plain or (not constant_arm and force > 0)


def fixed_tendon(m, t: int) -> bool:
    adr, num = m.tendon_adr[t], m.tendon_num[t]
    return all(int(m.wrap_type[k]) == int(mujoco.mjtWrap.mjWRAP_JOINT) for k in range(adr, adr + num))
