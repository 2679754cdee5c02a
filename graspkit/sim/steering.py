"""Steering a grasp along its equilibrium manifold (Sec. 5 of the paper, after its ref. [18]).

Where Phi_d is invertible, the inputs (dw and the chain's reference input dr) parametrize the
manifold of eq. (27) locally. A goal (:class:`ObjectMotion`, :class:`FrictionMargin`,
:class:`ForcePattern`, :class:`LoadPath`) is a homotopy from the reference (s = 0) to the goal
(s = 1): equations that, with the manifold's, fix one point for every s, chosen once at the
reference from its canonical form (eq. 19): which directions of the object or of the contact
forces the inputs reach (by the analysis' rank tolerance), and what the other input directions
hold. The path is the same however it is walked (:mod:`graspkit.sim.continuation`): ``steps``
sets the largest step, each step stays within its bounds in the inputs and in the motion it
causes, and the first friction cone, joint range or ctrlrange the path reaches
(:mod:`graspkit.sim.path_limits`) is located on it by root finding, to 1e-12 of s.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from ..algebra.linalg import DEFAULT_RTOL
from ..errors import InputError
from .continuation import Bounds, Homotopy, PathError, PathState, Tracer
from .manifold import Manifold
from .path_limits import PathLimits

#: the largest goal a path takes: an object motion [m, rad], a force or load [N, N m]
MAX_MOTION, MAX_FORCE = 1e3, 1e9

__all__ = ["PathPoint", "SteeredPath", "ObjectMotion", "FrictionMargin", "ForcePattern", "LoadPath", "goal_of",
           "steer", "default_bounds"]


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
    held: str = ""  # what the path holds besides its goal (e.g. "object held in 2 of its 6 directions ...")
    bounds: Bounds | None = None
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        bounds = None if self.bounds is None else dict(vars(self.bounds))
        return {"goal": self.goal, "held": self.held, "reached": self.reached, "stopped": self.stopped,
                "reference_input": self.reference, "wall_time": self.wall_time, "step_bounds": bounds,
                "notes": list(self.notes), "path": [p.to_dict(self.fc0, self.q0) for p in self.points]}

    def _repr_html_(self) -> str:
        """In a notebook: the report's section, the goal and how far the path got first."""
        import html

        text = self.report()
        last = "; ".join(text.strip().splitlines()[:2])
        return (f"<h3>graspkit steered path</h3><p><b>{html.escape(last)}</b></p>"
                f"<pre>{html.escape(text)}</pre>")

    def report(self) -> str:
        end = self.points[-1]
        lines = [f"steering: {self.goal}" + (f" ({self.held})" if self.held else ""),
                 f"{'reached' if self.reached else 'not reached'} in {len(self.points) - 1} steps"
                 + (f"; stopped: {self.stopped}" if self.stopped else ""),
                 f"end point (s = {end.s:.4g}): relative residual {end.residual:.1e}, cond {end.cond:.3g}"]
        for k, a in end.inputs.items():
            lines.append(f"  d{k:8s} = {np.array2string(a, precision=6, max_line_width=100)}")
        lines.append(f"  du       = {np.array2string(end.values['u'], precision=6, max_line_width=100)}")
        lines.append(f"  fc       = {np.array2string(self.fc0 + end.values['fc'], precision=6, max_line_width=100)}")
        lines.append(f"  margins  = {np.array2string(end.margins, precision=6, max_line_width=100)} [N]")
        lines.extend(f"note: {n}" for n in self.notes)
        return "\n".join(lines)


def _rank_tolerance(mf) -> float:
    """The analysis' rank tolerance of the canonical form's maps (as its report prints them)."""
    phi = mf.canonical.phi_i
    return DEFAULT_RTOL * max(float(np.max(np.abs(phi), initial=0.0)), 1.0)


def _split(A: np.ndarray, zero: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(U_r, V_r, V_free) of A's SVD: the r output directions A reaches above ``zero``, the
    input directions that reach them, and the input directions that do not."""
    if A.size == 0:
        return np.zeros((A.shape[0], 0)), np.zeros((A.shape[1], 0)), np.eye(A.shape[1])
    U, S, Vt = np.linalg.svd(A)
    r = int(np.sum(S > zero))
    return U[:, :r], Vt[:r].T, Vt[r:].T


def _rest(A_free: np.ndarray, zero: float) -> tuple[np.ndarray, np.ndarray]:
    """For the input directions a goal does not use (A_free: what they move, per their
    coordinates): the directions of that variable to hold at zero, and the coordinates that move
    nothing (pinned at zero themselves)."""
    U, _, N = _split(A_free, zero)
    return U, N


class _Goal:
    """A goal: its :meth:`homotopy` at the reference (a :class:`~graspkit.sim.continuation.Homotopy`),
    its ``description`` and :meth:`error` (how far a path point is from the goal at s)."""

    description = ""

    def refusal(self, mf) -> str | None:
        return None


class ObjectMotion(_Goal):
    """Move the object by ``target`` (#u: the virtual chain's values, e.g. (0, 0, 0.2) for a
    planar rotation of 0.2 rad) with the external wrench held, through the chain's inputs: u =
    s target in every direction the inputs move the object; the inputs that do not move it keep
    the contact forces they change at the preload (the kinematic grasp displacements of a fully
    actuated hand)."""

    def __init__(self, target):
        self.target = np.asarray(target, dtype=float)
        if not np.all(np.isfinite(self.target)) or np.max(np.abs(self.target)) > MAX_MOTION:
            raise InputError(f"the object motion target {self.target.tolist()}: expected finite numbers of at most "
                             f"{MAX_MOTION:g} (m, rad)")
        if not np.any(self.target):
            raise InputError("the object motion target is zero: nothing to steer")
        self.description = f"object motion du = {self.target.tolist()}"

    def _parts(self, mf):
        zero = _rank_tolerance(mf)
        R = mf.canonical.R
        Ur, _, Vf = _split(R["u"], zero)
        miss = float(np.linalg.norm(self.target - Ur @ (Ur.T @ self.target)) / np.linalg.norm(self.target))
        return zero, R, Ur, Vf, miss

    def refusal(self, mf):
        *_, miss = self._parts(mf)
        if miss > 1e-6:
            return f"the chain's inputs cannot move the object along the target (R_u misses {miss:.1%} of it)"
        return None

    def homotopy(self, mf) -> Homotopy:
        zero, R, Ur, Vf, _ = self._parts(mf)
        P, N = _rest(R["fc"] @ Vf, zero)
        N = Vf @ N
        size, fsize = float(np.linalg.norm(self.target)), max(float(np.max(np.abs(mf.fc0), initial=0.0)), 1e-300)
        target = self.target

        def g(v, a, s):
            return np.concatenate([Ur.T @ (v["u"] - s * target) / size, P.T @ v["fc"] / fsize, N.T @ a])

        n_u = Ur.shape[0]
        free = "" if Ur.shape[1] == n_u else f"; the object's {n_u - Ur.shape[1]} other direction(s) follow"
        return Homotopy(np.eye(mf.nref), np.zeros_like(mf.w0), g, "wrench held" + free)

    def error(self, p, s: float) -> float:
        return float(np.linalg.norm(p.values["u"] - s * self.target) / np.linalg.norm(self.target))


class ForcePattern(_Goal):
    """Move the contact forces toward ``target`` (c,: absolute, by the hand on the object, in fc
    order) through the controllable internal forces (dw = 0): fc = fc0 + s (target - fc0) in
    every direction the inputs change them; the inputs that do not change them keep the object
    where it is (a pure squeeze where there is one)."""

    def __init__(self, target, fc0):
        self.target, self.fc0 = np.asarray(target, dtype=float), np.asarray(fc0, dtype=float)
        if self.target.shape != self.fc0.shape:
            raise InputError(f"the force pattern has {self.target.size} entries; expected c = {self.fc0.size}")
        if not np.all(np.isfinite(self.target)) or np.max(np.abs(self.target)) > MAX_FORCE:
            raise InputError(f"the force pattern {self.target.tolist()}: expected finite numbers of at most "
                             f"{MAX_FORCE:g} (N, N m)")
        self.size = max(float(np.linalg.norm(self.target - self.fc0)), 1e-300)
        self.description = f"contact forces toward {np.round(self.target, 6).tolist()} (internal forces)"

    def homotopy(self, mf) -> Homotopy:
        zero = _rank_tolerance(mf)
        R = mf.canonical.R
        Pf, _, Vf = _split(R["fc"], zero)
        Uu, N = _rest(R["u"] @ Vf, zero)
        N = Vf @ N
        delta, size = self.target - self.fc0, self.size

        def g(v, a, s):
            return np.concatenate([Pf.T @ (v["fc"] - s * delta) / size, Uu.T @ v["u"], N.T @ a])

        return Homotopy(np.eye(mf.nref), np.zeros_like(mf.w0), g, "wrench held, object kept in place")

    def error(self, p, s: float) -> float:
        goal = self.fc0 + s * (self.target - self.fc0)
        return float(np.linalg.norm(self.fc0 + p.values["fc"] - goal)) / self.size


class FrictionMargin(_Goal):
    """Scale the internal forces until the smallest friction margin is ``target`` [N], along the
    one input direction that changes the smallest margins fastest at the reference (a small LP on
    the margins' rates through R_f): min_i margin_i = start + s (target - start)."""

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

    def _direction_at_reference(self, mf) -> tuple[np.ndarray, float]:
        margins = self.cones.margins(self.fc0)
        rates = self._gradients(self.fc0) @ (-mf.canonical.R["fc"])  # d(margin_i)/d(dr), (n, #r)
        sign = 1.0 if self.target > self.start else -1.0
        active = margins <= float(np.min(margins)) + 0.05 * abs(self.target - self.start) + 1e-9
        d, rate = self._direction(sign * rates[active])
        return sign * d, rate

    def refusal(self, mf):
        _, rate = self._direction_at_reference(mf)
        if rate <= 1e-12:
            i = int(np.argmin(self.cones.margins(self.fc0)))
            return f"no controllable internal force changes the smallest friction margin (contact {i})"
        return None

    def homotopy(self, mf) -> Homotopy:
        d, _ = self._direction_at_reference(mf)
        span = abs(self.target - self.start)

        def g(v, a, s):
            return np.array([(float(np.min(self.cones.margins(self.fc0 + v["fc"]))) - self._goal(s)) / span])

        return Homotopy(d[:, None], np.zeros_like(mf.w0), g, "wrench held")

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

    def error(self, p, s: float) -> float:
        value = float(np.min(self.cones.margins(self.fc0 + p.values["fc"])))
        return abs(value - self._goal(s)) / abs(self.target - self.start)


class LoadPath(_Goal):
    """Load the object along dw(s) = s ``dw`` (#w) while the chain's inputs hold it where it is in
    every direction they move it (u held there exactly); the input directions that move it in no
    direction stay at the reference. Where the inputs move it in fewer directions than it has,
    the others give way, and the path's header says so."""

    def __init__(self, dw):
        self.dw = np.asarray(dw, dtype=float)
        if not np.all(np.isfinite(self.dw)) or np.max(np.abs(self.dw)) > MAX_FORCE:
            raise InputError(f"the load dw {self.dw.tolist()}: expected finite numbers of at most {MAX_FORCE:g} (N, N m)")
        if not np.any(self.dw):
            raise InputError("the load path is zero: nothing to steer")
        self.description = f"external load dw = {np.round(self.dw, 6).tolist()}"

    def homotopy(self, mf) -> Homotopy:
        Ur, _, Vf = _split(mf.canonical.R["u"], _rank_tolerance(mf))

        def g(v, a, s):
            return np.concatenate([Ur.T @ v["u"], Vf.T @ a])

        n_u, r = Ur.shape[0], Ur.shape[1]
        held = ("object held" if r == n_u else
                "inputs fixed: they move the object in no direction, so it gives way" if r == 0 else
                f"object held in the {r} of its {n_u} directions the inputs move it in; it gives way in the others")
        return Homotopy(np.eye(mf.nref), self.dw, g, held)

    def error(self, p, s: float) -> float:
        return float(np.linalg.norm(p.inputs["w"] - s * self.dw) / np.linalg.norm(self.dw))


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
        largest = MAX_FORCE / float(np.max(np.abs(mf.w0)))
        if not np.isfinite(load) or load == 1 or abs(load - 1.0) > largest:
            raise InputError(f"the load factor is {load!r}; expected a number other than 1 (the reference), of at most "
                             f"{largest:.3g} (a load of {MAX_FORCE:g} N)")
        return LoadPath((load - 1.0) * mf.w0)
    return LoadPath(target_w)


def default_bounds(mf: Manifold) -> Bounds:
    """A step's largest change: 0.05 of any input entry, 0.05 rad of any joint or object
    rotation, 2% of the scene's extent of any translation."""
    return Bounds(inputs=0.05, rotation=0.05, translation=0.02 * (float(mf.model.stat.extent) or 1.0))


def steer(manifold: Manifold, goal, *, steps: int = 20, tol: float = 1e-12, budget: float = 120.0,
          progress: Callable[[str], None] | None = None, bounds: Bounds | None = None) -> SteeredPath:
    """Steer along the equilibrium manifold toward ``goal`` (see the module doc): the goal's
    path (:mod:`graspkit.sim.continuation`) walked in at least ``steps`` steps of at most
    ``bounds`` (:func:`default_bounds`); the path stops at the first friction, joint-range or
    ctrl-range limit (:mod:`graspkit.sim.path_limits`), located on it. The wall-clock ``budget``
    [s] bounds the whole path."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise InputError(f"steps is {steps!r}; expected a positive whole number")
    mf = manifold
    start = _time.perf_counter()
    end = start + budget
    limits = PathLimits(mf)
    bounds = bounds or default_bounds(mf)
    why = goal.refusal(mf)
    homotopy = goal.homotopy(mf) if why is None else Homotopy(np.zeros((mf.nref, 0)), np.zeros_like(mf.w0),
                                                               lambda v, a, s: np.zeros(0), "")
    tracer = Tracer(mf, homotopy, bounds, tol=tol)
    p = tracer.start()
    points = [_record(mf, limits, tracer, p)]
    stopped = None if why is None else f"{why}, at 0.0% of the path"
    outside = limits.outside(p.values)
    if stopped is None and outside is not None:
        e, k = outside
        stopped = f"{e.what(k, p.values)}: already outside at the reference"
    ds_max = 1.0 / steps
    ds, last_report = ds_max, start
    while stopped is None and p.s < 1.0:
        if _time.perf_counter() > end:
            stopped = f"the wall-clock budget of {budget:g} s ran out at {100 * p.s:.1f}% of the path"
            break
        t = tracer.tangent(p)
        limit = tracer.step_limit(t)
        if limit < 1e-10:
            stopped = (f"at {100 * p.s:.4g}% of the path its steps would have to be below 1e-10 of it to stay within "
                       f"their bounds (inputs {bounds.inputs:g}, rotations {bounds.rotation:g} rad, translations "
                       f"{bounds.translation:g} m per step): the goal asks for more motion than a path of steps can give")
            break
        ds = min(ds, ds_max, 1.0 - p.s, limit)
        s_new = 1.0 if 1.0 - (p.s + ds) < 1e-12 else p.s + ds
        try:
            new = tracer.correct(p, p.z + (s_new - p.s) * t, s_new, end)
            excess = tracer.excess(p, new)
        except PathError as exc:
            new, excess, failure = None, np.inf, str(exc)
        if new is None or excess > 1.0:
            ds = 0.25 * ds if new is None else 0.9 * ds / excess
            if ds < 1e-10:
                stopped = (f"the path cannot go on at {100 * p.s:.4g}% (s = {p.s:.10g}): "
                           + (failure if new is None else "its steps do not stay within their bounds")
                           + f"; the Jacobian's condition there is {p.cond:.3g}: the grasp gives way (a limit point"
                           " of its equilibria) or the goal asks for what the inputs cannot do")
            continue
        new = tracer.factored(new)
        if new.det_sign != p.det_sign:
            stopped = (f"the path has a limit point between {100 * p.s:.4g}% and {100 * new.s:.4g}% (det of its "
                       "Jacobian changes sign): beyond it no equilibrium near the path holds the goal, the grasp gives "
                       "way or snaps through")
            break
        crossing = limits.first_crossing(p.values, new.values)
        if crossing is not None:
            e, k = crossing
            if progress is not None:
                progress(f"steering: locating the first limit ({e.name}) between s = {p.s:.6g} and {new.s:.6g}")
            try:
                at = tracer.locate(p, new, lambda v: float(e.margins(v)[k]), end)
            except (PathError, ValueError, RuntimeError) as exc:  # the limit lies in this step: say where, roughly
                at = p
                if progress is not None:
                    progress(f"steering: the limit could not be located within the step ({exc})")
            if at is not p:
                points.append(_record(mf, limits, tracer, at))
            stopped = f"{e.what(k, at.values)} at {100 * at.s:.4g}% of the path (s = {at.s:.12g})"
            p = at
            break
        p = new
        points.append(_record(mf, limits, tracer, p))
        ds = min(ds_max, 2.0 * ds)
        if progress is not None and _time.perf_counter() - last_report > 1.0:
            progress(f"steering: {100 * p.s:.1f}% of the path, {len(points) - 1} steps")
            last_report = _time.perf_counter()
    reached = stopped is None and p.s >= 1.0 and goal.error(points[-1], 1.0) <= 1e-6
    if stopped is None and not reached:
        stopped = f"the goal is not reached: at the end it is off by {goal.error(points[-1], 1.0):.2e} of its size"
    return SteeredPath(goal.description, reached, stopped, tuple(points), mf.reference, mf.fc0,
                       mf.qpos_ref[mf.hand_qpos].copy(), _time.perf_counter() - start, held=homotopy.held,
                       bounds=bounds, notes=tuple(limits.notes))


def _record(mf: Manifold, limits: PathLimits, tracer: Tracer, p: PathState) -> PathPoint:
    dw, dr = tracer.inputs(p.z, p.s)
    return PathPoint(p.s, {"w": dw.copy(), mf.reference: dr.copy()}, p.values, p.residual,
                     limits.cones.margins(mf.fc0 + p.values["fc"]), p.cond)
