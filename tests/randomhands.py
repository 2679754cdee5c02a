"""Random grasp models for property tests: random hands, stiffnesses, synergies and preload."""

import numpy as np

from graspkit import GraspModel
from planar import random_planar_hand
from spatial import random_spatial_hand


def spd(rng, n, scale=10.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T / n + 0.5 * np.eye(n))


def random_model(seed: int, *, spatial: bool, fingers: int, joints: int, synergies: int | None) -> GraspModel:
    rng = np.random.default_rng(seed)
    if spatial:
        terms = random_spatial_hand(rng, fingers=fingers, joints=joints).terms()
    else:
        terms = random_planar_hand(rng, fingers=fingers, joints=joints, soft=True)
    nq = terms["J"].shape[1]
    ns = nq if synergies is None else min(synergies, nq)
    S = np.eye(nq) if synergies is None else rng.normal(size=(nq, ns))
    Sigma = 0.1 * rng.normal(size=(ns, ns)) if synergies is not None and rng.random() < 0.5 else None
    Kc = [spd(rng, s, 50.0) for s in terms["contact_sizes"]]
    return GraspModel(**terms, Kc=Kc, Kq=rng.uniform(1, 20, size=nq), Ks=spd(rng, ns), S=S, Sigma=Sigma)
