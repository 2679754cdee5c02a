"""Grasp quality: takes a grasp model (G, J, S, its canonical form and decomposition) and the
contacts' friction cones; gives SynGrasp's quality indices and manipulability ellipsoids, the
compliance ellipsoid, GraspIt!'s grasp wrench space measures and SoftGrasp's classification."""

from .classification import Classification, classify
from .ellipsoids import Ellipsoid, compliance_ellipsoid, force_manipulability, kinematic_manipulability
from .indices import QualityIndices, quality_indices
from .summary import GraspQuality, assess
from .wrench_space import WrenchSpace, torque_scale, wrench_space

__all__ = ["QualityIndices", "quality_indices", "Ellipsoid", "kinematic_manipulability", "force_manipulability",
           "compliance_ellipsoid",
           "WrenchSpace", "wrench_space", "torque_scale", "Classification", "classify", "GraspQuality", "assess"]
