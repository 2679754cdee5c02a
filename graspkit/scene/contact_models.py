"""Contact models and contact frames (MODEL_CONVENTIONS.md, paper Sec. 2.5).

A contact's wrench in its frame (axes a1, a2, a3 = normal, t1, t2) is the 6-vector
[f . a1, f . a2, f . a3, m . a1, m . a2, m . a3]; a contact model keeps c_i of these rows:

====================  ===  ==================================================
model                 c_i  components
====================  ===  ==================================================
hard_finger           3    forces along n, t1, t2
soft_finger           4    + moment about the normal n
complete              6    forces and moments along n, t1, t2
planar_hard_finger    2    forces along the two in-plane axes
planar_soft_finger    3    + moment about z (the plane's normal)
====================  ===  ==================================================

For planar problems the frame is (n, z x n, z) with n in the XY plane, or the world axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .vectors import cross

__all__ = ["CONTACT_MODELS", "PLANAR_MODELS", "FRAMES", "ContactInfo", "selection", "contact_frame"]

#: rows of the 6-D frame wrench that each model keeps
CONTACT_MODELS: dict[str, tuple[int, ...]] = {
    "hard_finger": (0, 1, 2),
    "soft_finger": (0, 1, 2, 3),
    "complete": (0, 1, 2, 3, 4, 5),
    "planar_hard_finger": (0, 1),
    "planar_soft_finger": (0, 1, 5),
}
PLANAR_MODELS = ("planar_hard_finger", "planar_soft_finger")
FRAMES = ("contact", "world")


def selection(model: str) -> np.ndarray:
    """The (c_i, 6) matrix that picks a model's components from the frame wrench."""
    return np.eye(6)[list(CONTACT_MODELS[model])]


def contact_frame(normal, tangent, *, frames: str, planar: bool) -> np.ndarray:
    """3x3 matrix whose columns are the contact frame axes (world coordinates, reference).

    ``normal`` points into the object; ``tangent`` is any vector orthogonal to it (MuJoCo's
    first tangent). ``frames="world"`` gives the identity.
    """
    if frames == "world":
        return np.eye(3)
    n = np.asarray(normal, dtype=float)
    if planar:
        n = np.array([n[0], n[1], 0.0])
        n /= np.linalg.norm(n)
        z = np.array([0.0, 0.0, 1.0])
        return np.column_stack([n, cross(z, n), z])
    n = n / np.linalg.norm(n)
    t1 = np.asarray(tangent, dtype=float)
    t1 = t1 - (t1 @ n) * n
    t1 /= np.linalg.norm(t1)
    return np.column_stack([n, t1, cross(n, t1)])


@dataclass(frozen=True)
class ContactInfo:
    """One contact of the analysis, as the report shows it (world coordinates, reference)."""

    index: int
    hand_body: str
    object_body: str
    hand_geom: str
    object_geom: str
    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    frame: tuple[tuple[float, ...], ...]  # rows: the frame axes n, t1, t2
    model: str
    preload: tuple[float, ...]
    distance: float
    #: (sliding, torsional [m]) friction coefficients (graspkit.model.friction)
    friction: tuple[float, float] = (1.0, 0.005)

    def to_dict(self) -> dict:
        return {
            "index": self.index,
            "hand_body": self.hand_body,
            "object_body": self.object_body,
            "hand_geom": self.hand_geom,
            "object_geom": self.object_geom,
            "point": list(self.point),
            "normal": list(self.normal),
            "frame": [list(r) for r in self.frame],
            "model": self.model,
            "preload": list(self.preload),
            "distance": self.distance,
            "friction": list(self.friction),
        }
