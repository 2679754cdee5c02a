"""The grasp model: the matrices of one grasp (G, J, the preload terms, the stiffnesses) and its
actuation chain (Sec. 2 and 6). Takes arrays, gives a validated :class:`GraspModel`; knows
nothing of MuJoCo, of the FGM's algebra or of any stage above it."""

from .actuation import PARTS, SOFT_SYNERGY, Actuation, actuation
from .grasp_model import GraspModel
from .layout import BlockLayout
from .stiffness import as_stiffness
from .synergy import SynergyMap

__all__ = ["GraspModel", "PARTS", "SOFT_SYNERGY", "Actuation", "actuation", "BlockLayout", "as_stiffness",
           "SynergyMap"]
