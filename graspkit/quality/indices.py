"""SynGrasp's grasp quality indices (Malvezzi et al., SynGrasp; the survey of Roa and Suarez).

With G (#w, c) the grasp matrix, J (c, #q) the hand Jacobian, sigma_min/max the extreme singular
values, and H_O = (G^+)^T J = (G G^T)^-1 G J the map from joint motions to object motions of a
grasp with rigid contacts (G^+ = G^T (G G^T)^-1, G of full row rank):

- ``min_singular_value_G``            sigma_min(G)                          (SGminSVG)
- ``isotropy_index``                  sigma_min(G) / sigma_max(G)           (SGgraspIsotropyIndex)
- ``distance_singular_configuration`` sigma_min(H_O)                        (SGdistSingularConfiguration)
- ``manipulability_ellipsoid_volume`` sqrt(det(H_O H_O^T)) = prod sigma_i(H_O)  (SGmanipEllipsoidVolume)
- ``uniform_transformation``          sigma_max(H_O) / sigma_min(H_O)       (SGunifTransf; 1 is best)

For a hand with synergies the same indices in the synergy space use J S in place of J
(``synergy_space``): the object motions the synergies move, per unit synergy motion.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InputError

__all__ = ["QualityIndices", "quality_indices"]


@dataclass(frozen=True)
class QualityIndices:
    """The five indices of the module doc (floats; inf where H_O is singular)."""

    min_singular_value_G: float
    isotropy_index: float
    distance_singular_configuration: float
    manipulability_ellipsoid_volume: float
    uniform_transformation: float

    def to_dict(self) -> dict:
        return asdict(self)


def quality_indices(G: np.ndarray, J: np.ndarray) -> QualityIndices:
    """The indices of the module doc for G (#w, c) and J (c, #q), or J S (c, #sigma)."""
    G, J = np.asarray(G, dtype=float), np.asarray(J, dtype=float)
    if G.ndim != 2 or J.ndim != 2 or G.shape[1] != J.shape[0]:
        raise InputError(f"G {G.shape} and J {J.shape} must be matrices with G's columns = J's rows (c)")
    sg = np.linalg.svd(G, compute_uv=False)
    if sg.size < G.shape[0] or sg[-1] <= 1e-12 * sg[0]:
        raise InputError(f"G is not of full row rank (singular values {np.round(sg, 12).tolist()}): the object's "
                         "motions are not all seen by the contacts, and the indices on G^+ are undefined")
    HO = np.linalg.solve(G @ G.T, G @ J)
    sh = np.linalg.svd(HO, compute_uv=False)
    # H_O of full row rank by the SVD's own rounding: below it a singular value is 0, not noise
    zero = max(HO.shape) * np.finfo(float).eps * (float(sh[0]) if sh.size else 0.0)
    full = sh.size == HO.shape[0] and sh[-1] > zero
    smin = float(sh[-1]) if full else 0.0
    return QualityIndices(
        min_singular_value_G=float(sg[-1]),
        isotropy_index=float(sg[-1] / sg[0]),
        distance_singular_configuration=smin,
        manipulability_ellipsoid_volume=float(np.prod(sh)) if full else 0.0,
        uniform_transformation=float(sh[0] / smin) if full else float("inf"),
    )
