"""Files in and out: matrix files (``.npz``/``.mat``, SynGrasp's names) to and from a grasp model,
Rerun recordings (``.rrd``) of replays and subspaces, and PNG pictures of a grasp."""

from .._lazy import exporter

_EXPORTS = {
    "load_matrix_file": "matrixfile", "save_matrix_file": "matrixfile",
    "Recorder": "recording", "ValidationRecording": "recording", "record_subspace": "recording",
    "record_path": "recording", "render_grasp": "render", "render_path": "render",
}
__all__ = list(_EXPORTS)
__getattr__ = exporter(__name__, _EXPORTS)
