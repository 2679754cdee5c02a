"""Extraction of G, J and the preload derivative terms Q_j, U_j, U_g from a MuJoCo model.

Every contact is a pair of *material points* fixed at the reference (MODEL_CONVENTIONS.md):
``r_hand`` in the hand link's frame and ``r_object`` in the object's frame, with a contact
frame ``R_c`` (columns n, t1, t2) attached to the object. At a configuration (q, u):

    R_c(u)   = R_o(u) R_o(0)^T R_c(0)
    J(q, u)  rows of contact i = B_i [R_c^T jacp_h; R_c^T jacr_h]   (hand dofs)
    G(u)^T   rows of contact i = B_i [R_c^T jacp_o; R_c^T jacr_o]   (object chain dofs)

with jacp/jacr from ``mj_jac`` at the hand point (default ``point="material"``: the hand's
material point; ``"coincident"``: the hand point that coincides with the object's material
point) and at the object's material point. B_i selects the contact model's components.
Then, at constant fc (components constant in the object-attached frames),

    Q_j = d(J^T fc)/dq,   U_j = d(J^T fc)/du,   U_g = d(G fc)/du

in closed form by default (``method="analytic"``: :mod:`graspkit.scene.derivatives`, from the
reference's dof axes and point Jacobians), or by central differences over (q, u)
(``method="differences"``): each hand or chain dof is moved by +-h with
``mj_integratePos``, and only ``mj_kinematics`` + ``mj_comPos`` are evaluated (contacts are never
re-detected). Inside the differences only J^T fc and G fc are needed: they are the generalized
forces of fc applied at the material points, sum_i jac_i^T [F_i; M_i], computed for all contacts
at once from the ``mj_jac`` of each contact's two points (:class:`_Batch`). With ``error_estimate`` the differences are repeated at h/2; the result is the
Richardson extrapolation (4 D(h/2) - D(h)) / 3 and the reported error max |D(h/2) - D(h)| / 3,
the estimated error of the plain difference at h/2 and a bound for the extrapolated value, never
less than the rounding error of the differences (8 eps |J^T fc, G fc| / (h/2)).
Default steps: h = 1e-3 with the error estimate (the extrapolation is O(h^4)), 1e-5 without.
With ``wrench="object"`` w is expressed in the object-attached frame and U_g = 0.

With ``rolling`` (:mod:`graspkit.scene.rolling`, ``conventions.contact = "rolling"``) the same
differences are taken with the contacts re-detected at every perturbed configuration: fc is held
in the re-detected frames and acts at the re-detected points, and Q_g = d(G fc)/dq is returned
too (zero for material points, whose G does not depend on q).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import InputError
from ..model.stiffness import block_diagonal
from .contact_models import selection
from .derivatives import Tree, force_derivative
from .rolling import RollingContacts
from .spec import EXTRACTION_METHODS

__all__ = ["MaterialContact", "Kinematics", "Extraction", "material_contacts", "selections", "extract",
           "EXTRACTION_METHODS"]


@dataclass(frozen=True)
class MaterialContact:
    """A contact as two material points and an object-attached frame."""

    hand_body: int
    object_body: int
    r_hand: np.ndarray  # (3,) in the hand body frame
    r_object: np.ndarray  # (3,) in the object body frame
    frame: np.ndarray  # (3, 3) contact axes as columns, world, at the reference
    B: np.ndarray  # (c_i, 6) component selection

    @property
    def size(self) -> int:
        return self.B.shape[0]


class Kinematics:
    """Moves the analysis model's hand and chain dofs away from the reference.

    Owns an ``MjData``; :meth:`move` evaluates ``mj_kinematics`` and ``mj_comPos``, which is
    all that ``mj_jac`` needs.
    """

    def __init__(self, model: mujoco.MjModel, qpos_ref: np.ndarray, hand_dofs, object_dofs, *, data=None, tree=None):
        self.model = model
        self.data = mujoco.MjData(model) if data is None else data  # ``data``: a work MjData of ``model`` to reuse
        self.qpos_ref = np.array(qpos_ref, dtype=float)
        self.hand_dofs = np.asarray(hand_dofs, dtype=int)
        self.object_dofs = np.asarray(object_dofs, dtype=int)
        self._qvel = np.zeros(model.nv)
        self._dofs = np.concatenate([self.hand_dofs, self.object_dofs])
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self.R_object_ref: dict[int, np.ndarray] = {}  # object body -> rotation at the reference
        self._tree: Tree | None = tree  # ``tree``: the model's, when already built

    @property
    def tree(self) -> Tree:
        """The model's dof structure for the analytic terms (built on first use)."""
        if self._tree is None:
            self._tree = Tree(self.model)
        return self._tree

    def move(self, dq=None, du=None, *, dphi=None) -> None:
        """Hand dofs by ``dq``, chain dofs by ``du`` (or both at once: ``dphi``, hand first)."""
        v = self._qvel
        v[:] = 0.0
        if dphi is not None:
            v[self._dofs] = dphi
        else:
            if dq is not None:
                v[self.hand_dofs] = dq
            if du is not None:
                v[self.object_dofs] = du
        qpos = self.data.qpos
        qpos[:] = self.qpos_ref
        mujoco.mj_integratePos(self.model, qpos, v, 1.0)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)

    def jac(self, point: np.ndarray, body: int) -> np.ndarray:
        """(6, nv): [jacp; jacr] of ``body`` at the world ``point``."""
        mujoco.mj_jac(self.model, self.data, self._jacp, self._jacr, point, body)
        return np.vstack([self._jacp, self._jacr])


def material_contacts(model, data, contacts, frames, models) -> list[MaterialContact]:
    """Material points of detected contacts; ``data`` at the reference, kinematics done."""
    out = []
    for c, frame, name in zip(contacts, frames, models):
        Rh = data.xmat[c.hand_body].reshape(3, 3)
        Ro = data.xmat[c.object_body].reshape(3, 3)
        out.append(
            MaterialContact(
                c.hand_body, c.object_body,
                Rh.T @ (c.point - data.xpos[c.hand_body]),
                Ro.T @ (c.point - data.xpos[c.object_body]),
                np.asarray(frame, dtype=float), selection(name),
            )
        )
    return out


def selections(contacts: list[MaterialContact]) -> np.ndarray:
    """(c, 6 n): every contact's component selection B_i, block diagonal (fc = B [F_1; M_1; ...])."""
    return block_diagonal([c.B for c in contacts])


class _Batch:
    """Per-contact arrays of a contact set, for the generalized forces of a constant fc."""

    def __init__(self, kin: Kinematics, contacts: list[MaterialContact], fc: np.ndarray):
        n, nv = len(contacts), kin.model.nv
        hand, obj = [c.hand_body for c in contacts], [c.object_body for c in contacts]
        self._bodies = np.array(hand + obj)  # hand points, then object points
        self.hand, self.obj = self._bodies[:n], self._bodies[n:]
        self._r_all = np.array([c.r_hand for c in contacts] + [c.r_object for c in contacts])[..., None]
        self.frames = np.array([c.frame for c in contacts])
        self.R_ref_T = np.array([kin.R_object_ref[b] for b in obj]).transpose(0, 2, 1)
        self.B = selections(contacts)
        # fc in the frame axes as a 6-D wrench per contact, (n, 3, 2): force, moment in frame axes
        f6 = (self.B.T @ fc).reshape(n, 2, 3).transpose(0, 2, 1)
        self.f6 = f6
        self.f_ref = self.R_ref_T @ self.frames @ f6  # the same in object-reference axes: constant
        self.single = len(set(obj)) == 1
        self.single_body = obj[0]
        self.jac = np.zeros((2 * n, 6, nv))  # hand points, then object points; rows: jacp, jacr
        self.jac_h, self.jac_o = self.jac[:n], self.jac[n:]  # (contiguous halves for mj_jac)
        # the mj_jac calls, prepared once: (jacp view, jacr view, body) per point
        self._calls_h = [(jac[:3], jac[3:], b) for jac, b in zip(self.jac_h, hand)]
        self._calls_o = [(jac[:3], jac[3:], b) for jac, b in zip(self.jac_o, obj)]
        self._jh = self.jac_h.reshape(n * 6, nv)
        self._jo = self.jac_o.reshape(n * 6, nv)

    def jacobian_rows(self, kin: Kinematics) -> tuple[np.ndarray, np.ndarray]:
        """(J, G^T) at the reference from the point Jacobians of the last :meth:`_forces`:
        B_i [R_c^T jacp; R_c^T jacr] of every contact, stacked; shapes (c, #q) and (c, #u)."""
        n, nv = self.hand.size, kin.model.nv
        axes = np.concatenate([self.frames, self.frames]).transpose(0, 2, 1)  # R_c^T at the reference, each point
        local = np.concatenate([axes @ self.jac[:, :3], axes @ self.jac[:, 3:]], axis=1)  # (2n, 6, nv)
        hand, obj = self.B @ local.reshape(2, 6 * n, nv)
        return hand[:, kin.hand_dofs], obj[:, kin.object_dofs]

    def generalized(self, kin: Kinematics, point: str) -> tuple[np.ndarray, np.ndarray]:
        """(J^T fc, G fc) at the current configuration of ``kin``."""
        d = kin.data
        n = self.hand.size
        # every material point at once: x_b + R_b r, hand points first
        points = d.xpos[self._bodies] + (d.xmat[self._bodies].reshape(2 * n, 3, 3) @ self._r_all)[..., 0]
        p_obj = points[n:]
        p_hand = points[:n] if point == "material" else p_obj
        Ro = d.xmat[self.single_body].reshape(3, 3) if self.single else d.xmat[self.obj].reshape(n, 3, 3)
        # world force and moment of every contact: R_c(u) applied to its frame components
        return self._forces(kin, p_hand, p_obj, Ro @ self.f_ref)

    def generalized_rolling(self, kin: Kinematics, rolling: RollingContacts) -> tuple[np.ndarray, np.ndarray]:
        """(J^T fc, G fc) of the rolling-contact model: fc in the re-detected frames, at the
        re-detected points (:mod:`graspkit.scene.rolling`)."""
        points, normals = rolling.detect()
        return self._forces(kin, points, points, rolling.frames(normals) @ self.f6)

    def _forces(self, kin: Kinematics, p_hand, p_obj, world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(J^T fc, G fc) of the contact wrenches ``world`` ((n, 3, 2): force, moment; world axes)
        acting at ``p_hand`` on the hand links and at ``p_obj`` on the object."""
        m, d = kin.model, kin.data
        jac = mujoco.mj_jac
        for (jp, jr, b), p in zip(self._calls_h, p_hand):
            jac(m, d, jp, jr, p, b)
        for (jp, jr, b), p in zip(self._calls_o, p_obj):
            jac(m, d, jp, jr, p, b)
        FM = world.transpose(0, 2, 1).reshape(self.hand.size * 6)
        return (FM @ self._jh)[kin.hand_dofs], (FM @ self._jo)[kin.object_dofs]


@dataclass(frozen=True)
class Extraction:
    """Terms extracted at the reference, with the finite-difference certificate."""

    G: np.ndarray
    J: np.ndarray
    Qj: np.ndarray
    Uj: np.ndarray
    Ug: np.ndarray
    steps: np.ndarray  # (#q + #u,) the step used per dof [rad or m] (empty: analytic)
    error: dict  # name -> estimated max abs error (None without error_estimate)
    Qg: np.ndarray | None = None  # d(G fc)/dq: rolling contacts only (material points: G has no q)
    method: str = "differences"

    def certificate(self) -> dict:
        if self.method == "analytic":
            return {"method": "analytic (second derivatives of the kinematic tree)", "rounding_bound": dict(self.error)}
        return {
            "method": "central differences" + (" with step halving (Richardson)" if self.error["Qj"] is not None else ""),
            "step_hand": self.steps[: self.J.shape[1]].tolist(),
            "step_object": self.steps[self.J.shape[1] :].tolist(),
            "error_estimate": dict(self.error),
        }


def extract(
    kin: Kinematics,
    contacts: list[MaterialContact],
    fc: np.ndarray,
    *,
    step: float | None = None,
    error_estimate: bool = True,
    point: str = "material",
    wrench: str = "world",
    rolling: RollingContacts | None = None,
    method: str = "analytic",
) -> Extraction:
    """G, J at the reference and Q_j, U_j, U_g, analytic (``method="analytic"``,
    :mod:`graspkit.scene.derivatives`) or by central differences (``"differences"``, see the
    module doc); with ``rolling`` the preload terms are those of the rolling-contact model
    (contacts re-detected at every step, :mod:`graspkit.scene.rolling`), by differences only."""
    if method not in EXTRACTION_METHODS:
        raise InputError(f"method is {method!r}; expected one of {', '.join(EXTRACTION_METHODS)}")
    if method == "analytic" and rolling is None:
        return _analytic(kin, contacts, fc, point=point, wrench=wrench)
    m = kin.model
    nq, nu = kin.hand_dofs.size, kin.object_dofs.size
    extent = float(m.stat.extent) or 1.0
    step = (1e-3 if error_estimate else 1e-5) if step is None else step
    dofs = np.concatenate([kin.hand_dofs, kin.object_dofs])
    jnt = m.dof_jntid[dofs]
    steps = np.where(m.jnt_type[jnt] == mujoco.mjtJoint.mjJNT_SLIDE, step * extent, step)
    kin.move()
    kin.R_object_ref = {c.object_body: kin.data.xmat[c.object_body].reshape(3, 3).copy() for c in contacts}
    batch = _Batch(kin, contacts, fc)
    batch.generalized(kin, point)  # the point Jacobians at the reference
    J, Gt = batch.jacobian_rows(kin)
    magnitude = [0.0]  # the largest generalized force differenced: the rounding floor of the estimate

    def terms(scale: float):
        Qj = np.zeros((nq, nq))
        Uj = np.zeros((nq, nu))
        Ug = np.zeros((nu, nu))
        Qg = np.zeros((nu, nq))
        e = np.zeros(nq + nu)
        for k in range(nq + nu):
            h = steps[k] * scale
            vals = []
            for sign in (1.0, -1.0):
                e[k] = sign * h
                kin.move(dphi=e)
                vals.append(batch.generalized(kin, point) if rolling is None else batch.generalized_rolling(kin, rolling))
                magnitude[0] = max(magnitude[0], *(float(np.max(np.abs(v))) if v.size else 0.0 for v in vals[-1]))
            e[k] = 0.0
            dtau = (vals[0][0] - vals[1][0]) / (2 * h)
            dw = (vals[0][1] - vals[1][1]) / (2 * h)
            if k < nq:
                Qj[:, k] = dtau
                Qg[:, k] = dw
            else:
                Uj[:, k - nq] = dtau
                Ug[:, k - nq] = dw
        return Qj, Uj, Ug, Qg

    names = ("Qj", "Uj", "Ug", "Qg") if rolling is not None else ("Qj", "Uj", "Ug")  # material points: Q_g = 0
    coarse = terms(1.0)
    error = dict.fromkeys(names)
    result = coarse
    if error_estimate:
        fine = terms(0.5)
        result = tuple((4 * f - c) / 3 for f, c in zip(fine, coarse))
        # never below rounding: a difference of equal values is no evidence of exactness
        floor = 8 * np.finfo(float).eps * magnitude[0] / (0.5 * float(np.min(steps))) if steps.size else 0.0
        error = {
            n: max(float(np.max(np.abs(f - c))) / 3, floor) if f.size else 0.0
            for n, f, c in zip(names, fine, coarse)
        }
    kin.move()
    Qj, Uj, Ug, Qg = result
    Qg = Qg if rolling is not None else None
    if wrench == "object":
        Ug = np.zeros_like(Ug)
        error["Ug"] = 0.0 if error_estimate else None
    return Extraction(Gt.T.copy(), J, Qj, Uj, Ug, steps, error, Qg)


def _analytic(kin: Kinematics, contacts: list[MaterialContact], fc: np.ndarray, *, point: str, wrench: str) -> Extraction:
    """The material-point terms in closed form (:mod:`graspkit.scene.derivatives`), with a
    rounding bound in place of the differences' error estimate."""
    d = kin.data
    nq = kin.hand_dofs.size
    kin.move()
    kin.R_object_ref = {c.object_body: d.xmat[c.object_body].reshape(3, 3).copy() for c in contacts}
    batch = _Batch(kin, contacts, fc)
    n = len(contacts)
    points = d.xpos[batch._bodies] + (d.xmat[batch._bodies].reshape(2 * n, 3, 3) @ batch._r_all)[..., 0]
    p_obj = points[n:]
    p_hand = points[:n] if point == "material" else p_obj
    Ro = d.xmat[batch.obj].reshape(n, 3, 3)
    world = Ro @ batch.f_ref  # (n, 3, 2)
    batch._forces(kin, p_hand, p_obj, world)  # fills the point Jacobians
    F, M = world[:, :, 0], world[:, :, 1]
    phi = kin._dofs
    jo = batch.jac_o
    J, Gt = batch.jacobian_rows(kin)
    # J^T fc (the hand points' wrenches, rows the hand dofs) and G fc (the object points', rows the
    # chain dofs) in one pass: neither set of bodies is moved by the other's dofs, so each set
    # loads only its own rows
    # the hand point moves with its link (material points), or with the object
    moving = batch.jac if point == "material" else np.concatenate([jo, jo])
    Omega = jo[:, 3:][:, :, phi]  # the object turns the wrenches
    D = force_derivative(kin.tree, d, batch._bodies, np.concatenate([p_hand, p_obj]), np.concatenate([F, F]),
                         np.concatenate([M, M]), batch.jac, moving[:, :3][:, :, phi], np.concatenate([Omega, Omega]),
                         phi, phi)
    Qj, Uj, Ug = D[:nq, :nq], D[:nq, nq:], D[nq:, nq:]
    # rounding: each entry sums O(n + nv) products of wrench x lever x axis terms
    norms = lambda x: np.sqrt(np.einsum("ij,ij->i", x, x))  # noqa: E731 (row norms)
    lever = 1.0 + float(np.max(norms(points - d.subtree_com[0]), initial=0.0))
    size = float(np.sum(norms(F) * lever + norms(M))) * lever
    bound = 16 * np.finfo(float).eps * (n + kin.model.nv) * size
    error = {"Qj": bound, "Uj": bound, "Ug": bound}
    if wrench == "object":
        Ug = np.zeros_like(Ug)
        error["Ug"] = 0.0
    return Extraction(Gt.T.copy(), J, Qj, Uj, Ug, np.zeros(0), error, None, "analytic")
