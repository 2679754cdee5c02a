"""The Fundamental Grasp Matrix Phi* of eq. (14), for any actuation chain.

For the paper's soft synergy (the default actuation) the variables (columns) are, in the order
of MODEL_CONVENTIONS.md::

    dphi = [dfc, dtau, deta, du, dq, dsigma, dw, dsigma_r]

and the equations (row blocks), in the order of eq. (14)::

    object_equilibrium   (2)        G dfc + U_g du + dw                       = 0
                                    (+ Q_g dq for rolling contacts, whose points move with q)
    hand_equilibrium     (8)       -J^T dfc + dtau - U_j du - Q_j dq          = 0
    contact_law          (9)        dfc + K_c G^T du - K_c J dq               = 0
    joint_elasticity     (10)+(11)  dtau + K_q dq - K_q S dsigma              = 0
    synergy_equilibrium  (12)      -S^T dtau + deta - Sigma dsigma            = 0
    synergy_elasticity   (13)       deta + K_sigma dsigma - K_sigma dsigma_r  = 0

r_Phi = #fc + 2#q + 2#sigma + #w rows, c_Phi = #fc + 2#q + 3#sigma + 2#w columns (eq. 15).
Other actuation chains (:mod:`graspkit.model.actuation`) keep the first three row blocks and bring
their own; the columns are the forces, the displacements, then the inputs (dw and the
actuation's reference), always with one name per block.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.actuation import Actuation, actuation
from ..model.grasp_model import GraspModel
from ..model.layout import BlockLayout
from .linalg import identity

__all__ = ["VARIABLES", "EQUATIONS", "EQUATION_NUMBERS", "FGM", "assemble_fgm"]

VARIABLES: tuple[str, ...] = ("fc", "tau", "eta", "u", "q", "sigma", "w", "sigma_r")
EQUATIONS: tuple[str, ...] = (
    "object_equilibrium",
    "hand_equilibrium",
    "contact_law",
    "joint_elasticity",
    "synergy_equilibrium",
    "synergy_elasticity",
)
#: the paper's equation number of each row block of eq. (14)
EQUATION_NUMBERS = {e.name: e.number for e in actuation().equations}


@dataclass(frozen=True)
class FGM:
    """A Fundamental Grasp Matrix with named row (equation) and column (variable) blocks.

    ``matrix`` has shape (rows.total, cols.total). Build it with :func:`assemble_fgm`; slice it
    with :meth:`block`. It is a plain value: print it, save it, or hand it to another solver.
    """

    matrix: np.ndarray
    rows: BlockLayout
    cols: BlockLayout
    #: the actuation chain the FGM was built for (its reference and force inputs, its level)
    actuation: Actuation = field(default_factory=actuation, repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.matrix.shape

    def block(self, equation: str, variable: str) -> np.ndarray:
        """The coefficient block of ``variable`` in ``equation`` (a read-only view)."""
        return self.matrix[self.rows.slice(equation), self.cols.slice(variable)]

    def columns(self, variables) -> np.ndarray:
        """The columns of the named variables, in the order given (a read-only view when they
        are adjacent in the FGM's order, else a copy)."""
        span = self.cols.span(variables)
        return self.matrix[:, span] if span is not None else self.matrix[:, self.cols.indices(variables)]

    def residual(self, dphi) -> np.ndarray:
        """Phi* dphi per equation; ``dphi`` is a vector or a mapping of named blocks."""
        vector = self.cols.join(dphi) if isinstance(dphi, dict) else np.asarray(dphi, dtype=float)
        return self.matrix @ vector


def assemble_fgm(model: GraspModel) -> FGM:
    """Assemble eq. (14), or its analogue for ``model.actuation``, from a :class:`GraspModel`."""
    act = model.actuation
    sz = model.sizes
    cols = BlockLayout(act.variable_names, tuple(sz[v] for v in act.variable_names))
    rows = BlockLayout(act.equation_names, tuple(model.size_of[e.size] for e in act.equations))
    M = np.zeros((rows.total, cols.total))
    params = model.parameters()
    eye = lambda key: identity(model.size_of[key])  # noqa: E731 (read-only: the blocks are copied in)
    written = set()
    for e in act.equations:
        for variable, recipe in e.terms:
            term = recipe(params, eye)
            if term is None:  # an optional parameter the model does not have
                continue
            if (e.name, variable) in written:
                M[rows.slice(e.name), cols.slice(variable)] += term
            else:  # the block's first term: a copy (cheaper than adding to the zeros)
                M[rows.slice(e.name), cols.slice(variable)] = term
                written.add((e.name, variable))
    M.setflags(write=False)
    return FGM(M, rows, cols, act)
