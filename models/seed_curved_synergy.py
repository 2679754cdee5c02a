"""A configuration-dependent synergy for seed_curved_synergy.toml.

S(dsigma) is the synergy of the paper's eq. (31) at the reference (dsigma = 0) and bends with
dsigma: the distal joints close faster as the hand closes. graspkit calls S with the deviation
dsigma (#sigma,) from the reference and expects S, (#q, #sigma); with one synergy, S is the
derivative of the synergy map psi(sigma) = q_r.
"""

import numpy as np

S0 = np.array([[-0.65], [0.0], [-0.32], [-0.40], [0.65], [0.0], [0.32], [0.40]])
BEND = np.array([[0.0], [0.0], [-0.2], [-0.5], [0.0], [0.0], [0.2], [0.5]])


def S(dsigma):
    return S0 + BEND * float(dsigma[0])
