"""From a grasp spec (TOML) and its MJCF scene to a grasp model: compile the scene in MuJoCo,
reach the reference, detect the contacts, read the actuation the MJCF defines, and extract G, J
and the preload terms by finite differences over material contact points (a :class:`Grasp`)."""

from .._lazy import exporter

_EXPORTS = {
    "Grasp": "grasp", "load_grasp": "grasp",
    "GraspSpec": "spec", "load_spec": "spec", "parse_spec": "spec",
    "Scene": "scene", "load_scene": "scene",
    "Extraction": "extraction", "MaterialContact": "extraction", "extract": "extraction",
    "ContactInfo": "contact_models", "CONTACT_MODELS": "contact_models",
}
__all__ = list(_EXPORTS)
__getattr__ = exporter(__name__, _EXPORTS)
