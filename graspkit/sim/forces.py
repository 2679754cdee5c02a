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

__all__ = ["SpringForces", "rotvec", "refuse_rolling"]


def rotvec(R: np.ndarray) -> np.ndarray:
    """The rotation vector (axis times angle [rad]) of the rotation matrix ``R`` (3, 3)."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).ravel())
    vec = np.zeros(3)
    mujoco.mju_quat2Vel(vec, quat, 1.0)
    return vec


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
        self.contacts = grasp.material
        self.sizes = [c.size for c in self.contacts]
        self.point = grasp.spec.conventions.jacobian
        self.frame = grasp.spec.conventions.wrench
        self.fc0 = grasp.fc.copy()
        self.Kc = grasp.model.Kc
        data.qpos[:] = grasp.scene.qpos_ref
        mujoco.mj_kinematics(model, data)
        self.R_ref = {b: data.xmat[b].reshape(3, 3).copy() for c in self.contacts for b in (c.hand_body, c.object_body)}

    def contact_frame(self, c) -> tuple[np.ndarray, np.ndarray]:
        """(R_c, p_o): contact ``c``'s object-attached frame and object material point, now."""
        d = self.data
        Ro = d.xmat[c.object_body].reshape(3, 3)
        return Ro @ self.R_ref[c.object_body].T @ c.frame, d.xpos[c.object_body] + Ro @ c.r_object

    def displacement(self) -> np.ndarray:
        """p (c,): each contact's hand material frame relative to the object's, in the contact
        frame (translation R_c^T (p_h - p_o), then the rotation vector of the relative rotation),
        the components its model keeps; zero at the reference."""
        d = self.data
        p = []
        for c in self.contacts:
            Rh, Ro = d.xmat[c.hand_body].reshape(3, 3), d.xmat[c.object_body].reshape(3, 3)
            dRo = Ro @ self.R_ref[c.object_body].T
            Rc = dRo @ c.frame
            p_h = d.xpos[c.hand_body] + Rh @ c.r_hand
            p_o = d.xpos[c.object_body] + Ro @ c.r_object
            rel = rotvec((Rh @ self.R_ref[c.hand_body].T) @ dRo.T)
            p.append(c.B @ np.concatenate([Rc.T @ (p_h - p_o), Rc.T @ rel]))
        return np.concatenate(p)

    def apply(self, fc: np.ndarray, qfrc: np.ndarray) -> None:
        """Add the generalized forces of the contact forces ``fc`` (c,) to ``qfrc`` (nv,): fc on
        the object at its material points, -fc on the hand links at theirs (at the object's for
        ``conventions.jacobian = "coincident"``). On the hand dofs this adds -J(q, u)^T fc, on
        the object chain G(u) fc."""
        m, d = self.model, self.data
        start = 0
        for c, size in zip(self.contacts, self.sizes):
            Rc, p_o = self.contact_frame(c)
            w6 = c.B.T @ fc[start : start + size]
            start += size
            F, M = Rc @ w6[:3], Rc @ w6[3:]
            mujoco.mj_applyFT(m, d, F, M, p_o, c.object_body, qfrc)
            if self.point == "material":
                p_h = d.xpos[c.hand_body] + d.xmat[c.hand_body].reshape(3, 3) @ c.r_hand
            else:
                p_h = p_o
            mujoco.mj_applyFT(m, d, -F, -M, p_h, c.hand_body, qfrc)

    def springs(self, qfrc: np.ndarray) -> np.ndarray:
        """fc = fc0 + K_c p between the material points (shape (c,)); their forces on the object
        and the hand links are added to ``qfrc`` (nv,)."""
        fc = self.fc0 + self.Kc @ self.displacement()
        self.apply(fc, qfrc)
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
