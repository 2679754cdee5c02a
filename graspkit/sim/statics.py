"""Validation by statics: each replayed input's exact equilibrium, found on the equilibrium
manifold by Newton's method (:mod:`graspkit.sim.manifold`) instead of by simulating the motion
to it. The same model as spring mode (material-point springs, the actuation chain, w0 + dw),
without dynamics: a replay costs milliseconds, and its precision is Newton's tolerance instead
of a settling criterion. Spring mode stays as the dynamic check of the same equilibria.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..scene.grasp import Grasp
from .manifold import Manifold, solve_equilibrium
from .settle import Replay, Settle

__all__ = ["StaticReplay"]


class StaticReplay:
    """Statics-mode replay (see the module doc) with the interface of
    :class:`~graspkit.sim.springs.SpringReplay`: ``run(dw=, dref=)`` gives a :class:`Replay`
    whose ``settle`` records Newton's iterations (``steps``) and relative residual
    (``residual``); ``settled`` means converged. ``tolerance`` is the relative residual
    Newton must reach, ``budget`` [s] its wall-clock limit per solve."""

    mode = "statics"
    #: relative errors below this are the solve's resolution (see graspkit.sim.validation)
    precision = 1e-10
    #: recordings: one frame per solve
    frame_period = 1.0

    def __init__(self, grasp: Grasp, *, tolerance: float = 1e-12, budget: float = 60.0):
        self.manifold = mf = Manifold(grasp)
        self.grasp = grasp
        self.model, self.data, self.forces = mf.model, mf.data, mf.forces
        self.fc0, self.w0, self.qpos_ref = mf.fc0, mf.w0, mf.qpos_ref
        self.reference, self.nref = mf.reference, mf.nref
        self.tolerance, self.budget = tolerance, budget
        self.notes: list[str] = []

    def settings(self) -> str:
        return f"mode statics (Newton on the equilibrium manifold), relative residual tolerance {self.tolerance:g}"

    def reference_residual(self) -> float:
        return self.manifold.reference_residual()

    def run(self, *, dw=None, dref=None, progress: Callable[[str], None] | None = None, on_frame=None,
            frame_every: float | None = None) -> Replay:
        """The equilibrium for the inputs; ``on_frame(t, replay, state)`` is called once, at it."""
        mf = self.manifold
        eq = solve_equilibrium(mf, w=dw, reference=dref, tol=self.tolerance, budget=self.budget)
        outputs = {name: eq.values[name] for name in mf.dependent.names}
        if on_frame is not None:
            mf.place(outputs["q"], outputs["u"])
            on_frame(0.0, self, {"fc": self.fc0 + outputs["fc"], "residual": np.array([eq.residual])})
        settle = Settle(True, 0.0, eq.iterations, eq.residual, 0.0, 0.0, 0.0, self.tolerance, eq.wall_time)
        return Replay(outputs, settle)
