"""The forces of the paper's model, applied by graspkit at the current kinematics (spring mode).

- each contact is a linear spring K_c between its two material points, pre-stretched by the
  preload: ``fc = fc0 + K_c p`` with p the displacement of the hand's material frame relative
  to the object's, in the object-attached contact frame (translation R_c^T (p_h - p_o), rotation
  vector of the relative rotation); fc acts on the object at p_o and -fc on the hand link at
  p_h (at p_o for ``conventions.jacobian = "coincident"``);
- the external wrench as efforts of the object's virtual chain (``wrench = "object"``: a wrench
  fixed in the object frame).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import SimulationError
from ..scene.derivatives import Tree, generalized_force
from ..scene.extraction import selections

__all__ = ["SpringForces", "rotvec", "rotvecs", "refuse_rolling"]


def rotvec(R: np.ndarray) -> np.ndarray:
    """The rotation vector (axis times angle [rad]) of the rotation matrix ``R`` (3, 3)."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).ravel())
    vec = np.zeros(3)
    mujoco.mju_quat2Vel(vec, quat, 1.0)
    return vec


def rotvecs(R: np.ndarray) -> np.ndarray:
    """The rotation vectors of rotation matrices ``R`` (n, 3, 3): theta / sin(theta) times the
    axial part of (R - R^T) / 2, with theta = atan2(sin, cos); near a half turn, where that part
    vanishes, by :func:`rotvec` one by one."""
    v = 0.5 * np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=-1)
    sin = np.linalg.norm(v, axis=1)
    cos = 0.5 * (R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2] - 1.0)
    theta = np.arctan2(sin, cos)
    out = v * np.where(sin > 1e-8, theta / np.maximum(sin, 1e-300), 1.0 + theta**2 / 6)[:, None]
    for i in np.flatnonzero(cos < -0.9):
        out[i] = rotvec(R[i])
    return out


def refuse_rolling(grasp, what: str) -> None:
    """Refuse a rolling-contact grasp where only the paper's material points are modelled."""
    if grasp.spec is not None and grasp.spec.conventions.contact == "rolling":
        raise SimulationError(
            f"{what} models the paper's material-point contacts; {grasp.spec.path} uses the rolling-contact model "
            "(conventions.contact = 'rolling'), whose predictions are MuJoCo's contact mechanics: validate them with "
            "--mode contacts")


class SpringForces:
    """Contact springs and the external wrench of a grasp on ``model``/``data`` (the analysis
    model's ids). ``R_ref`` holds the reference orientation of every contact body."""

    def __init__(self, grasp, model: mujoco.MjModel, data: mujoco.MjData):
        self.model, self.data = model, data
        self.contacts = cs = grasp.material
        self.sizes = [c.size for c in cs]
        self.point = grasp.spec.conventions.jacobian
        self.frame = grasp.spec.conventions.wrench
        self.fc0 = grasp.fc.copy()
        self.Kc = grasp.model.Kc
        data.qpos[:] = grasp.scene.qpos_ref
        mujoco.mj_kinematics(model, data)
        self.R_ref = {b: data.xmat[b].reshape(3, 3).copy() for c in cs for b in (c.hand_body, c.object_body)}
        # every contact at once: bodies, material points, frames, reference rotations, selections
        n = len(cs)
        self._hand = np.array([c.hand_body for c in cs], dtype=int)
        self._obj = np.array([c.object_body for c in cs], dtype=int)
        self._r_hand = np.array([c.r_hand for c in cs]).reshape(n, 3, 1)
        self._r_obj = np.array([c.r_object for c in cs]).reshape(n, 3, 1)
        self._frames = np.array([c.frame for c in cs]).reshape(n, 3, 3)
        self._hand_ref_T = np.array([self.R_ref[b].T for b in self._hand]).reshape(n, 3, 3)
        self._obj_ref_T = np.array([self.R_ref[b].T for b in self._obj]).reshape(n, 3, 3)
        self._B = selections(cs)  # block diagonal: the components each contact keeps
        self._tree = Tree(model)
        self._below = self._tree.below(np.concatenate([self._obj, self._hand]))  # object points, then hand

    def contact_frame(self, c) -> tuple[np.ndarray, np.ndarray]:
        """(R_c, p_o): contact ``c``'s object-attached frame and object material point, now."""
        d = self.data
        Ro = d.xmat[c.object_body].reshape(3, 3)
        return Ro @ self.R_ref[c.object_body].T @ c.frame, d.xpos[c.object_body] + Ro @ c.r_object

    def now(self) -> tuple[np.ndarray, ...]:
        """(R_c, p_o, p_h, R_h, dR_o) of every contact at the current kinematics."""
        d, n = self.data, len(self.contacts)
        Rh, Ro = d.xmat[self._hand].reshape(n, 3, 3), d.xmat[self._obj].reshape(n, 3, 3)
        dRo = Ro @ self._obj_ref_T
        p_h = d.xpos[self._hand] + (Rh @ self._r_hand)[..., 0]
        p_o = d.xpos[self._obj] + (Ro @ self._r_obj)[..., 0]
        return dRo @ self._frames, p_o, p_h, Rh, dRo

    def displacement(self, now=None) -> np.ndarray:
        """p (c,): each contact's hand material frame relative to the object's, in the contact
        frame (translation R_c^T (p_h - p_o), then the rotation vector of the relative rotation),
        the components its model keeps; zero at the reference. ``now``: :meth:`now`'s, if done."""
        Rc, p_o, p_h, Rh, dRo = self.now() if now is None else now
        rel = rotvecs(Rh @ self._hand_ref_T @ dRo.transpose(0, 2, 1))
        RcT = Rc.transpose(0, 2, 1)
        local = np.concatenate([RcT @ (p_h - p_o)[..., None], RcT @ rel[..., None]], axis=1)  # (n, 6, 1)
        return self._B @ local.reshape(-1)

    def components(self, Rc: np.ndarray, F: np.ndarray, M: np.ndarray) -> np.ndarray:
        """fc (c,) of world forces ``F`` and moments ``M`` (n, 3) on the object, in the frames ``Rc``
        (n, 3, 3): the components each contact's model keeps."""
        RcT = Rc.transpose(0, 2, 1)
        return self._B @ np.concatenate([RcT @ F[..., None], RcT @ M[..., None]], axis=1).reshape(-1)

    def apply(self, fc: np.ndarray, qfrc: np.ndarray, now=None) -> None:
        """Add the generalized forces of the contact forces ``fc`` (c,) to ``qfrc`` (nv,): fc on
        the object at its material points, -fc on the hand links at theirs (at the object's for
        ``conventions.jacobian = "coincident"``). On the hand dofs this adds -J(q, u)^T fc, on
        the object chain G(u) fc. Needs ``mj_comPos`` at the current configuration."""
        Rc, p_o, p_h, _, _ = self.now() if now is None else now
        w6 = (self._B.T @ fc).reshape(-1, 2, 3)  # force, moment in the frame axes
        F, M = (Rc @ w6[:, 0, :, None])[..., 0], (Rc @ w6[:, 1, :, None])[..., 0]
        points = np.concatenate([p_o, p_h if self.point == "material" else p_o])
        qfrc += generalized_force(self._tree, self.data, self._below, points, np.concatenate([F, -F]),
                                  np.concatenate([M, -M]))

    def springs(self, qfrc: np.ndarray) -> np.ndarray:
        """fc = fc0 + K_c p between the material points (shape (c,)); their forces on the object
        and the hand links are added to ``qfrc`` (nv,)."""
        now = self.now()
        fc = self.fc0 + self.Kc @ self.displacement(now)
        self.apply(fc, qfrc, now)
        return fc

    def wrench(self, w: np.ndarray, qfrc: np.ndarray, object_dofs: np.ndarray) -> None:
        """Add the external wrench ``w`` (#w,) to ``qfrc``: as chain efforts, or fixed in the
        object frame for ``conventions.wrench = "object"``."""
        if self.frame == "world":
            qfrc[object_dofs] += w
            return
        m, d = self.model, self.data
        b = self.contacts[0].object_body
        dR = d.xmat[b].reshape(3, 3) @ self.R_ref[b].T
        if w.size == 3:  # planar: (Fx, Fy, Mz) in the object frame
            F, M = dR @ np.array([w[0], w[1], 0.0]), dR @ np.array([0.0, 0.0, w[2]])
        else:
            F, M = dR @ w[:3], dR @ w[3:]
        mujoco.mj_applyFT(m, d, F, M, d.xpos[b].copy(), b, qfrc)

    def world_forces(self, fc) -> tuple[np.ndarray, np.ndarray]:
        """(points, forces): the object's material points and the force part of each contact's
        fc in world coordinates, at the current kinematics. Shapes (ncontacts, 3)."""
        points, forces, start = [], [], 0
        for c, size in zip(self.contacts, self.sizes):
            Rc, p_o = self.contact_frame(c)
            points.append(p_o)
            forces.append(Rc @ (c.B.T @ np.asarray(fc)[start : start + size])[:3])
            start += size
        return np.array(points), np.array(forces)
