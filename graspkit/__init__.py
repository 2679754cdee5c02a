"""graspkit: quasi-static analysis of robotic hands underactuated by soft synergies.

The pipeline, one subpackage a stage (each ``__init__`` says what it takes in and gives out):

- :mod:`graspkit.model`    the grasp model's matrices and its actuation chain (Sec. 2, 6)
- :mod:`graspkit.algebra`  the FGM (eq. 14), its canonical form (eqs. 16-21, GEROME-B) and the
                           decomposition of its solution space (Sec. 4)
- :mod:`graspkit.scene`    from a TOML spec and an MJCF scene to a grasp model (MuJoCo)
- :mod:`graspkit.sim`      replays in MuJoCo and validation against eq. (18)
- :mod:`graspkit.io`       matrix files, Rerun recordings, pictures
- top level                :mod:`graspkit.analysis` (the whole analysis and its report),
                           :mod:`graspkit.batch`, :mod:`graspkit.reference`, :mod:`graspkit.cli`

``import graspkit`` loads the model and the algebra only; the names of the stages that need
MuJoCo or Rerun (``load_grasp``, ``validate``, ``SpringReplay``, ...) are imported on first use.
"""

from ._lazy import exporter
from .algebra.canonical import CanonicalForm, canonical_form
from .algebra.decomposition import TASKS, Decomposition, Subspace, Task, decompose, solution_space, tasks_for
from .algebra.fgm import EQUATIONS, FGM, VARIABLES, assemble_fgm
from .algebra.gerome import gerome_b
from .errors import (
    GraspkitError,
    InputError,
    MatrixFileError,
    NoPivotError,
    SceneError,
    ShapeError,
    SimulationError,
    SingularFGMError,
    SpecError,
    StiffnessError,
)
from .model.actuation import PARTS, Actuation, actuation
from .model.friction import FrictionCones
from .model.grasp_model import GraspModel
from .model.synergy import SynergyMap

__version__ = "0.1.0"

#: names imported on first use: (module under graspkit) for each
_LAZY = {
    "analyze": "analysis", "Analysis": "analysis",
    "symbolic_gerome_b": "algebra.symbolic",
    "load_spec": "scene.spec", "GraspSpec": "scene.spec",
    "load_grasp": "scene.grasp", "Grasp": "scene.grasp",
    "SpringReplay": "sim.springs", "ContactReplay": "sim.contacts", "Replay": "sim.settle",
    "validate": "sim.validation", "Validation": "sim.validation",
    "Manifold": "sim.manifold", "solve_equilibrium": "sim.manifold", "steer": "sim.steering",
    "load_matrix_file": "io.matrixfile", "save_matrix_file": "io.matrixfile",
    "Recorder": "io.recording", "record_subspace": "io.recording", "render_grasp": "io.render",
    "render_path": "io.render",
    "run_batch": "batch",
}
__getattr__ = exporter(__name__, _LAZY)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "GraspModel",
    "SynergyMap",
    "FrictionCones",
    "FGM",
    "assemble_fgm",
    "VARIABLES",
    "EQUATIONS",
    "PARTS",
    "Actuation",
    "actuation",
    "tasks_for",
    "CanonicalForm",
    "canonical_form",
    "gerome_b",
    "Task",
    "TASKS",
    "Subspace",
    "Decomposition",
    "decompose",
    "solution_space",
    "GraspkitError",
    "InputError",
    "ShapeError",
    "StiffnessError",
    "MatrixFileError",
    "SingularFGMError",
    "NoPivotError",
    "SpecError",
    "SceneError",
    "SimulationError",
    *_LAZY,
]
