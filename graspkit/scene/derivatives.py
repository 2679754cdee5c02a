"""Analytic preload derivative terms: second derivatives of a MuJoCo kinematic tree.

The generalized force of world wrenches (F_i, M_i) acting at points p_i of bodies b_i is

    tau_j = sum_i cdof_j . W_i,   W_i = [M_i + (p_i - c_j) x F_i; F_i]

with cdof_j = [omega_j; v_j] MuJoCo's motion axis of dof j about its tree's centre c_j (spatial
vectors, angular part first). Moving dof k of the configuration (``mj_integratePos`` at the
reference, as the central differences do) changes three things, each in closed form:

- the axis of every dof j that k carries: d cdof_j = cdof_k x cdof_j (the motion cross
  product). k carries j when k is j's ancestor in ``dof_parentid``, and both ways between the
  rotational dofs of one ball (or free) joint, whose axes are the moving body's own axes;
- the point: d p_i = P_ik, the velocity of the point for a unit rate of k (its Jacobian column;
  the material point moves with its body, the coincident hand point with the object);
- the wrench, held in the object-attached frame: d F_i = Omega_ik x F_i, d M_i = Omega_ik x M_i,
  with Omega_ik the object's angular Jacobian column.

so that, with S_j = sum_{i below j} W_i,

    d tau_j / d phi_k = [k carries j] (cdof_k x cdof_j) . S_j + sum_{i below j} omega_j . (P_ik x F_i)
                        + sum_i jacp_ij . (Omega_ik x F_i) + jacr_ij . (Omega_ik x M_i).

This is what ``mj_jacDot`` gives column by column (its ``cdof_dot`` is the same cross product),
here for every dof at once from the reference's ``cdof`` and point Jacobians: no perturbed
configuration, no truncation error. The tests check it against complex-step derivatives of
independent kinematics and against the central differences of :mod:`graspkit.scene.extraction`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .vectors import cross, skew

__all__ = ["Tree", "force_derivative", "generalized_force"]


class Tree:
    """The dof structure of a model: which dofs move a body, which dofs carry a dof's axis."""

    def __init__(self, model: mujoco.MjModel):
        nv, nb = model.nv, model.nbody
        moves = np.zeros((nb, nv), dtype=bool)  # moves[b, k]: dof k moves body b
        for b in range(1, nb):  # bodies are numbered parents first
            moves[b] = moves[model.body_parentid[b]]
            start = model.body_dofadr[b]
            if start >= 0:
                moves[b, start : start + model.body_dofnum[b]] = True
        carries = np.eye(nv, dtype=bool)  # carries[k, j]: dof k turns the axis of dof j
        for j in range(nv):
            k = model.dof_parentid[j]
            while k >= 0:
                carries[k, j] = True
                k = model.dof_parentid[k]
        ball = {int(mujoco.mjtJoint.mjJNT_BALL): 0, int(mujoco.mjtJoint.mjJNT_FREE): 3}  # first rotational dof
        for jnt in range(model.njnt):
            first = ball.get(int(model.jnt_type[jnt]))
            if first is not None:
                rot = model.jnt_dofadr[jnt] + first + np.arange(3)
                carries[np.ix_(rot, rot)] = True
        self.moves = moves
        self.carries = carries
        self.root = model.body_rootid[model.dof_bodyid]  # the tree of every dof
        self._carried: dict[tuple[bytes, bytes], np.ndarray] = {}

    def carried(self, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(len(rows), len(cols)) float: 1 where dof ``cols[k]`` turns the axis of dof ``rows[j]``
        (the model's structure: kept per dof selection)."""
        key = (cols.tobytes(), rows.tobytes())
        out = self._carried.get(key)
        if out is None:
            out = self._carried[key] = self.carries[np.ix_(cols, rows)].T.astype(float)
            out.setflags(write=False)
        return out

    def below(self, bodies) -> np.ndarray:
        """(len(bodies), nv) float: 1 where the dof moves the body (a wrench on it loads the dof)."""
        return self.moves[np.asarray(bodies, dtype=int)].astype(float)


def _subtree_wrenches(below, points, F, M, centres) -> tuple[np.ndarray, np.ndarray]:
    """S_j = sum of the wrenches below dof j, about its tree's centre ``centres[j]``: (moment, force)."""
    S_lin = below.T @ F
    return below.T @ (M + cross(points, F)) - cross(centres, S_lin), S_lin


def generalized_force(tree: Tree, data: mujoco.MjData, below: np.ndarray, points, F, M) -> np.ndarray:
    """(nv,) tau_j = cdof_j . sum_i W_i of the world wrenches (F_i, M_i) at ``points`` on bodies
    with ``below = tree.below(bodies)``: what ``mj_applyFT`` adds for each, for all at once.
    ``data`` needs ``mj_comPos`` at the current configuration."""
    S_ang, S_lin = _subtree_wrenches(below, points, F, M, data.subtree_com[tree.root])
    cdof = data.cdof
    return np.einsum("jd,jd->j", cdof[:, :3], S_ang) + np.einsum("jd,jd->j", cdof[:, 3:], S_lin)


def force_derivative(tree: Tree, data: mujoco.MjData, bodies, points, F, M, jac, P, Omega, rows, cols) -> np.ndarray:
    """d tau[rows] / d phi[cols] (see the module doc).

    ``bodies`` (n,), ``points`` (n, 3), ``F``, ``M`` (n, 3): the wrenches in world axes;
    ``jac`` (n, 6, nv): [jacp; jacr] of each body at its point; ``P``, ``Omega`` (n, 3, len(cols)):
    the points' velocities and the wrenches' rotation rates per unit rate of each column dof.
    ``data`` holds the reference with ``mj_comPos`` done."""
    rows, cols = np.asarray(rows), np.asarray(cols)
    n, r, c = len(bodies), rows.size, cols.size
    cdof = data.cdof
    below = tree.below(bodies)[:, rows]  # (n, r): contact i is below dof j
    S_ang, S_lin = _subtree_wrenches(below, points, F, M, data.subtree_com[tree.root[rows]])
    w, v = cdof[rows, :3], cdof[rows, 3:]
    # (cdof_k x cdof_j) . S_j = cdof_k . (cdof_j x* S_j), with x* the spatial force cross product
    V = np.concatenate([cross(w, S_ang) + cross(v, S_lin), cross(w, S_lin)], axis=1)
    out = tree.carried(cols, rows) * (V @ cdof[cols].T)
    mF, mM = -skew(F), -skew(M)  # omega . (P x F) = omega^T (-[F]x) P
    # the points move: omega_j . (P_ik x F_i), summed over the contacts below j
    Z = (below.T @ (mF @ P).reshape(n, 3 * c)).reshape(r, 3, c)
    out += np.einsum("jd,jdk->jk", w, Z)
    # the wrenches turn with the object: jacp_ij . (Omega_ik x F_i) + jacr_ij . (Omega_ik x M_i)
    Y = np.concatenate([mF @ Omega, mM @ Omega], axis=1)  # (n, 6, c)
    out += jac[:, :, rows].reshape(n * 6, r).T @ Y.reshape(n * 6, c)
    return out
