"""Exception hierarchy of graspkit.

Every error a user can cause is a :class:`GraspkitError`; its message names the input that was
wrong, what was expected and, where there is a finite set of them, the valid choices.
"""

from __future__ import annotations

__all__ = [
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
]


class GraspkitError(Exception):
    """Root of every error graspkit raises on purpose."""


class InputError(GraspkitError, ValueError):
    """An argument has a wrong value (non-finite, unknown name, wrong length...)."""


class ShapeError(InputError):
    """An array has a shape that does not fit the others."""


class StiffnessError(InputError):
    """A stiffness is not symmetric positive definite or has a form graspkit does not accept."""


class MatrixFileError(GraspkitError):
    """A matrix file (``.npz`` / ``.mat``) cannot be read or does not hold a grasp model."""


class SingularFGMError(GraspkitError):
    """Phi_d*, the FGM's block of dependent variables, is singular: no canonical form exists.

    ``variables`` and ``equations`` name the blocks that carry the (numerical) null vectors.
    """

    def __init__(self, message: str, *, variables: tuple[str, ...] = (), equations: tuple[str, ...] = ()):
        super().__init__(message)
        self.variables = variables
        self.equations = equations


class NoPivotError(GraspkitError):
    """GEROME-B found no block satisfying Definition 1 for the remaining equations."""


class SpecError(InputError):
    """A grasp spec (TOML) has an unknown key, a wrong type or a value outside its choices."""


class SceneError(GraspkitError):
    """The MJCF scene does not fit the spec (does not compile, unknown body, no contact...)."""


class SimulationError(GraspkitError):
    """A replay diverged, or cannot be set up for this grasp."""
