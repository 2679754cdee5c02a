"""The Fundamental Grasp Matrix Phi* of eq. (14).

Variables (columns), in the order of MODEL_CONVENTIONS.md::

    dphi = [dfc, dtau, deta, du, dq, dsigma, dw, dsigma_r]

Equations (row blocks), in the order of eq. (14)::

    object_equilibrium   (2)        G dfc + U_g du + dw                       = 0
    hand_equilibrium     (8)       -J^T dfc + dtau - U_j du - Q_j dq          = 0
    contact_law          (9)        dfc + K_c G^T du - K_c J dq               = 0
    joint_elasticity     (10)+(11)  dtau + K_q dq - K_q S dsigma              = 0
    synergy_equilibrium  (12)      -S^T dtau + deta - Sigma dsigma            = 0
    synergy_elasticity   (13)       deta + K_sigma dsigma - K_sigma dsigma_r  = 0

r_Phi = #fc + 2#q + 2#sigma + #w rows, c_Phi = #fc + 2#q + 3#sigma + 2#w columns (eq. 15).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .layout import BlockLayout
from .model import GraspModel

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
EQUATION_NUMBERS = {
    "object_equilibrium": "(2)",
    "hand_equilibrium": "(8)",
    "contact_law": "(9)",
    "joint_elasticity": "(10)+(11)",
    "synergy_equilibrium": "(12)",
    "synergy_elasticity": "(13)",
}
#: the variable whose size each equation block has
EQUATION_SIZE_OF = {
    "object_equilibrium": "w",
    "hand_equilibrium": "q",
    "contact_law": "fc",
    "joint_elasticity": "q",
    "synergy_equilibrium": "sigma",
    "synergy_elasticity": "sigma",
}


@dataclass(frozen=True)
class FGM:
    """A Fundamental Grasp Matrix with named row (equation) and column (variable) blocks.

    ``matrix`` has shape (rows.total, cols.total). Build it with :func:`assemble_fgm`; slice it
    with :meth:`block`. It is a plain value: print it, save it, or hand it to another solver.
    """

    matrix: np.ndarray
    rows: BlockLayout
    cols: BlockLayout

    @property
    def shape(self) -> tuple[int, int]:
        return self.matrix.shape

    def block(self, equation: str, variable: str) -> np.ndarray:
        """The coefficient block of ``variable`` in ``equation`` (a read-only view)."""
        return self.matrix[self.rows.slice(equation), self.cols.slice(variable)]

    def columns(self, variables) -> np.ndarray:
        """The columns of the named variables, in the order given."""
        return self.matrix[:, self.cols.indices(variables)]

    def residual(self, dphi) -> np.ndarray:
        """Phi* dphi per equation; ``dphi`` is a vector or a mapping of named blocks."""
        vector = self.cols.join(dphi) if isinstance(dphi, dict) else np.asarray(dphi, dtype=float)
        return self.matrix @ vector


def assemble_fgm(model: GraspModel) -> FGM:
    """Assemble eq. (14) from a :class:`GraspModel`."""
    sz = model.sizes
    cols = BlockLayout(VARIABLES, tuple(sz[v] for v in VARIABLES))
    rows = BlockLayout(EQUATIONS, tuple(sz[EQUATION_SIZE_OF[e]] for e in EQUATIONS))
    M = np.zeros((rows.total, cols.total))

    def put(equation: str, variable: str, value) -> None:
        M[rows.slice(equation), cols.slice(variable)] = value

    G, J, S = model.G, model.J, model.S
    Kc, Kq, Ks = model.Kc, model.Kq, model.Ks
    put("object_equilibrium", "fc", G)
    put("object_equilibrium", "u", model.Ug)
    put("object_equilibrium", "w", np.eye(sz["w"]))
    put("hand_equilibrium", "fc", -J.T)
    put("hand_equilibrium", "tau", np.eye(sz["q"]))
    put("hand_equilibrium", "u", -model.Uj)
    put("hand_equilibrium", "q", -model.Qj)
    put("contact_law", "fc", np.eye(sz["fc"]))
    put("contact_law", "u", Kc @ G.T)
    put("contact_law", "q", -Kc @ J)
    put("joint_elasticity", "tau", np.eye(sz["q"]))
    put("joint_elasticity", "q", Kq)
    put("joint_elasticity", "sigma", -Kq @ S)
    put("synergy_equilibrium", "tau", -S.T)
    put("synergy_equilibrium", "eta", np.eye(sz["sigma"]))
    put("synergy_equilibrium", "sigma", -model.Sigma)
    put("synergy_elasticity", "eta", np.eye(sz["sigma"]))
    put("synergy_elasticity", "sigma", Ks)
    put("synergy_elasticity", "sigma_r", -Ks)
    M.setflags(write=False)
    return FGM(M, rows, cols)
