"""Steering a grasp along its equilibrium manifold (Sec. 5 of the paper, after its ref. [18]).

Where Phi_d is invertible, the inputs (dw and the chain's reference input dr) parametrize the
manifold of eq. (27) locally. A steered path is a sequence of its points, s = 0 (the reference)
to s = 1, found by predictor-corrector continuation:

1. at the current point the manifold's Jacobian gives the local canonical form,
   dx = -Phi_i(x) d(dw, dr), i.e. the current W and R blocks of eq. (19);
2. the goal (:class:`ObjectMotion`, :class:`FrictionMargin`, :class:`ForcePattern`,
   :class:`LoadPath`) chooses the input increment that takes its quantity to its value at
   s + ds through those blocks;
3. the tangent is the predictor, Newton's method (:func:`graspkit.sim.manifold.solve_equilibrium`,
   started with the current Jacobian) the corrector; the step halves when Newton struggles
   and grows back when it is easy; at s = 1 the same increments polish the end point until
   the goal holds to 1e-9 of its size.

Every point is checked against the contacts' friction cones (:mod:`graspkit.model.friction`):
where a contact would slip or detach, the path stops at the cone's boundary (found by
bisection of the last step) and says which contact, and at what fraction of the path.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize

from ..errors import InputError
from .manifold import EquilibriumError, Manifold, solve_equilibrium

__all__ = ["PathPoint", "SteeredPath", "Local", "ObjectMotion", "FrictionMargin", "ForcePattern", "LoadPath", "goal_of",
           "steer"]


@dataclass(frozen=True)
class PathPoint:
    """One point of a steered path: ``s`` its fraction; ``inputs`` the deviations dw and
    d<reference> from the reference; ``values`` every FGM variable's deviation; ``residual``
    the relative residual of eq. (27); ``margins`` the friction margin per contact [N];
    ``cond`` the condition estimate of the manifold's Jacobian there."""

    s: float
    inputs: dict
    values: dict
    residual: float
    margins: np.ndarray
    cond: float

    def to_dict(self, fc0: np.ndarray, q0: np.ndarray) -> dict:
        v = self.values
        return {"s": self.s, "inputs": {("d" + k): a.tolist() for k, a in self.inputs.items()},
                "u": v["u"].tolist(), "q": (q0 + v["q"]).tolist(), "fc": (fc0 + v["fc"]).tolist(),
                "residual": self.residual, "margins": self.margins.tolist(), "cond": self.cond}


@dataclass(frozen=True)
class SteeredPath:
    """``reached``: the goal holds at the end; ``stopped``: None or why the path ended early."""

    goal: str
    reached: bool
    stopped: str | None
    points: tuple[PathPoint, ...]
    reference: str
    fc0: np.ndarray = field(repr=False)
    q0: np.ndarray = field(repr=False)
    wall_time: float = 0.0

    def to_dict(self) -> dict:
        return {"goal": self.goal, "reached": self.reached, "stopped": self.stopped, "reference_input": self.reference,
                "wall_time": self.wall_time, "path": [p.to_dict(self.fc0, self.q0) for p in self.points]}

    def report(self) -> str:
        end = self.points[-1]
        lines = [f"steering: {self.goal}",
                 f"{'reached' if self.reached else 'not reached'} in {len(self.points) - 1} steps"
                 + (f"; stopped: {self.stopped}" if self.stopped else ""),
                 f"end point (s = {end.s:.4g}): relative residual {end.residual:.1e}, cond {end.cond:.3g}"]
        for k, a in end.inputs.items():
            lines.append(f"  d{k:8s} = {np.array2string(a, precision=6, max_line_width=100)}")
        lines.append(f"  du       = {np.array2string(end.values['u'], precision=6, max_line_width=100)}")
        lines.append(f"  fc       = {np.array2string(self.fc0 + end.values['fc'], precision=6, max_line_width=100)}")
        lines.append(f"  margins  = {np.array2string(end.margins, precision=6, max_line_width=100)} [N]")
        return "\n".join(lines)


@dataclass(frozen=True)
class Local:
    """The canonical form at a point: d(v) = -(W[v] ddw + R[v] ddr) for every dependent v;
    ``jacobian`` is dF/dx there (the corrector's first Jacobian)."""

    W: dict
    R: dict
    jacobian: np.ndarray


@dataclass
class _Point:
    s: float
    x: np.ndarray
    dw: np.ndarray
    dr: np.ndarray
    values: dict
    residual: float
    cond: float


def local_form(mf: Manifold, p: _Point) -> Local:
    jx = mf.jacobian(p.x, p.dw, p.dr)
    phi = scipy.linalg.solve(jx, mf.input_jacobian(p.x, p.dw, p.dr))
    nw, dep = p.dw.size, mf.dependent
    return Local({n: phi[dep.slice(n), :nw] for n in dep.names}, {n: phi[dep.slice(n), nw:] for n in dep.names}, jx)


def _constrained(A: np.ndarray, b: np.ndarray, C: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, float]:
    """x with A x = b in the least-squares sense, and among those C x closest to d; returns
    (x, ||A x - b|| / max(||b||, tiny))."""
    x0, *_ = np.linalg.lstsq(A, b, rcond=1e-6)
    miss = float(np.linalg.norm(A @ x0 - b)) / max(float(np.linalg.norm(b)), 1e-300)
    N = scipy.linalg.null_space(A, rcond=1e-6) if A.size else np.eye(A.shape[1])
    if N.size and C.size:
        z, *_ = np.linalg.lstsq(C @ N, d - C @ x0, rcond=1e-6)
        x0 = x0 + N @ z
    return x0, miss


class ObjectMotion:
    """Move the object by ``target`` (#u: the virtual chain's values, e.g. (0, 0, 0.2) for a
    planar rotation of 0.2 rad) with the external wrench held, through the chain's inputs; among
    the inputs that do it, those that bring the contact forces back to the preload (the
    kinematic grasp displacements of a fully actuated hand)."""

    def __init__(self, target):
        self.target = np.asarray(target, dtype=float)
        if not np.any(self.target):
            raise InputError("the object motion target is zero: nothing to steer")
        self.description = f"object motion du = {self.target.tolist()} (wrench held)"

    def increment(self, local: Local, p: _Point, s_next: float):
        b = s_next * self.target - p.values["u"]
        dr, miss = _constrained(local.R["u"], -b, local.R["fc"], p.values["fc"])
        if miss > 1e-6 and np.linalg.norm(b) > 1e-12 * np.linalg.norm(self.target):
            return None, f"the chain's inputs cannot move the object along the target (R_u misses {miss:.1%} of the step)"
        return (np.zeros_like(p.dw), dr), None

    def error(self, p: _Point, s: float) -> float:
        return float(np.linalg.norm(p.values["u"] - s * self.target) / np.linalg.norm(self.target))


class ForcePattern:
    """Move the contact forces toward ``target`` (c,: absolute, by the hand on the object, in fc
    order) through the controllable internal forces (dw = 0); among the inputs that do it, those
    that keep the object where it is (a pure squeeze where there is one)."""

    def __init__(self, target, fc0):
        self.target, self.fc0 = np.asarray(target, dtype=float), np.asarray(fc0, dtype=float)
        if self.target.shape != self.fc0.shape:
            raise InputError(f"the force pattern has {self.target.size} entries; expected c = {self.fc0.size}")
        self.size = max(float(np.linalg.norm(self.target - self.fc0)), 1e-300)
        self.description = f"contact forces toward {np.round(self.target, 6).tolist()} (internal forces)"

    def increment(self, local: Local, p: _Point, s_next: float):
        b = self.fc0 + s_next * (self.target - self.fc0) - (self.fc0 + p.values["fc"])
        dr, _ = _constrained(local.R["fc"], -b, local.R["u"], p.values["u"])  # then the object back in place
        return (np.zeros_like(p.dw), dr), None

    def error(self, p: _Point, s: float) -> float:
        goal = self.fc0 + s * (self.target - self.fc0)
        return float(np.linalg.norm(self.fc0 + p.values["fc"] - goal)) / self.size


class FrictionMargin:
    """Scale the internal forces until the smallest friction margin is ``target`` [N]: each step
    moves the chain's reference along the direction that changes the smallest margins fastest
    (a small LP on the margins' rates through R_f)."""

    def __init__(self, target: float, cones, fc0):
        self.target, self.cones, self.fc0 = float(target), cones, np.asarray(fc0, float)
        self.start = float(np.min(cones.margins(self.fc0)))
        if not np.isfinite(self.target):
            raise InputError(f"the friction margin target must be a finite number [N]; got {target!r}")
        if abs(self.target - self.start) < 1e-12:
            raise InputError(f"the smallest friction margin is already {self.start:.6g} N")
        self.description = f"smallest friction margin {self.start:.6g} -> {self.target:.6g} N (internal forces)"

    def _goal(self, s: float) -> float:
        return self.start + s * (self.target - self.start)

    def increment(self, local: Local, p: _Point, s_next: float):
        fc = self.fc0 + p.values["fc"]
        margins = self.cones.margins(fc)
        rates = self._gradients(fc) @ (-local.R["fc"])  # d(margin_i)/d(dr), (n, #r)
        sign = 1.0 if self.target > self.start else -1.0
        low = float(np.min(margins))
        active = margins <= low + 0.05 * abs(self.target - self.start) + 1e-9
        d, rate = self._direction(sign * rates[active])
        if rate <= 1e-12:
            i = int(np.argmin(margins))
            return None, f"no controllable internal force changes the smallest friction margin (contact {i}) further"
        return (np.zeros_like(p.dw), d * (self._goal(s_next) - low) * sign / rate), None

    def _gradients(self, fc: np.ndarray) -> np.ndarray:
        h = 1e-7 * max(1.0, float(np.max(np.abs(fc))))
        grads = np.zeros((len(self.cones.B), fc.size))
        for k in range(fc.size):
            e = np.zeros(fc.size)
            e[k] = h
            grads[:, k] = (self.cones.margins(fc + e) - self.cones.margins(fc - e)) / (2 * h)
        return grads

    @staticmethod
    def _direction(rates: np.ndarray) -> tuple[np.ndarray, float]:
        """The unit (inf-norm) direction d maximizing min_i rates_i . d, and that minimum."""
        n = rates.shape[1]
        if n == 1:
            d = np.array([1.0 if np.min(rates[:, 0]) > -np.max(rates[:, 0]) else -1.0])
            return d, float(np.min(rates @ d))
        cost = np.zeros(n + 1)
        cost[-1] = -1.0  # maximize t
        A = np.hstack([-rates, np.ones((rates.shape[0], 1))])  # t - rates_i d <= 0
        res = scipy.optimize.linprog(cost, A_ub=A, b_ub=np.zeros(rates.shape[0]),
                                     bounds=[(-1, 1)] * n + [(None, None)], method="highs")
        return (res.x[:n], float(res.x[-1])) if res.success else (np.zeros(n), 0.0)

    def error(self, p: _Point, s: float) -> float:
        value = float(np.min(self.cones.margins(self.fc0 + p.values["fc"])))
        return abs(value - self._goal(s)) / abs(self.target - self.start)


class LoadPath:
    """Load the object along dw(s) = s ``dw`` (#w) while the chain's inputs hold it where it is
    (in the least-squares sense where they cannot hold every direction)."""

    def __init__(self, dw):
        self.dw = np.asarray(dw, dtype=float)
        if not np.any(self.dw):
            raise InputError("the load path is zero: nothing to steer")
        self.description = f"external load dw = {np.round(self.dw, 6).tolist()} (object held)"

    def increment(self, local: Local, p: _Point, s_next: float):
        ddw = s_next * self.dw - p.dw
        dr, *_ = np.linalg.lstsq(local.R["u"], p.values["u"] - local.W["u"] @ ddw, rcond=1e-6)
        return (ddw, dr), None

    def error(self, p: _Point, s: float) -> float:
        return float(np.linalg.norm(p.dw - s * self.dw) / np.linalg.norm(self.dw))


def goal_of(manifold: Manifold, *, target_u=None, target_margin=None, target_fc=None, load=None, target_w=None):
    """The one goal given: an object motion, a friction margin, a force pattern, a load factor K
    (dw = (K - 1) w0) or a load dw."""
    given = {k: v for k, v in dict(target_u=target_u, target_margin=target_margin, target_fc=target_fc, load=load,
                                   target_w=target_w).items() if v is not None}
    if len(given) != 1:
        raise InputError(f"give one steering goal (target_u, target_margin, target_fc, load or target_w); got "
                         f"{', '.join(given) or 'none'}")
    mf = manifold
    nw, c = mf.w0.size, mf.fc0.size
    for name, n in (("target_u", nw), ("target_w", nw), ("target_fc", c)):
        if name in given and np.asarray(given[name]).size != n:
            raise InputError(f"{name} has {np.asarray(given[name]).size} entries; expected {n} "
                             f"({'#u = #w' if n == nw else 'c, the contact force components'})")
    if target_u is not None:
        return ObjectMotion(target_u)
    if target_margin is not None:
        return FrictionMargin(target_margin, mf.grasp.friction_cones(), mf.fc0)
    if target_fc is not None:
        return ForcePattern(target_fc, mf.fc0)
    if load is not None:
        if not np.any(mf.w0):
            raise InputError("the reference carries no external load (w0 = -G fc = 0): give the load as target_w")
        if not np.isfinite(load) or load == 1:
            raise InputError(f"the load factor is {load!r}; expected a finite number other than 1 (the reference)")
        return LoadPath((load - 1.0) * mf.w0)
    return LoadPath(target_w)


def steer(manifold: Manifold, goal, *, steps: int = 20, tol: float = 1e-12, budget: float = 120.0,
          progress: Callable[[str], None] | None = None) -> SteeredPath:
    """Steer along the equilibrium manifold toward ``goal`` in at least ``steps`` steps (see the
    module doc); the wall-clock ``budget`` [s] bounds the whole path."""
    if steps < 1:
        raise InputError(f"steps is {steps}; expected a positive whole number")
    mf = manifold
    cones = mf.grasp.friction_cones()
    start = _time.perf_counter()
    zero_r = np.zeros(mf.nref)
    x0 = np.zeros(mf.dependent.total)
    point = _Point(0.0, x0, np.zeros_like(mf.w0), zero_r, mf.fgm.cols.split(mf.full(x0, np.zeros_like(mf.w0), zero_r)),
                   mf.reference_residual(), 1.0 / mf.reference_factor[2])
    points = [_record(mf, cones, point)]
    ds, s_max_step, stopped, polish, last_error = 1.0 / steps, 1.0 / steps, None, 0, np.inf
    outside = cones.violation(mf.fc0)
    if outside is not None:
        c = mf.grasp.contacts[outside[0]]
        stopped = f"contact {outside[0]} ({c.hand_body}/{c.hand_geom}) is outside its friction cone at the reference"
    last_report = start
    while stopped is None:
        if _time.perf_counter() - start > budget:
            stopped = f"the wall-clock budget of {budget:g} s ran out at {100 * point.s:.1f}% of the path"
            break
        polishing = point.s >= 1.0
        if polishing:
            error = goal.error(point, 1.0)
            if error <= 1e-9:
                break
            if polish and error > 0.5 * last_error:
                stopped = f"the goal cannot be met exactly: the inputs come no closer than {error:.2e} of its size"
                break
            last_error = error
        s_next = 1.0 if polishing else min(1.0, point.s + ds)
        local = local_form(mf, point)
        step, why = goal.increment(local, point, s_next)
        if step is None:
            stopped = f"{why}, at {100 * point.s:.1f}% of the path"
            break
        new, failure = _correct(mf, point, local, step, s_next, tol, budget - (_time.perf_counter() - start))
        if new is None:
            if polishing or ds < 1e-6:
                stopped = f"the path cannot go on at {100 * point.s:.1f}%: {failure}"
                break
            ds /= 2
            continue
        polish += polishing
        if polish > 20:
            stopped = "the end point does not settle on the goal (20 polishing steps)"
            break
        violation = cones.violation(mf.fc0 + new.values["fc"])
        if violation is not None:
            new, (i, kind) = _boundary(mf, cones, point, local, step, new, tol)
            points.append(_record(mf, cones, new))
            c = mf.grasp.contacts[i]
            stopped = f"contact {i} ({c.hand_body}/{c.hand_geom}) {kind} at {100 * new.s:.1f}% of the path"
            break
        point = new
        if polishing:  # the end point, corrected: it replaces the last one
            points[-1] = _record(mf, cones, point)
        else:
            points.append(_record(mf, cones, point))
        if progress is not None and _time.perf_counter() - last_report > 1.0:
            progress(f"steering: {100 * point.s:.1f}% of the path, {len(points) - 1} steps")
            last_report = _time.perf_counter()
        ds = min(s_max_step, ds * 1.5)
    reached = stopped is None and goal.error(point, 1.0) <= 1e-6
    if stopped is None and not reached:
        stopped = f"the goal is not reached: at the end it is off by {goal.error(point, 1.0):.2e} of its size"
    return SteeredPath(goal.description, reached, stopped, tuple(points), mf.reference, mf.fc0,
                       mf.qpos_ref[mf.hand_qpos].copy(), _time.perf_counter() - start)


def _correct(mf: Manifold, p: _Point, local: Local, step, s_next: float, tol: float, budget: float = 60.0):
    """(the next point, None) or (None, why) for the input increment ``step`` = (ddw, ddr)."""
    ddw, ddr = step
    dw, dr = p.dw + ddw, p.dr + ddr
    phi = {n: local.W[n] @ ddw + local.R[n] @ ddr for n in mf.dependent.names}
    guess = p.x - np.concatenate([phi[n] for n in mf.dependent.names])
    try:
        eq = solve_equilibrium(mf, w=dw, reference=dr, guess=guess, tol=tol, max_iter=12, jacobian=local.jacobian,
                               budget=max(budget, 0.0))
    except EquilibriumError as exc:
        return None, str(exc)
    x = np.concatenate([eq.values[n] for n in mf.dependent.names])
    return _Point(s_next, x, dw, dr, eq.values, eq.residual, eq.cond), None


def _boundary(mf, cones, p: _Point, local: Local, step, new: _Point, tol: float):
    """Bisect the step from ``p`` to ``new`` for the point where the worst margin is zero."""
    lo, hi, inside, outside = 0.0, 1.0, p, new
    for _ in range(60):
        t = 0.5 * (lo + hi)
        trial, _ = _correct(mf, p, local, (t * step[0], t * step[1]), p.s + t * (new.s - p.s), tol)
        if trial is None:
            break
        if cones.violation(mf.fc0 + trial.values["fc"]) is None:
            lo, inside = t, trial
        else:
            hi, outside = t, trial
        if hi - lo < 1e-10:
            break
    return inside, cones.violation(mf.fc0 + outside.values["fc"])


def _record(mf: Manifold, cones, p: _Point) -> PathPoint:
    return PathPoint(p.s, {"w": p.dw.copy(), mf.reference: p.dr.copy()}, p.values, p.residual,
                     cones.margins(mf.fc0 + p.values["fc"]), p.cond)
