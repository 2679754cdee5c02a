"""Ellipsoids of a grasp: principal axes (unit columns) and semi-axes.

- Kinematic manipulability with synergies (Prattichizzo, Malvezzi, Gabiccini, Bicchi, RAS 2012;
  SynGrasp's ``SGkinManipulability``): over the solutions of eq. (14) that move the object
  without changing the contact forces (the kinematic grasp displacements, dw = 0, dfc = 0),
  parametrized by x, the object motion du = Gamma_u x for unit reference input
  |dr| = |Gamma_r x| = 1. The generalized eigenproblem Gamma_u^T Gamma_u v = lambda
  Gamma_r^T Gamma_r v gives semi-axes sqrt(lambda) and axes Gamma_u v in the object's
  coordinates u (per unit of the chain's reference input, dsigma_r for the soft synergy).
- Force manipulability with synergies (after SynGrasp's ``SGforceManipulability``, on the
  solutions of eq. (14) that hold the object still, du = 0, parametrized by x): the wrench
  dw = Gamma_w x balanced per unit actuation force |dF| = |Gamma_F x| = 1 (F the chain's force
  at the actuation level: deta for a synergy, dtau for compliant joints alone). The eigenproblem
  Gamma_w^T Gamma_w v = lambda Gamma_F^T Gamma_F v on the part of the subspace where the
  actuation force is not zero gives semi-axes sqrt(lambda) [N per unit actuation force]; the
  wrenches balanced with no actuation force at all (the external structural forces of the held
  object) are ``unbounded`` axes. The finite axes are those of the set's projection on the
  complement of the unbounded ones, so they do not depend on the subspace's basis.
- Compliance: the object motion du = C_g dw per unit wrench, C_g = -W_u (eq. 21): axes its
  eigenvectors, semi-axes its eigenvalues [m/N, rad/(N m)] (C_g symmetric for a conservative
  grasp; the symmetric part is used otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = ["Ellipsoid", "kinematic_manipulability", "force_manipulability", "compliance_ellipsoid"]


@dataclass(frozen=True)
class Ellipsoid:
    """``axes`` (n, k) unit columns, ``semi_axes`` (k,), largest first; ``unbounded`` (n, m)
    orthonormal directions of infinite extent."""

    axes: np.ndarray
    semi_axes: np.ndarray
    unbounded: np.ndarray | None = None

    def to_dict(self) -> dict:
        doc = {"axes": self.axes.T.tolist(), "semi_axes": self.semi_axes.tolist()}
        if self.unbounded is not None:
            doc["unbounded_axes"] = self.unbounded.T.tolist()
        return doc


def _sorted(axes: np.ndarray, semi: np.ndarray) -> Ellipsoid:
    order = np.argsort(-semi)
    axes = axes[:, order]
    norms = np.linalg.norm(axes, axis=0)
    axes = axes / np.where(norms > 0, norms, 1.0)
    return Ellipsoid(axes, semi[order])


def kinematic_manipulability(basis_u: np.ndarray, basis_r: np.ndarray) -> Ellipsoid:
    """From the kinematic grasp displacements' basis blocks du (#u, k) and dr (#ref, k)."""
    if basis_u.shape[1] == 0:
        return Ellipsoid(np.zeros((basis_u.shape[0], 0)), np.zeros(0))
    A, B = basis_u.T @ basis_u, basis_r.T @ basis_r
    lam, V = scipy.linalg.eigh(A, B)
    lam = np.clip(lam, 0.0, None)
    return _sorted(basis_u @ V, np.sqrt(lam))


def force_manipulability(basis_w: np.ndarray, basis_f: np.ndarray, *, rtol: float = 1e-9) -> Ellipsoid:
    """From the held-object subspace's basis blocks dw (#w, k) and the actuation force (#F, k)."""
    k = basis_w.shape[1]
    if k == 0:
        return Ellipsoid(np.zeros((basis_w.shape[0], 0)), np.zeros(0), np.zeros((basis_w.shape[0], 0)))
    u, s, vt = np.linalg.svd(basis_f)
    rank = int(np.sum(s > rtol * max(float(s[0]) if s.size else 0.0, 1e-300)))
    driven, free = vt[:rank].T, vt[rank:].T  # x with actuation force, x with none
    structural = basis_w @ free
    q, r = np.linalg.qr(structural) if structural.size else (structural, np.zeros((0, 0)))
    keep = np.abs(np.diag(r)) > rtol * max(float(np.abs(basis_w).max()), 1e-300) if r.size else np.zeros(0, bool)
    unbounded = q[:, keep]
    if rank == 0:
        return Ellipsoid(np.zeros((basis_w.shape[0], 0)), np.zeros(0), unbounded)
    # the unbounded directions projected out: a wrench reached by the actuation force is so up to
    # any structural wrench, and without the projection the finite axes would be the basis' choice
    W, F = basis_w @ driven, basis_f @ driven
    W = W - unbounded @ (unbounded.T @ W)
    lam, V = scipy.linalg.eigh(W.T @ W, F.T @ F)
    e = _sorted(W @ V, np.sqrt(np.clip(lam, 0.0, None)))
    # at most rank(W) axes: the rest are squeezes (an actuation force, no wrench)
    rank_w = int(np.linalg.matrix_rank(W, tol=1e-7 * max(float(np.abs(W).max()), 1e-300)))
    return Ellipsoid(e.axes[:, :rank_w], e.semi_axes[:rank_w], unbounded)


def compliance_ellipsoid(Cg: np.ndarray) -> Ellipsoid:
    """Axes and semi-axes of the grasp compliance C_g (#w, #w)."""
    lam, V = np.linalg.eigh(0.5 * (Cg + Cg.T))
    return _sorted(V, np.abs(lam))
