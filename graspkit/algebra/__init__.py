"""The algebra of the Fundamental Grasp Matrix: takes a :class:`~graspkit.model.GraspModel`,
gives the FGM (eq. 14), its canonical form (eqs. 16-21, by LU or GEROME-B, numeric or symbolic)
and the decomposition of its solution space (Sec. 4). Pure numpy/scipy (sympy where exact)."""

from .canonical import CanonicalForm, canonical_form
from .decomposition import TASKS, Decomposition, Subspace, Task, decompose, solution_space, tasks_for
from .fgm import EQUATIONS, FGM, VARIABLES, assemble_fgm
from .gerome import gerome_b

__all__ = ["FGM", "assemble_fgm", "VARIABLES", "EQUATIONS", "CanonicalForm", "canonical_form", "gerome_b", "Task",
           "TASKS", "tasks_for", "Subspace", "Decomposition", "decompose", "solution_space"]
