"""Simulation: takes a :class:`~graspkit.scene.Grasp`; gives replays of inputs in MuJoCo (spring
mode, contacts mode) and exact statics on the equilibrium manifold (eq. 27: Newton, steering),
and their comparison with eq. (18) (validation)."""

from .._lazy import exporter

_EXPORTS = {
    "SpringReplay": "springs", "ContactReplay": "contacts", "Replay": "settle", "Settle": "settle",
    "validate": "validation", "Validation": "validation", "Case": "validation", "unit_cases": "validation",
    "input_cases": "validation", "subspace_cases": "validation", "DEFAULT_AMPLITUDES": "validation",
    "Manifold": "manifold", "Equilibrium": "manifold", "solve_equilibrium": "manifold", "StaticReplay": "statics",
    "steer": "steering", "SteeredPath": "steering", "ObjectMotion": "steering", "FrictionMargin": "steering",
    "ForcePattern": "steering", "LoadPath": "steering",
}
__all__ = list(_EXPORTS)
__getattr__ = exporter(__name__, _EXPORTS)
