"""Simulation: takes a :class:`~graspkit.scene.Grasp` and replays inputs in MuJoCo, in spring
mode (the paper's model, springs between material points) or contacts mode (MuJoCo's own
contacts), and gives the settled deviations and their comparison with eq. (18) (validation)."""

from .._lazy import exporter

_EXPORTS = {
    "SpringReplay": "springs", "ContactReplay": "contacts", "Replay": "settle", "Settle": "settle",
    "validate": "validation", "Validation": "validation", "Case": "validation", "unit_cases": "validation",
    "input_cases": "validation", "subspace_cases": "validation", "DEFAULT_AMPLITUDES": "validation",
}
__all__ = list(_EXPORTS)
__getattr__ = exporter(__name__, _EXPORTS)
