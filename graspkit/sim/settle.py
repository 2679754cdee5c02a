"""The settling loop every replay shares, and the bookkeeping of what a replay settled to.

:func:`settle` steps a replay from the reference until the static equilibrium of its inputs is
resolved in displacement: both the displacement the static residual force r still implies,
|K_t^-1 r|, and the velocity times the slowest mode's time constant, |v| / omega_min, are below
the replay's ``tolerance`` times the displacement scale of the input, with K_t the tangent
stiffness at the reference. A replay provides the steps (see :class:`Stepper`).
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..errors import SimulationError

__all__ = ["Settle", "Replay", "Stepper", "settle", "deviations"]


@dataclass(frozen=True)
class Settle:
    """How a replay came to rest: simulated time [s] and steps; the final residual force
    (max |generalized force| [N, N m]) and velocity (max |qvel|); the displacement each implies
    (|K_t^-1 r|, |v| / omega_min) and the displacement tolerance they were held to."""

    settled: bool
    time: float
    steps: int
    residual: float
    velocity: float
    residual_displacement: float
    velocity_displacement: float
    tolerance: float
    wall_time: float


#: wall-clock seconds one replay may take unless its stepper says otherwise (``budget``)
REPLAY_BUDGET = 300.0


@dataclass(frozen=True)
class Replay:
    """The deviations from the reference that a replay settled to, by variable name
    (``fc, tau, eta, u, q, sigma``), and how it settled."""

    outputs: dict
    settle: Settle
    #: contacts mode: the creep the input adds by the end of the run, by variable (None elsewhere)
    creep: dict | None = None


class Stepper(Protocol):
    """What :func:`settle` needs of a replay (and, optionally, ``settling_velocity(v)``: the part
    of the velocity that must die out, all of it by default; ``settling_residual(r, v)``: the
    force that must vanish, the residual ``r`` itself by default)."""

    tolerance: float
    max_time: float
    omega_min: float
    timestep: float

    def displacement_scale(self, dw: np.ndarray, dref: np.ndarray) -> float: ...
    def begin(self) -> None: ...
    def evaluate(self, dw: np.ndarray, dref: np.ndarray) -> tuple[float, dict, np.ndarray, np.ndarray]: ...
    def advance(self, r: np.ndarray, v: np.ndarray, steps: int) -> float: ...
    def implied_displacement(self, r: np.ndarray) -> float: ...
    def final_state(self, dw: np.ndarray, dref: np.ndarray, state: dict) -> dict: ...


def settle(
    stepper: Stepper,
    dw: np.ndarray,
    dref: np.ndarray,
    *,
    progress: Callable[[str], None] | None = None,
    on_frame: Callable[[float, dict], None] | None = None,
    frame_every: float | None = None,
) -> tuple[dict, Settle]:
    """Step ``stepper`` from the reference with the inputs (dw, dref) held until it settles or
    its ``max_time`` of simulated time runs out; returns (the final state, how it settled).

    ``on_frame(t, state)`` is called every ``frame_every`` seconds of simulated time and at the
    end; ``progress`` receives a line about every second of wall time."""
    stepper.begin()
    tol = stepper.tolerance * stepper.displacement_scale(dw, dref)
    steps, start = 0, _time.perf_counter()
    last_report, next_frame = start, 0.0
    settled = False
    t, residual, velocity, ex, ev = 0.0, np.inf, np.inf, np.inf, np.inf
    state: dict = {}
    r = np.zeros(0)
    max_steps = int(np.ceil(stepper.max_time / stepper.timestep)) + 1
    budget = float(getattr(stepper, "budget", REPLAY_BUDGET))
    watch = getattr(stepper, "settling_velocity", None)  # the part of the velocity that must die out
    unbalanced = getattr(stepper, "settling_residual", None)  # and the force that must vanish
    while t < stepper.max_time and steps < max_steps:
        if steps % 64 == 0 and _time.perf_counter() - start > budget:
            raise SimulationError(f"the replay ran out of its wall-clock budget of {budget:g} s at t = {t:.4g} s of at most "
                                  f"{stepper.max_time:.4g} s of simulated time (validate --budget)")
        t, state, r, v = stepper.evaluate(dw, dref)
        moving = v if watch is None else watch(v)
        residual, velocity = float(np.max(np.abs(r))), float(np.max(np.abs(moving))) if v.size else 0.0
        if not (np.isfinite(residual) and np.isfinite(velocity)):
            raise SimulationError(f"the replay diverged at t = {t:.4g} s (non-finite forces)")
        if on_frame is not None and t >= next_frame:
            on_frame(t, state)
            next_frame += frame_every or 0.0
        ev = velocity / stepper.omega_min
        if ev <= tol:
            ex = stepper.implied_displacement(r if unbalanced is None else unbalanced(r, v))
            if ex <= tol and steps > 0:
                settled = True
                break
        t = stepper.advance(r, v, steps)
        steps += 1
        now = _time.perf_counter()
        if progress is not None and now - last_report > 1.0:
            progress(f"settling: t = {t:.3g} s of at most {stepper.max_time:.3g} s, "
                     f"velocity x time constant {ev:.1e} (tolerance {tol:.1e})")
            last_report = now
    state = stepper.final_state(dw, dref, state)
    if on_frame is not None:
        on_frame(t, state)
    if not settled and r.size:  # in the loop it is only computed when the velocity is in tolerance
        ex = stepper.implied_displacement(r)
    wall = _time.perf_counter() - start
    return state, Settle(settled, float(t), steps, residual, velocity, ex, ev, tol, wall)


def deviations(state: dict, fc0: np.ndarray, q_ref: np.ndarray) -> dict:
    """A replay state's deviations from the reference by variable name: ``fc``, ``u`` (the
    chain starts at zero), ``q`` and the actuation's (kept in the state as ``d<name>``)."""
    out = {"fc": state["fc"] - fc0, "u": state["u"], "q": state["q"] - q_ref}
    out.update({k[1:]: v for k, v in state.items() if k[0] == "d" and k[1:] not in out})
    return out
