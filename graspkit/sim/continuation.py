"""Continuation along the equilibrium manifold: a goal's path, whatever the step count.

A goal is a homotopy (:class:`Homotopy`): the inputs are dw = s w_goal and dr = D a, with a the
goal's own unknowns, and the goal adds as many equations g(values, a, s) = 0 as a has entries.
With the manifold's equations F(x; dw, dr) = 0 (eq. 27) they make the square system

    H(z, s) = [F(x; s w_goal, D a); g(x, a, s)] = 0,    z = (x, a),

whose solution z(s) is the path: one point for each s, so the path, its end and its events do
not depend on how it is walked. :class:`Tracer` walks it from s = 0 by predictor-corrector
continuation: the tangent dz/ds = -H_z^-1 H_s predicts, Newton's method corrects (to the
problem's own rounding floor when that is above the tolerance asked), and every step is bounded
so that no input and no joint or object coordinate moves by more than its bound
(:class:`Bounds`). An event (a friction margin, a joint's or an actuator's range, :mod:`graspkit.sim.path_limits`)
that crosses zero within a step is located by Brent's method on s, each trial a point of the
path, to 1e-12 of s: the path stops there. A sign change of det H_z between two points is a limit
point of the path (it turns back in s): beyond it no equilibrium near the path holds the goal.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from .manifold import Manifold, backtrack, rounding_floor

__all__ = ["Homotopy", "Bounds", "PathState", "PathError", "Tracer"]

#: an event is located to this absolute precision in s
EVENT_XTOL = 1e-12
#: Newton's method that can no longer descend within this factor of its tolerance has reached
#: the rounding of the residual's evaluation (exact Jacobian, backtracking exhausted)
STALL = 1e3


@dataclass(frozen=True)
class Homotopy:
    """A goal as equations (see the module doc): ``D`` (#r, #a) maps the goal's unknowns a to
    the chain's reference input; ``load`` is dw at s = 1; ``g(values, a, s)`` the goal's
    equations (#a,), each relative to the goal's own size; ``held`` says what the path holds."""

    D: np.ndarray
    load: np.ndarray
    g: Callable[[dict, np.ndarray, float], np.ndarray]
    held: str


@dataclass(frozen=True)
class Bounds:
    """The largest change of one step: ``inputs`` of any entry of dr, ``rotation`` of any hinge
    joint or object rotation [rad], ``translation`` of any slide joint or object translation [m]."""

    inputs: float
    rotation: float
    translation: float


@dataclass
class PathState:
    s: float
    z: np.ndarray
    values: dict
    residual: float
    cond: float
    lu: tuple | None = None
    det_sign: float = 1.0


class PathError(Exception):
    """The corrector found no point of the path at this s."""


class Tracer:
    """Walks a :class:`Homotopy` on a :class:`~graspkit.sim.manifold.Manifold` (module doc)."""

    def __init__(self, mf: Manifold, homotopy: Homotopy, bounds: Bounds, *, tol: float = 1e-12):
        self.mf, self.h, self.bounds, self.tol = mf, homotopy, bounds, tol
        self.nx, self.na = mf.dependent.total, homotopy.D.shape[1]
        self.floor = 4.0 * mf.reference_residual_value
        dep = mf.dependent
        self._rot = np.zeros(self.nx, bool)
        self._trans = np.zeros(self.nx, bool)
        m = mf.model
        for name, dofs in (("q", mf.hand_dofs), ("u", mf.object_dofs)):
            if name in dep:
                slide = m.jnt_type[m.dof_jntid[dofs]] == 2  # mjJNT_SLIDE
                if name == "u":
                    slide = np.array([k < 3 for k in range(len(dofs))]) if len(dofs) == 6 else slide
                sl = dep.slice(name)
                self._trans[sl], self._rot[sl] = slide, ~slide

    # --- the system ---------------------------------------------------------------------------
    def inputs(self, z: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
        return s * self.h.load, self.h.D @ z[self.nx:]

    def values(self, z: np.ndarray, s: float) -> dict:
        dw, dr = self.inputs(z, s)
        return self.mf.fgm.cols.split(self.mf.full(z[: self.nx], dw, dr))

    def residual(self, z: np.ndarray, s: float) -> tuple[np.ndarray, float]:
        """H(z, s) with F divided by its force scale, and the relative residual max|H|."""
        dw, dr = self.inputs(z, s)
        f = self.mf.residual(z[: self.nx], dw, dr) / self.mf.scale(dw, dr)
        g = self.h.g(self.values(z, s), z[self.nx:], s)
        out = np.concatenate([f, g])
        return out, float(np.max(np.abs(out))) if out.size else 0.0

    def jacobian(self, z: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
        """(H_z, H_s) at (z, s): the manifold's dF/dx and dF/d(dw, dr) (its own differences),
        the goal's rows by central differences."""
        mf, nx = self.mf, self.nx
        dw, dr = self.inputs(z, s)
        scale = mf.scale(dw, dr)
        x, a = z[:nx], z[nx:]
        Fx = mf.jacobian(x, dw, dr) / scale
        Fi = mf.input_jacobian(x, dw, dr) / scale
        nw = dw.size
        Fa, Fs = Fi[:, nw:] @ self.h.D, Fi[:, :nw] @ self.h.load
        Gz = np.empty((self.na, z.size))
        for k in range(z.size):
            hk = 1e-6 * max(1.0, abs(z[k]))
            e = z.copy()
            e[k] += hk
            plus = self.h.g(self.values(e, s), e[nx:], s)
            e[k] -= 2 * hk
            Gz[:, k] = (plus - self.h.g(self.values(e, s), e[nx:], s)) / (2 * hk)
        hs = 1e-7
        Gs = (self.h.g(self.values(z, s + hs), a, s + hs) - self.h.g(self.values(z, s - hs), a, s - hs)) / (2 * hs)
        Hz = np.block([[Fx, Fa], [Gz]]) if self.na else Fx
        return Hz, np.concatenate([Fs, Gs])

    # --- points -------------------------------------------------------------------------------
    def start(self) -> PathState:
        z = np.zeros(self.nx + self.na)
        _, norm = self.residual(z, 0.0)
        return self.factored(PathState(0.0, z, self.values(z, 0.0), norm, 1.0))

    def factored(self, p: PathState) -> PathState:
        """``p`` with H_z's factors, condition and determinant sign at it."""
        Hz, Hs = self.jacobian(p.z, p.s)
        lu, piv = scipy.linalg.lu_factor(Hz, check_finite=False)
        anorm = float(np.abs(Hz).sum(axis=0).max(initial=0.0))
        rcond = scipy.linalg.lapack.dgecon(lu, anorm, norm="1")[0] if anorm > 0 else 0.0
        diag = np.diag(lu)
        sign = float(np.prod(np.sign(diag)) * (-1) ** int(np.sum(piv != np.arange(piv.size))))
        p.lu, p.cond, p.det_sign = (lu, piv, Hs, float(np.abs(Hz).max(initial=0.0))), (1.0 / rcond if rcond > 0 else np.inf), sign
        return p

    def tangent(self, p: PathState) -> np.ndarray:
        lu, piv, Hs, _ = p.lu
        return -scipy.linalg.lu_solve((lu, piv), Hs, check_finite=False)

    def step_limit(self, t: np.ndarray) -> float:
        """The largest ds for which the tangent ``t`` moves nothing by more than its bound."""
        b, nx = self.bounds, self.nx
        dr = self.h.D @ t[nx:]
        rates = [np.max(np.abs(dr)) / b.inputs if dr.size else 0.0,
                 np.max(np.abs(t[:nx][self._rot]), initial=0.0) / b.rotation,
                 np.max(np.abs(t[:nx][self._trans]), initial=0.0) / b.translation]
        rate = max(rates)
        return np.inf if rate <= 0 else 1.0 / rate

    def excess(self, p: PathState, new: PathState) -> float:
        """How far the step from ``p`` to ``new`` goes beyond its bounds (<= 1: within them)."""
        b, nx = self.bounds, self.nx
        dz = new.z - p.z
        dr = self.h.D @ dz[nx:]
        return max(np.max(np.abs(dr), initial=0.0) / b.inputs, np.max(np.abs(dz[:nx][self._rot]), initial=0.0) / b.rotation,
                   np.max(np.abs(dz[:nx][self._trans]), initial=0.0) / b.translation)

    def correct(self, base: PathState, guess: np.ndarray, s: float, budget_end: float, max_iter: int = 16) -> PathState:
        """The point of the path at ``s`` by Newton's method from ``guess`` (chord: ``base``'s
        factors, re-factored where they no longer fit); raises :class:`PathError`."""
        z = guess.copy()
        f, norm = self.residual(z, s)
        lu = base.lu
        refactored = False
        for it in range(max_iter + 1):
            tol = max(self.tol, self.floor, rounding_floor(lu[3], z))
            if norm <= tol:
                out = PathState(s, z, self.values(z, s), norm, base.cond)
                return out
            if it == max_iter or not np.isfinite(norm):
                break
            if _time.perf_counter() > budget_end:
                raise PathError(f"the wall-clock budget ran out in Newton's method at s = {s:.6g}")
            step = -scipy.linalg.lu_solve(lu[:2], f, check_finite=False)
            accepted, trial, f_trial, n_trial = backtrack(lambda trial: self.residual(trial, s), z, step, norm)
            slow = not accepted or n_trial > 0.25 * norm
            if accepted:
                z, f, norm = trial, f_trial, n_trial
            if slow:
                if refactored and not accepted:
                    if norm <= STALL * tol:  # no descent left: the residual is the evaluation's own rounding
                        return PathState(s, z, self.values(z, s), norm, base.cond)
                    break
                lu = self.factored(PathState(s, z, {}, norm, 1.0)).lu
                refactored = True
        raise PathError(f"Newton's method found no point of the path at s = {s:.6g} (relative residual {norm:.1e}, "
                        f"its floor {max(self.tol, self.floor, rounding_floor(lu[3], z)):.1e})")

    def locate(self, lo: PathState, hi: PathState, event: Callable[[dict], float], budget_end: float) -> PathState:
        """The point between ``lo`` (event >= 0) and ``hi`` (event < 0) where ``event`` is zero,
        to :data:`EVENT_XTOL` of s (Brent's method; each trial a corrected point of the path)."""
        cache = {}

        def f(s):
            w = (s - lo.s) / (hi.s - lo.s)
            p = self.correct(lo, (1 - w) * lo.z + w * hi.z, s, budget_end)
            cache[s] = p
            return event(p.values)

        if event(lo.values) == 0.0:
            return lo
        root = scipy.optimize.brentq(f, lo.s, hi.s, xtol=EVENT_XTOL, rtol=4 * np.finfo(float).eps, maxiter=200)
        for s in (root, root - EVENT_XTOL, lo.s):  # the point on the inside: the event not yet negative
            if s not in cache and s > lo.s:
                f(s)
            p = cache.get(s, lo)
            if event(p.values) >= 0:
                return self.factored(p) if p is not lo else lo
        return lo
