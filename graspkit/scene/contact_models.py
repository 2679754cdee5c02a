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

__all__ = ["CONTACT_MODELS", "PLANAR_MODELS", "FRAMES", "ContactInfo", "selection", "contact_frame", "contact_frames"]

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
    """The (c_i, 6) matrix that picks a model's components from the frame wrench (read-only:
    one shared array per model)."""
    return _SELECTIONS[model]


def _selections() -> dict[str, np.ndarray]:
    out = {}
    for name, rows in CONTACT_MODELS.items():
        out[name] = np.eye(6)[list(rows)]
        out[name].setflags(write=False)
    return out


_SELECTIONS = _selections()


def contact_frame(normal, tangent, *, frames: str, planar: bool) -> np.ndarray:
    """3x3 matrix whose columns are the contact frame axes (world coordinates, reference).

    ``normal`` points into the object; ``tangent`` is any vector orthogonal to it (MuJoCo's
    first tangent). ``frames="world"`` gives the identity.
    """
    return contact_frames([normal], [tangent], frames=frames, planar=planar)[0]


def contact_frames(normals, tangents, *, frames: str, planar: bool) -> np.ndarray:
    """:func:`contact_frame` of every contact at once: shape (n, 3, 3)."""
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    if frames == "world":
        return np.tile(np.eye(3), (n.shape[0], 1, 1))
    if planar:  # n in the XY plane, then z x n, then z
        n = n * [1.0, 1.0, 0.0]
        n = n / np.linalg.norm(n, axis=1, keepdims=True)
        z = np.broadcast_to([0.0, 0.0, 1.0], n.shape)
        return np.stack([n, cross(z, n), z], axis=2)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    t = np.asarray(tangents, dtype=float).reshape(-1, 3)
    t = t - np.einsum("ij,ij->i", t, n)[:, None] * n
    t = t / np.linalg.norm(t, axis=1, keepdims=True)
    return np.stack([n, t, cross(n, t)], axis=2)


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
