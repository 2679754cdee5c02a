"""graspkit: quasi-static analysis of robotic hands underactuated by soft synergies.

The pipeline, one module a stage:

- model loading   :mod:`graspkit.spec` (TOML grasp specs), :mod:`graspkit.scene` (MJCF, reference,
                  virtual chain, contacts), :mod:`graspkit.matrixfile` (``.npz`` / ``.mat``)
- extraction      :mod:`graspkit.contacts` (contact models and frames), :mod:`graspkit.extraction`
                  (G, J, Q_j, U_j, U_g), :mod:`graspkit.grasp` (spec -> grasp model)
- actuation       :mod:`graspkit.actuation` (chains of parts, Sec. 6), :mod:`graspkit.synergy`
                  (configuration-dependent synergies), :mod:`graspkit.couplings` (from the MJCF)
- FGM             :mod:`graspkit.model`, :mod:`graspkit.stiffness`, :mod:`graspkit.fgm` (eq. 14)
- canonical form  :mod:`graspkit.canonical` (eqs. 16-21), :mod:`graspkit.gerome` (Algorithm 1)
- decomposition   :mod:`graspkit.linalg`, :mod:`graspkit.decomposition` (Sec. 4)
- simulation      :mod:`graspkit.simulation` (spring mode), :mod:`graspkit.contactsim` (contacts
                  mode), :mod:`graspkit.validation` (against eq. 18)
- recording       :mod:`graspkit.recording` (Rerun), :mod:`graspkit.render` (PNG)
- reporting, CLI  :mod:`graspkit.analysis`, :mod:`graspkit.reference`, :mod:`graspkit.cli`

``import graspkit`` loads the algebra only: nothing here imports MuJoCo or Rerun.
"""

from .actuation import PARTS, Actuation, actuation
from .canonical import CanonicalForm, canonical_form
from .decomposition import TASKS, Decomposition, Subspace, Task, decompose, solution_space, tasks_for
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
]
