"""What MuJoCo's sticking friction determines in a contacts-mode replay of the rolling model.

MuJoCo's friction (with noslip) holds the tangential (and, for soft fingers, torsional)
directions of every contact rigidly: rows A over (q, u), A x = 0
(:func:`graspkit.model.stiffness.sticking_rows`). The rolling-contact model holds them by springs
:data:`~graspkit.model.stiffness.STICKING_RATIO` times the stiffest normal one. Both agree on
what the rigid limit determines, and only on that:

- **motions** in the null space of A: a motion with A x != 0 stretches the sticking springs in
  the model (O(1 / ratio) of the normal compliance's displacements) and is creep or solver
  resolution in MuJoCo. Where friction alone locks an object direction the whole prediction there
  is of that kind;
- **friction forces** in the range of A: combinations y with A^T y = 0 load nothing, so they are
  statically indeterminate. The model resolves them by its equal springs, MuJoCo by its solver;
  normal forces are compared whole.

:class:`Determinate` projects a replay's (or a prediction's) fc, q and u onto these parts, so a
validation compares them and reports the rest beside.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..model.stiffness import sticking_rows, sticking_structure
from ..scene.grasp import Grasp
from ..scene.rolling import normal_components

__all__ = ["Determinate", "sticking_system"]


def sticking_system(grasp: Grasp) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """(K_n, A, normals): MuJoCo's contacts as springs along the normals alone (K_c's normal
    stiffness n^T K_c n per contact), the rows A over (q, u) of the directions its friction
    holds, and each contact's unit normal in its block's components."""
    gm = grasp.model
    normals = [normal_components(mc, c.normal) for c, mc in zip(grasp.contacts, grasp.material)]
    sizes = [mc.size for mc in grasp.material]
    blocks, start = [], 0
    for n, size in zip(normals, sizes):
        sl = slice(start, start + size)
        start += size
        blocks.append(float(n @ gm.Kc[sl, sl] @ n) * np.outer(n, n))
    return scipy.linalg.block_diag(*blocks), sticking_rows(gm.J, gm.G, normals, sizes), normals


class Determinate:
    """Projections onto what sticking determines (see the module doc): ``forces`` over fc (normal
    components whole, friction onto the range of A), ``motions`` over (q, u) (onto the null space
    of A). ``indeterminate`` is the number of friction combinations A leaves free, ``locked`` the
    number of object directions it holds."""

    def __init__(self, A: np.ndarray, normals: list[np.ndarray], nq: int):
        rng, Z, self.locked = sticking_structure(A, A.shape[1] - nq)
        self.motions = Z @ Z.T
        self.indeterminate = A.shape[0] - rng.shape[1]
        T = scipy.linalg.block_diag(*[scipy.linalg.null_space(v[None, :]).T for v in normals]) if normals else np.zeros((0, 0))
        N = scipy.linalg.block_diag(*[np.outer(v, v) for v in normals]) if normals else np.zeros((0, 0))
        self.forces = N + T.T @ rng @ rng.T @ T
        self.nq = nq

    @property
    def trivial(self) -> bool:
        """True when A leaves no friction combination free and locks no object direction."""
        return self.indeterminate == 0 and self.locked == 0

    def __call__(self, outputs: dict) -> dict:
        """``outputs`` (deviations by variable) with fc, q and u replaced by their determinate parts."""
        out = dict(outputs)
        out["fc"] = self.forces @ np.asarray(outputs["fc"], float)
        x = self.motions @ np.concatenate([np.asarray(outputs["q"], float), np.asarray(outputs["u"], float)])
        out["q"], out["u"] = x[: self.nq], x[self.nq :]
        return out
