"""Random grasp models for property tests: random hands, stiffnesses, synergies and preload."""

import numpy as np
from planar import random_planar_hand
from spatial import random_spatial_hand

from graspkit import GraspModel


def spd(rng, n, scale=10.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T / n + 0.5 * np.eye(n))


def random_terms(rng, *, spatial: bool, fingers: int, joints: int) -> dict:
    """G, J, the preload terms and the contact sizes of a random planar or spatial hand."""
    if spatial:
        return random_spatial_hand(rng, fingers=fingers, joints=joints).terms()
    return random_planar_hand(rng, fingers=fingers, joints=joints, soft=True)


def random_model(seed: int, *, spatial: bool, fingers: int, joints: int, synergies: int | None) -> GraspModel:
    rng = np.random.default_rng(seed)
    terms = random_terms(rng, spatial=spatial, fingers=fingers, joints=joints)
    nq = terms["J"].shape[1]
    ns = nq if synergies is None else min(synergies, nq)
    S = np.eye(nq) if synergies is None else rng.normal(size=(nq, ns))
    Sigma = 0.1 * rng.normal(size=(ns, ns)) if synergies is not None and rng.random() < 0.5 else None
    Kc = [spd(rng, s, 50.0) for s in terms["contact_sizes"]]
    return GraspModel(**terms, Kc=Kc, Kq=rng.uniform(1, 20, size=nq), Ks=spd(rng, ns), S=S, Sigma=Sigma)


#: every valid actuation chain (graspkit.model.actuation)
CHAINS = (
    ("compliant_joints",),
    ("hard_synergy",),
    ("compliant_joints", "hard_synergy"),
    ("hard_synergy", "compliant_synergy"),
    ("compliant_joints", "hard_synergy", "compliant_synergy"),
    ("adaptive_synergy",),
    ("compliant_joints", "adaptive_synergy"),
)


def random_chain_model(seed: int, parts, *, spatial: bool = False, fingers: int = 2, joints: int = 3,
                       synergies: int = 2) -> GraspModel:
    """A random hand actuated by the chain ``parts``, with random parameters for each part."""
    rng = np.random.default_rng(seed)
    terms = random_terms(rng, spatial=spatial, fingers=fingers, joints=joints)
    nq = terms["J"].shape[1]
    ns = min(synergies, nq)
    params = {}
    if "compliant_joints" in parts:
        params["Kq"] = rng.uniform(1, 20, size=nq)
    if "hard_synergy" in parts:
        params["S"] = rng.normal(size=(nq, ns))
        params["Sigma"] = 0.1 * rng.normal(size=(ns, ns)) if rng.random() < 0.5 else None
    if "compliant_synergy" in parts:
        params["Ks"] = spd(rng, ns)
    if "adaptive_synergy" in parts:
        params["R"] = rng.normal(size=(ns, nq))
        params["Kt"] = rng.uniform(5, 50, size=ns)
        params["Ke"] = rng.uniform(0.5, 5, size=nq) if rng.random() < 0.7 else None
    Kc = [spd(rng, s, 50.0) for s in terms["contact_sizes"]]
    return GraspModel(**terms, Kc=Kc, actuation=parts, **params)
