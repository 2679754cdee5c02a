"""Contact-force optimization over the controllable internal forces.

The contact forces for a reference input y (the chain's reference input dr: dsigma_r for the
soft synergy) and an external wrench dw are, from the canonical form (eq. 20),

    fc(y) = fc0 - W_f dw + E y,    E = -R_f

(the preload, the load's transmission, and the internal forces y controls). Per contact i, with
f its force and m its moment in the contact frame, n its normal, f_n = n . f, f_t the rest,
m_n = n . m (see :mod:`graspkit.model.friction`):

- ``socp`` (exact, convex): maximize t subject to, for every contact,
  ||(f_t / mu, m_n / mu_t)|| <= f_n - t  and  f_min <= f_n <= f_max: the reference input that
  keeps every contact furthest inside its (elliptic) cone, t the smallest friction margin [N].
  A second-order cone program, solved by Clarabel through cvxpy (the ``optimize`` extra). Its
  certificate is the KKT residual at the optimum, recomputed here from the constraints'
  gradients (multipliers by non-negative least squares on the active set).
- ``barrier`` (SynGrasp's ``SGVcost``, after Bicchi): minimize V(y) = sum_ij v(sigma_ij) with,
  per contact, sigma_1 = f_min - f_n, sigma_2 = |f| - f_max, sigma_3 = |f| / sqrt(1 + mu^2) - f_n
  (feasible: sigma <= 0), v(s) = 1 / (2 s^2) for s < -k and the quadratic extension
  3 s^2 / (2 k^4) + 4 s / k^3 + 3 / k^2 beyond; :func:`vcost` is SynGrasp's function itself.
  Torsional friction is not in SynGrasp's cost.

When no reference input keeps every contact inside its cone the result says so (``feasible``
False, with the best smallest margin).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ..errors import GraspkitError, InputError

__all__ = ["ForceOptimum", "InputLimits", "optimize_forces", "vcost", "METHODS"]

METHODS = ("socp", "barrier")
#: the KKT residual above which an SOCP optimum is not certified (relative to the force scale)
CERTIFIED = 1e-3


@dataclass(frozen=True)
class ForceOptimum:
    """``y`` the optimal reference input; ``fc`` the contact forces there; ``margins_before`` at
    y = 0 and ``margins`` at y [N]; ``feasible`` every contact inside its cone and within
    [f_min, f_max]; ``kkt_residual`` (socp) the optimum's certificate; ``cost`` (barrier)."""

    method: str
    y: np.ndarray
    fc: np.ndarray
    fc_before: np.ndarray
    margins_before: np.ndarray
    margins: np.ndarray
    normal_forces: np.ndarray
    feasible: bool
    fmin: float
    fmax: float
    kkt_residual: float | None = None
    cost: float | None = None
    note: str | None = None

    def to_dict(self) -> dict:
        return {"method": self.method, "y": self.y.tolist(), "fc": self.fc.tolist(), "fc_before": self.fc_before.tolist(),
                "margins_before": self.margins_before.tolist(), "margins": self.margins.tolist(),
                "normal_forces": self.normal_forces.tolist(), "feasible": self.feasible, "fmin": self.fmin,
                "fmax": self.fmax, "kkt_residual": self.kkt_residual, "cost": self.cost, "note": self.note}


class _Contacts:
    """Linear maps from fc (c,) to each contact's f_n (1,), tangential force (3,) and normal
    moment (1,), scaled by the friction coefficients."""

    def __init__(self, cones):
        self.cones = cones
        self.N, self.A = [], []  # f_n rows; the cone's [f_t / mu; m_n / mu_t] rows
        self.F = []  # the force part (3, c)
        c, start = sum(cones.sizes), 0
        for B, n, mu, mut in zip(cones.B, cones.normals, cones.mu, cones.mu_t):
            sel = np.zeros((6, c))
            sel[:, start : start + B.shape[0]] = B.T
            start += B.shape[0]
            force, moment = sel[:3], sel[3:]
            P = np.eye(3) - np.outer(n, n)
            rows = [P @ force / (mu if mu > 0 else 1.0)]
            mn = n @ moment
            if np.any(mn):
                rows.append((mn / (mut if mut > 0 else 1.0))[None, :])
            self.N.append(n @ force)
            self.A.append(np.vstack(rows))
            self.F.append(force)


def vcost(w, y, pG, E, n, mu: float, fmin: float, fmax: float, k: float) -> float:
    """SynGrasp's ``SGVcost``: lambda = -pG w + E y (3 nc,), n (3, nc) the contact normals."""
    lam = -np.asarray(pG, float) @ np.asarray(w, float)[:6] + np.asarray(E, float) @ np.asarray(y, float)
    n = np.asarray(n, float)
    alpha = 1.0 / np.sqrt(1.0 + mu**2)
    a, b, c = 3.0 / (2 * k**4), 4.0 / k**3, 3.0 / k**2
    total = 0.0
    for i in range(n.shape[1]):
        li, ni = lam[3 * i : 3 * i + 3], n[:, i]
        norm, normal = float(np.linalg.norm(li)), float(li @ ni)
        for s in (-normal + fmin, norm - fmax, alpha * norm - normal):
            total += 1.0 / (2 * s**2) if s < -k else a * s**2 + b * s + c
    return total


@dataclass(frozen=True)
class InputLimits:
    """Linear limits ``lo <= A y <= hi`` on the reference input y (rows: the MJCF's joint ranges
    and ctrlranges through the canonical form), ``names`` one per row."""

    A: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    names: tuple[str, ...]

    def violated(self, y: np.ndarray, tol: float = 1e-9) -> list[str]:
        v = self.A @ y
        return [f"{n} at {x:.6g} outside [{a:.6g}, {b:.6g}] (as deviations)" for n, x, a, b in
                zip(self.names, v, self.lo, self.hi) if x < a - tol * max(1.0, abs(a)) or x > b + tol * max(1.0, abs(b))]

    def active(self, y: np.ndarray, tol: float = 1e-7) -> list[str]:
        v = self.A @ y
        return [n for n, x, a, b in zip(self.names, v, self.lo, self.hi) if min(x - a, b - x) <= tol * max(1.0, b - a)]


def optimize_forces(fc_base: np.ndarray, E: np.ndarray, cones, *, fmin: float = 0.0, fmax: float,
                    method: str = "socp", k: float = 0.01, limits: InputLimits | None = None) -> ForceOptimum:
    """The reference input y that keeps the contact forces ``fc_base + E y`` furthest inside
    their ``cones`` (see the module doc). ``E`` is (c, #ref): -R_f of the canonical form. Inputs
    that change no contact force stay zero (the optimum of least norm). ``limits`` keep y within
    the hand's ranges: the socp method as constraints, the barrier method (SynGrasp's cost has
    none) by refusing an optimum outside them."""
    if method not in METHODS:
        raise InputError(f"method {method!r} is unknown; expected one of {', '.join(METHODS)}")
    if not (np.isfinite(fmin) and np.isfinite(fmax) and 0 <= fmin < fmax):
        raise InputError(f"the normal force bounds must satisfy 0 <= fmin < fmax (finite); got {fmin}, {fmax}")
    fb, E = np.asarray(fc_base, float), np.asarray(E, float)
    con = _Contacts(cones)
    # inputs that change no contact force are left at zero: optimize over E's row space
    _, sv, vt = np.linalg.svd(E, full_matrices=False)
    V = vt[sv > 1e-9 * max(float(sv[0]) if sv.size else 0.0, 1e-300)].T
    Ez = E @ V
    bounds = None if limits is None else (limits.A @ V, limits.lo, limits.hi)
    if method == "socp":
        z, t, kkt = _socp(fb, Ez, con, fmin, fmax, bounds)
        cost = None
    else:
        z, cost = _barrier(fb, Ez, con, fmin, fmax, k)
        kkt = None
    y = V @ z
    fc = fb + E @ y
    margins, before = cones.margins(fc), cones.margins(fb)
    fn = np.array([float(N @ fc) for N in con.N])
    feasible = bool(np.all(margins > 0) and np.all(fn >= fmin - 1e-9 * fmax) and np.all(fn <= fmax * (1 + 1e-9)))
    outside = [] if limits is None else limits.violated(y)
    note = None if feasible else (
        f"no internal force keeps every contact inside its cone within [{fmin:g}, {fmax:g}] N"
        + (" and the hand within its ranges" if limits is not None else "")
        + f": the best smallest margin is {float(np.min(margins)):.4g} N (contact {int(np.argmin(margins))})")
    if outside:
        feasible = False
        note = (f"the optimum leaves the hand's ranges: {'; '.join(outside[:3])}"
                + (f" and {len(outside) - 3} more" if len(outside) > 3 else "")
                + ("; the socp method keeps the inputs within them" if method == "barrier" else ""))
    elif feasible and limits is not None and limits.active(y):
        note = f"at the optimum the hand is at the end of a range: {', '.join(limits.active(y))}"
    if feasible and kkt is not None and kkt > CERTIFIED:
        note = (f"every contact is inside its cone, but the solver's optimum is not certified (KKT residual {kkt:.2g} "
                f"> {CERTIFIED:g}): a larger smallest margin may exist" + (f"; {note}" if note else ""))
    return ForceOptimum(method, y, fc, fb, before, margins, fn, feasible, fmin, fmax, kkt, cost, note)


def _socp(fb, E, con: _Contacts, fmin, fmax, bounds=None):
    try:
        import cvxpy as cp
    except ModuleNotFoundError:
        raise GraspkitError("the socp method needs cvxpy (pip install 'graspkit[optimize]'), or use --method barrier") from None
    y, t = cp.Variable(E.shape[1]), cp.Variable()
    fc = fb + E @ y
    constraints = []
    for N, A in zip(con.N, con.A):
        constraints += [cp.norm(A @ fc) <= N @ fc - t, N @ fc >= fmin, N @ fc <= fmax]
    if bounds is not None and bounds[0].size:
        constraints += [bounds[0] @ y >= bounds[1], bounds[0] @ y <= bounds[2]]
    problem = cp.Problem(cp.Maximize(t), constraints)
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        raise GraspkitError(f"the SOCP solver failed: {exc}") from None
    if problem.status in ("infeasible", "infeasible_inaccurate"):  # fmin/fmax cannot be met: say so by the margins
        return np.zeros(E.shape[1]), -np.inf, None
    if problem.status not in ("optimal", "optimal_inaccurate"):
        raise GraspkitError(f"the SOCP solver stopped with status {problem.status!r}")
    yv = np.asarray(y.value, float).ravel()
    return yv, float(t.value), kkt_residual(fb, E, con, fmin, fmax, yv, float(t.value), bounds=bounds)


def kkt_residual(fb, E, con: _Contacts, fmin, fmax, y, t, *, active: float = 1e-7, bounds=None) -> float:
    """The KKT residual of max t at (y, t): |grad(-t) + sum lambda_i grad g_i| (lambda >= 0 on
    the active constraints g_i >= -active, by NNLS) plus the largest violation, relative to the
    problem's force scale; ``bounds`` (A, lo, hi): the limits lo <= A y <= hi among them."""
    fc = fb + E @ y
    scale = max(float(np.abs(fc).max()), fmax, 1e-300)
    grads, values = [], []
    for N, A in zip(con.N, con.A):
        v = A @ fc
        norm = float(np.linalg.norm(v))
        dnorm = (A.T @ v) / norm if norm > 0 else np.zeros(fc.size)
        grads.append(np.concatenate([E.T @ (dnorm - N), [1.0]]))
        values.append(norm - float(N @ fc) + t)
        grads.append(np.concatenate([-E.T @ N, [0.0]]))
        values.append(fmin - float(N @ fc))
        grads.append(np.concatenate([E.T @ N, [0.0]]))
        values.append(float(N @ fc) - fmax)
    scales = [scale] * len(values)
    if bounds is not None:
        for row, lo, hi in zip(*bounds):
            v = float(row @ y)
            grads += [np.concatenate([-row, [0.0]]), np.concatenate([row, [0.0]])]
            values += [lo - v, v - hi]
            scales += [max(1.0, hi - lo)] * 2
    grads, values, scales = np.array(grads), np.array(values), np.array(scales)
    objective = np.zeros(E.shape[1] + 1)
    objective[-1] = -1.0
    act = values >= -active * scales
    if np.any(act):
        lam, resid = scipy.optimize.nnls(grads[act].T, -objective)
    else:
        resid = float(np.linalg.norm(objective))
    return float(resid + max(0.0, float((values / scales).max())))


def _barrier(fb, E, con: _Contacts, fmin, fmax, k):
    alpha = {}
    a, b, c = 3.0 / (2 * k**4), 4.0 / k**3, 3.0 / k**2

    def v(s):
        return np.where(s < -k, 1.0 / (2 * np.minimum(s, -k) ** 2), a * s**2 + b * s + c)

    mus = con.cones.mu
    for i, mu in enumerate(mus):
        alpha[i] = 1.0 / np.sqrt(1.0 + mu**2)

    def cost(y):
        fc = fb + E @ y
        total = 0.0
        for i, (N, F) in enumerate(zip(con.N, con.F)):
            f = F @ fc
            norm, normal = float(np.linalg.norm(f)), float(N @ fc)
            total += float(np.sum(v(np.array([fmin - normal, norm - fmax, alpha[i] * norm - normal]))))
        return total

    best = None
    for start in (np.zeros(E.shape[1]), np.full(E.shape[1], 1e-3)):
        res = scipy.optimize.minimize(cost, start, method="Nelder-Mead" if E.shape[1] == 1 else "BFGS",
                                      options={"maxiter": 20000, "xatol": 1e-10, "fatol": 1e-12}
                                      if E.shape[1] == 1 else {"maxiter": 20000, "gtol": 1e-10})
        if best is None or res.fun < best.fun:
            best = res
    return np.asarray(best.x, float), float(best.fun)
