"""graspkit: quasi-static analysis of robotic hands underactuated by soft synergies.

The pipeline, one module a stage:

- :mod:`graspkit.model`          the matrix-level grasp model (G, J, S, stiffnesses, preload terms)
- :mod:`graspkit.fgm`            the Fundamental Grasp Matrix of eq. (14)
- :mod:`graspkit.canonical`      its canonical form (eqs. 16-21) and the named properties
- :mod:`graspkit.gerome`         GEROME-B (Sec. 3.3, Algorithm 1)
- :mod:`graspkit.decomposition`  the solution-space decomposition of Sec. 4
- :mod:`graspkit.matrixfile`     reading and writing ``.npz`` / ``.mat`` matrix files
- :mod:`graspkit.analysis`       one call for the whole analysis, and its report
- :mod:`graspkit.cli`            the ``graspkit`` command

Nothing here imports MuJoCo or Rerun; the algebra works on matrices alone.
"""

from .canonical import CanonicalForm, canonical_form
from .decomposition import TASKS, Decomposition, Subspace, Task, decompose, solution_space
from .errors import (
    GraspkitError,
    InputError,
    MatrixFileError,
    NoPivotError,
    ShapeError,
    SingularFGMError,
    StiffnessError,
)
from .fgm import EQUATIONS, FGM, VARIABLES, assemble_fgm
from .gerome import gerome_b
from .model import GraspModel

__version__ = "0.1.0"

__all__ = [
    "GraspModel",
    "FGM",
    "assemble_fgm",
    "VARIABLES",
    "EQUATIONS",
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
]
