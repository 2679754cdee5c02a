"""Grasp classification as SoftGrasp's ``GraspClassificator`` defines it (after Bicchi, and
Prattichizzo and Trinkle), from the null spaces of G (#w, c) and J (c, #q):

- graspable     null(G) != 0        internal forces exist (contact forces that load the object by nothing)
- indeterminate null(G^T) != 0      object motions that no contact resists
- defective     null(J^T) != 0      contact motions (or forces) the hand's joints cannot produce (resist)
- redundant     null(J) != 0        joint motions that move no contact
- hyperstatic   null([J^T; G]) != 0 internal forces that load no joint (they cannot be controlled)

Each comes with an orthonormal basis of that null space; ranks use MATLAB's tolerance,
max(size) eps(sigma_max), as SoftGrasp's ``null`` does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CLASSES", "Classification", "classify", "null_space"]


def null_space(A: np.ndarray) -> np.ndarray:
    """An orthonormal basis (columns) of null(A), MATLAB's rank tolerance."""
    A = np.asarray(A, dtype=float)
    if A.size == 0:
        return np.eye(A.shape[1])
    _, s, vt = np.linalg.svd(A)
    tol = max(A.shape) * np.spacing(s[0]) if s.size else 0.0
    rank = int(np.sum(s > tol))
    return vt[rank:].T.copy()


@dataclass(frozen=True)
class Classification:
    """Booleans and the null-space bases that show them (see the module doc)."""

    bases: dict

    def __getattr__(self, name):
        bases = object.__getattribute__(self, "bases")
        if name in bases:
            return bases[name].shape[1] > 0
        raise AttributeError(name)

    def flags(self) -> dict:
        return {k: bool(v.shape[1] > 0) for k, v in self.bases.items()}

    def to_dict(self) -> dict:
        return self.flags()


#: SoftGrasp's classes, in order: null spaces of G, G^T, J^T, J and [J^T; G]
CLASSES = ("graspable", "indeterminate", "defective", "redundant", "hyperstatic")


def classify(G: np.ndarray, J: np.ndarray) -> Classification:
    G, J = np.asarray(G, dtype=float), np.asarray(J, dtype=float)
    return Classification(dict(zip(CLASSES, (null_space(G), null_space(G.T), null_space(J.T), null_space(J),
                                             null_space(np.vstack([J.T, G]))))))
