"""The equilibrium manifold (Sec. 5, eq. 27): exact statics of the paper's model.

The nonlinear system whose tangent plane at the reference is the FGE (eq. 14), as a function
F(x; w, r) of the dependent variables x = (dfc, dtau, the actuation's variables, du, dq, ...)
and the inputs (dw, and r the chain's reference input), all as deviations from the reference:

    object_equilibrium   w0 + dw + G(u) (fc0 + dfc)                    (1)
    hand_equilibrium     tau0 + dtau - J(q, u)^T (fc0 + dfc)            (7)
    contact_law          dfc - K_c p(q, u)                              (9)
    the actuation's rows (eqs. 10-13 and Sec. 6), e.g. for the soft synergy
    joint_elasticity     dtau - K_q (psi(dsigma) - dq)                  (10), (11)
    synergy_equilibrium  deta - (S(dsigma)^T (tau0 + dtau) - S0^T tau0)  (12)
    synergy_elasticity   deta - K_sigma (dsigma_r - dsigma)              (13)

G(u) fc and J(q, u)^T fc are the generalized forces of fc applied at the same material contact
points the extraction uses (components constant in the object-attached contact frames), from
MuJoCo's kinematics (``mj_kinematics``, ``mj_comPos``, ``mj_applyFT``). p is the displacement
of each contact's hand material frame relative to the object's, in the contact frame (the
preload's offset makes the reference an exact zero: fc = fc0 + K_c p). With
``conventions.wrench = "object"`` w is expressed in the object frame, where the contact wrench
is linear in fc with constant coefficients: the object row is w0 + dw + G (fc0 + dfc) (U_g = 0).
The actuation rows are the FGM's own rows, exact for constant S, R and stiffnesses, plus the
non-linear remainder of a configuration-dependent synergy (psi(sigma), S(sigma)). Footnote 7:
the elastic rows are constitutive, not equilibrium, laws; the manifold is the kineto-static
behaviour of the whole system.

Its Jacobian at the reference is the FGM (tested by finite differences on every bundled
model). :func:`solve_equilibrium` finds the point of the manifold for given inputs by Newton's
method with a backtracking line search.
"""

from __future__ import annotations

import copy
import time as _time
from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.linalg

from ..algebra.canonical import canonical_form
from ..algebra.fgm import assemble_fgm
from ..errors import InputError, SimulationError
from ..scene.grasp import Grasp
from .forces import SpringForces, refuse_rolling

__all__ = ["Manifold", "Equilibrium", "EquilibriumError", "solve_equilibrium", "rounding_floor", "backtrack"]

CORE = ("object_equilibrium", "hand_equilibrium", "contact_law")
#: variables in which F is affine at a fixed configuration (their Jacobian columns are exact
#: forward differences); the configuration variables u, q, sigma need central differences
_AFFINE = ("fc", "tau", "eta", "q_r", "sigma_r", "w")


class EquilibriumError(SimulationError):
    """Newton's method found no point of the equilibrium manifold for these inputs."""


@dataclass(frozen=True)
class Equilibrium:
    """A point of the equilibrium manifold: ``values`` maps every FGM variable (inputs too) to
    its deviation from the reference; ``residual`` is the relative residual max|F| / scale
    (see :meth:`Manifold.scale`); ``iterations`` Newton steps, ``jacobians`` how many times the
    Jacobian was re-evaluated at the current point (0: the reference FGM sufficed); ``cond`` the
    1-norm condition estimate of the last Jacobian used."""

    values: dict
    residual: float
    iterations: int
    jacobians: int
    cond: float
    wall_time: float


class Manifold:
    """F(x; w, r) of eq. (27) and its chain analogues for a :class:`~graspkit.scene.grasp.Grasp`
    (see the module doc). ``dependent`` is the layout of x (the FGM's dependent variables for
    the default inputs dw and the chain's reference input ``reference``)."""

    def __init__(self, grasp: Grasp):
        if grasp.scene is None or not grasp.material:
            raise SimulationError("the equilibrium manifold needs a grasp extracted from an MJCF spec (graspkit.load_grasp)")
        refuse_rolling(grasp, "the equilibrium manifold (statics, steering)")
        self.grasp = grasp
        gm, scene = grasp.model, grasp.scene
        self.fgm = fgm = assemble_fgm(gm)
        self.actuation = act = gm.actuation
        self.reference = act.reference
        self.inputs = ("w", act.reference)
        self.dependent = fgm.cols.sub([v for v in fgm.cols.names if v not in self.inputs])
        self.canonical = canonical_form(fgm)
        self.model = m = copy.deepcopy(scene.model)
        self.data = mujoco.MjData(m)
        self.hand_dofs, self.object_dofs = scene.hand_dofs, scene.object_dofs
        self.hand_qpos = m.jnt_qposadr[list(scene.hand_joints)]
        self.chain_qpos = m.jnt_qposadr[list(scene.chain_joints)]
        self.qpos_ref = scene.qpos_ref.copy()
        self.forces = SpringForces(grasp, m, self.data)
        self.fc0, self.w0 = self.forces.fc0, grasp.w0.copy()
        self.tau0 = gm.J.T @ self.fc0
        self.object_frame = grasp.spec.conventions.wrench == "object"
        self.G0 = gm.G
        rows = [e for e in fgm.rows.names if e not in CORE]
        self._A = fgm.matrix[fgm.rows.indices(rows)]
        self._act_layout = fgm.rows.sub(rows)
        synergy = grasp.synergy
        self.synergy = synergy if synergy is not None and not synergy.is_constant else None
        if self.synergy is not None:
            self.S0 = self.synergy.matrix()
            self.Sigma = np.asarray(gm.Sigma)
            self.Kq = np.asarray(gm.Kq) if "Kq" in act.parameters else None
            self._joint_sigma = any(e.name == "joint_elasticity" and "sigma" in e.variables for e in act.equations)
        #: (LU, pivots, reciprocal condition) of Phi_d*, the Jacobian at the reference
        self.reference_factor = _factor(fgm.matrix[:, fgm.cols.indices(list(self.dependent.names))])
        self.steps = self._steps()
        self._reference_residual = None

    # --- the function -------------------------------------------------------------------------
    def full(self, x: np.ndarray, dw, dr) -> np.ndarray:
        """The FGM's column vector dphi for dependent values ``x`` and inputs (dw, dr)."""
        parts = self.dependent.split(x)
        parts["w"], parts[self.reference] = np.asarray(dw, float), np.asarray(dr, float)
        return np.concatenate([parts[n] for n in self.fgm.cols.names])

    def residual(self, x: np.ndarray, dw, dr) -> np.ndarray:
        """F (r_Phi,) in the FGM's row order at the dependent values ``x`` (r_Phi,) and the inputs
        ``dw`` (#w,), ``dr`` (the reference input's size)."""
        dphi = self.full(x, dw, dr)
        v = self.fgm.cols.split(dphi)
        self.place(v["q"], v["u"])
        fc = self.fc0 + v["fc"]
        qfrc = np.zeros(self.model.nv)
        now = self.forces.now()  # the contacts' kinematics, for both the forces and the spring law
        self.forces.apply(fc, qfrc, now)
        w = self.w0 + v["w"]
        obj = w + (self.G0 @ fc if self.object_frame else qfrc[self.object_dofs])
        hand = self.tau0 + v["tau"] + qfrc[self.hand_dofs]
        contact = v["fc"] - self.forces.Kc @ self.forces.displacement(now)
        act = self._A @ dphi
        if self.synergy is not None:
            act += self._remainder(v)
        return np.concatenate([obj, hand, contact, act])

    def place(self, dq: np.ndarray, du: np.ndarray) -> None:
        """Put the model at the reference moved by (dq, du), kinematics evaluated."""
        m, d = self.model, self.data
        d.qpos[:] = self.qpos_ref
        d.qpos[self.hand_qpos] += dq
        d.qpos[self.chain_qpos] += du
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)  # mj_applyFT's Jacobians need cdof

    def _remainder(self, v: dict) -> np.ndarray:
        """The non-linear parts of a configuration-dependent synergy's rows (zero to first order)."""
        ds = v["sigma"]
        rem = np.zeros(self._act_layout.total)
        lin = self.synergy.psi(ds) - self.S0 @ ds
        if self._joint_sigma:  # eq. (11) substituted into the joint springs: q_r = psi(sigma)
            rem[self._act_layout.slice("joint_elasticity")] = -self.Kq @ lin
        if "synergy_kinematics" in self._act_layout:
            rem[self._act_layout.slice("synergy_kinematics")] = -lin
        if "synergy_equilibrium" in self._act_layout:
            S = self.synergy.at(ds)
            rem[self._act_layout.slice("synergy_equilibrium")] = -(
                S.T @ (self.tau0 + v["tau"]) - self.S0.T @ self.tau0 - self.S0.T @ v["tau"] - self.Sigma @ ds)
        return rem

    def scale(self, dw, dr) -> float:
        """The force scale of a residual: the largest reference force or torque (fc0, w0, tau0)
        and the largest generalized force the inputs apply (|Phi_i* dphi_i|)."""
        forcing = self.fgm.matrix @ self.full(np.zeros(self.dependent.total), dw, dr)
        values = [np.abs(a).max() for a in (self.fc0, self.w0, self.tau0, forcing) if a.size]
        return max(max(values), 1e-300)

    # --- its Jacobian ---------------------------------------------------------------------------
    def _steps(self) -> np.ndarray:
        """Per dependent variable: 1 for those F is affine in, else a central-difference step
        (1e-6 [rad], times the model extent for slides)."""
        extent = float(self.model.stat.extent) or 1.0
        steps = np.ones(self.dependent.total)
        m = self.model
        for name in ("u", "q", "sigma"):
            if name not in self.dependent:
                continue
            sl = self.dependent.slice(name)
            if name == "sigma":
                steps[sl] = 1e-6
                continue
            dofs = self.object_dofs if name == "u" else self.hand_dofs
            slide = m.jnt_type[m.dof_jntid[dofs]] == mujoco.mjtJoint.mjJNT_SLIDE
            steps[sl] = np.where(slide, 1e-6 * extent, 1e-6)
        return steps

    def jacobian(self, x: np.ndarray, dw, dr, f: np.ndarray | None = None) -> np.ndarray:
        """dF/dx (r_Phi, r_Phi) at x: exact forward differences in the variables F is affine in,
        central differences (error O(h^2), h = :attr:`steps`) in the configuration."""
        f = self.residual(x, dw, dr) if f is None else f
        n = x.size
        out = np.empty((f.size, n))
        affine = np.zeros(n, bool)
        for name in self.dependent.names:
            affine[self.dependent.slice(name)] = name in _AFFINE
        e = np.array(x, dtype=float)
        for k in range(n):
            h = self.steps[k]
            e[k] = x[k] + h
            plus = self.residual(e, dw, dr)
            if affine[k]:
                out[:, k] = (plus - f) / h
            else:
                e[k] = x[k] - h
                out[:, k] = (plus - self.residual(e, dw, dr)) / (2 * h)
            e[k] = x[k]
        return out

    def input_jacobian(self, x: np.ndarray, dw, dr) -> np.ndarray:
        """dF/d(dw, dr) (r_Phi, #w + #ref) at x, by central differences (step 1e-6 of each
        input's own scale: F is affine in dw, and in dr unless dr moves a curved synergy)."""
        inputs = np.concatenate([np.asarray(dw, float), np.asarray(dr, float)])
        nw = self.w0.size
        out = np.empty((self.fgm.matrix.shape[0], inputs.size))
        for k in range(inputs.size):
            h = 1e-6 * max(1.0, abs(inputs[k]))
            e = inputs.copy()
            e[k] += h
            plus = self.residual(x, e[:nw], e[nw:])
            e[k] -= 2 * h
            out[:, k] = (plus - self.residual(x, e[:nw], e[nw:])) / (2 * h)
        return out

    def predict(self, dw, dr) -> np.ndarray:
        """The first-order point: eq. (18) for the inputs, as a dependent vector x."""
        response = self.canonical.response({"w": np.asarray(dw, float), self.reference: np.asarray(dr, float)})
        return np.concatenate([response[n] for n in self.dependent.names])

    @property
    def reference_residual_value(self) -> float:
        """:meth:`reference_residual`, computed once."""
        if self._reference_residual is None:
            self._reference_residual = self.reference_residual()
        return self._reference_residual

    def reference_residual(self) -> float:
        """The relative residual at the reference: zero to rounding for an exact equilibrium."""
        zero_w, zero_r = np.zeros_like(self.w0), np.zeros(self.fgm.cols.sizes[self.fgm.cols.names.index(self.reference)])
        f = self.residual(np.zeros(self.dependent.total), zero_w, zero_r)
        return float(np.max(np.abs(f))) / self.scale(zero_w, zero_r)

    @property
    def nref(self) -> int:
        return self.fgm.cols.sizes[self.fgm.cols.names.index(self.reference)]


def backtrack(evaluate, x: np.ndarray, step: np.ndarray, norm: float):
    """The first step length 1, 1/2, ..., 1/64 along ``step`` from ``x`` that reduces max|F|
    (``evaluate(x)`` gives (F, max|F|)) by the Armijo margin: (accepted, x, F, max|F|) there, or
    the last trial's with accepted False."""
    t = 1.0
    while True:
        trial = x + t * step
        f_trial, n_trial = evaluate(trial)
        if np.isfinite(n_trial) and n_trial < (1.0 - 1e-4 * t) * norm:
            return True, trial, f_trial, n_trial
        t *= 0.5
        if t < 1.0 / 64:
            return False, trial, f_trial, n_trial


def rounding_floor(jacobian_max: float, z: np.ndarray) -> float:
    """The relative residual below which Newton's method cannot go at ``z``: the rounding of
    evaluating a residual of scale 1 whose largest linear term is ``jacobian_max`` |z|."""
    size = float(np.max(np.abs(z), initial=0.0))
    return 64.0 * np.finfo(float).eps * (1.0 + jacobian_max * size)


def _factor(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(LU, pivots, reciprocal 1-norm condition estimate) of a square matrix."""
    lu, piv = scipy.linalg.lu_factor(matrix, check_finite=False)
    if not np.all(np.isfinite(lu)):
        return lu, piv, 0.0
    rcond, _ = scipy.linalg.lapack.dgecon(lu, float(np.max(np.sum(np.abs(matrix), axis=0))), norm="1")
    return lu, piv, float(rcond)


def _vector(value, n: int, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=float).ravel()
    if v.size != n:
        raise InputError(f"{name} has {v.size} entries; expected {n}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{name} has non-finite entries; expected finite values")
    return v


def solve_equilibrium(grasp: Grasp | Manifold, *, w=None, reference=None, guess=None, tol: float = 1e-12,
                      max_iter: int = 40, budget: float = 60.0, jacobian: np.ndarray | None = None,
                      cones=None) -> Equilibrium:
    """The point of the equilibrium manifold (eq. 27) for the inputs dw = ``w`` and dr =
    ``reference`` (the chain's reference input, dsigma_r for the soft synergy), both deviations
    from the reference (default zero); ``grasp`` is a Grasp or its :class:`Manifold`.

    Newton's method with a backtracking line search on max|F|, starting from ``guess`` (a
    dependent vector, default the first-order point of eq. 18). Its Jacobian is ``jacobian``
    (dF/dx near the guess, e.g. from a path's last point) or else the reference's Phi_d*, until
    a step reduces the residual by less than a factor 4; then dF/dx is re-evaluated at the
    current point (:meth:`Manifold.jacobian`). Converges to a relative residual below ``tol``
    or raises :class:`EquilibriumError` naming why (no convergence in ``max_iter`` iterations,
    a singular Jacobian, the wall-clock ``budget`` [s] spent; with ``cones``, a
    :class:`~graspkit.model.friction.FrictionCones`, a contact force outside its cone there)."""
    mf = grasp if isinstance(grasp, Manifold) else Manifold(grasp)
    dw = np.zeros_like(mf.w0) if w is None else _vector(w, mf.w0.size, "dw")
    dr = np.zeros(mf.nref) if reference is None else _vector(reference, mf.nref, f"d{mf.reference}")
    x = mf.predict(dw, dr) if guess is None else _vector(guess, mf.dependent.total, "guess")
    start = _time.perf_counter()
    scale = mf.scale(dw, dr)
    lu, jacobians = (mf.reference_factor if jacobian is None else _factor(jacobian)), 0
    f = mf.residual(x, dw, dr)
    norm = float(np.max(np.abs(f)))
    jmax = float(np.max(np.abs(mf.fgm.matrix), initial=0.0)) / scale
    for it in range(max_iter + 1):
        floor = max(tol, rounding_floor(jmax, x), 4.0 * mf.reference_residual_value)
        if norm <= floor * scale:
            values = mf.fgm.cols.split(mf.full(x, dw, dr))
            outside = None if cones is None else cones.violation(mf.fc0 + values["fc"])
            if outside is not None:
                margin = cones.margins(mf.fc0 + values["fc"])[outside[0]]
                raise EquilibriumError(f"at this equilibrium contact {outside[0]} {outside[1]} (friction margin "
                                       f"{margin:.3g} N): the grasp does not hold these inputs")
            return Equilibrium(values, norm / scale, it, jacobians, 1.0 / lu[2] if lu[2] > 0 else np.inf,
                               _time.perf_counter() - start)
        if it == max_iter:
            break
        if _time.perf_counter() - start > budget:
            raise EquilibriumError(
                f"Newton's method ran out of its wall-clock budget ({budget:g} s) after {it} iterations at relative "
                f"residual {norm / scale:.2e} (tolerance {tol:g}); pass a larger budget")
        step = -scipy.linalg.lu_solve(lu[:2], f)

        def evaluate(trial):
            f_trial = mf.residual(trial, dw, dr)
            return f_trial, float(np.max(np.abs(f_trial)))

        accepted, trial, f_trial, n_trial = backtrack(evaluate, x, step, norm)
        slow = not accepted or n_trial > 0.25 * norm
        if accepted:
            x, f, norm = trial, f_trial, n_trial
        if not accepted and jacobians and norm <= 1e3 * floor * scale:
            tol = norm / scale  # no descent left with a fresh Jacobian: the residual is its evaluation's rounding
            continue
        if slow:  # the Jacobian in use no longer fits: re-evaluate it at the current point
            lu = _factor(mf.jacobian(x, dw, dr, f))
            jacobians += 1
            if not lu[2] > 1e-15:
                raise EquilibriumError(
                    f"the Jacobian of the equilibrium manifold (Phi_d at the current point) is singular after {it + 1} "
                    f"Newton iterations (relative residual {norm / scale:.2e}, reciprocal condition {lu[2]:.1e}): the "
                    "inputs lead to a point where (dq, dw) no longer parametrize the manifold")
    raise EquilibriumError(
        f"Newton's method did not converge in {max_iter} iterations: relative residual {norm / scale:.2e} against the "
        f"tolerance {max(tol, rounding_floor(jmax, x)):.1e} (the larger of the one asked and the residual's rounding "
        "here): the inputs are too far from where Newton's method starts; approach them in steps (graspkit steer) or "
        "allow more iterations")
