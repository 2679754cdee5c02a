"""Configuration-dependent synergies: q_r = psi(sigma) with S(sigma) = dpsi/dsigma (eq. 27).

Eq. (12) carries Sigma = d(S^T tau)/dsigma, evaluated at the reference with tau the reference
joint torque; it vanishes for a constant S. A :class:`SynergyMap` holds S as a function of the
deviation dsigma from the reference and gives:

- ``matrix()``: S at the reference, (#q, #sigma);
- ``sigma_term(tau0)``: Sigma[k, j] = sum_i dS[i, k]/dsigma_j tau0[i], (#sigma, #sigma), by
  central differences with one step halving and Richardson extrapolation (error estimate in
  ``sigma_error``), or exactly when the derivative is given;
- ``psi(dsigma)``: the synergy map itself, psi(dsigma) - psi(0), (#q,), for replays: given, or
  the integral of S along the straight line from 0 (Gauss-Legendre), which is psi when S is
  the Jacobian of a map (always for one synergy).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["SynergyMap", "DEFAULT_STEP"]

#: central-difference step in the synergy's own units
DEFAULT_STEP = 1e-3
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(8)


@dataclass(frozen=True)
class SynergyMap:
    """S(dsigma) around the reference (see the module doc). ``n`` is #sigma; ``derivative``,
    when given, returns dS/dsigma as an array (#q, #sigma, #sigma) (last index: the sigma
    derived by); ``map`` returns psi(dsigma) - psi(0)."""

    S: Callable[[np.ndarray], np.ndarray]
    n: int
    derivative: Callable[[np.ndarray], np.ndarray] | None = None
    map: Callable[[np.ndarray], np.ndarray] | None = None
    name: str = "S(sigma)"
    #: S does not depend on sigma (psi is linear)
    is_constant: bool = False

    def at(self, dsigma) -> np.ndarray:
        """S at the deviation ``dsigma`` from the reference, (#q, #sigma), checked."""
        try:
            value = np.asarray(self.S(np.asarray(dsigma, dtype=float)), dtype=float)
        except Exception as exc:  # a user's function: say whose it is
            raise InputError(f"the synergy function {self.name} failed at dsigma = {np.round(dsigma, 6).tolist()}: "
                             f"{type(exc).__name__}: {exc}") from None
        value = value.reshape(-1, 1) if value.ndim == 1 else value
        if value.ndim != 2 or value.shape[1] != self.n or not np.all(np.isfinite(value)):
            raise InputError(
                f"the synergy function {self.name} returned {'non-finite values' if value.ndim == 2 and value.shape[1] == self.n else f'shape {value.shape}'}; "
                f"expected a finite (#q, #sigma) matrix with #sigma = {self.n}"
            )
        return value

    def matrix(self) -> np.ndarray:
        return self.at(np.zeros(self.n))

    def derivative_at_reference(self, step: float = DEFAULT_STEP) -> tuple[np.ndarray, float]:
        """(dS/dsigma at the reference (#q, #sigma, #sigma), error estimate)."""
        if self.derivative is not None:
            return np.asarray(self.derivative(np.zeros(self.n)), dtype=float), 0.0

        def central(h):
            cols = []
            for j in range(self.n):
                e = np.zeros(self.n)
                e[j] = h
                cols.append((self.at(e) - self.at(-e)) / (2 * h))
            return np.stack(cols, axis=-1)

        coarse, fine = central(step), central(step / 2)
        richardson = fine + (fine - coarse) / 3.0
        return richardson, float(np.max(np.abs(richardson - fine))) if richardson.size else 0.0

    def sigma_term(self, tau0, step: float = DEFAULT_STEP) -> tuple[np.ndarray, float]:
        """(Sigma = d(S^T tau)/dsigma at constant tau = tau0, error estimate)."""
        dS, err = self.derivative_at_reference(step)
        tau0 = np.asarray(tau0, dtype=float)
        return np.einsum("ikj,i->kj", dS, tau0), err * float(np.sum(np.abs(tau0)))

    def psi(self, dsigma) -> np.ndarray:
        dsigma = np.asarray(dsigma, dtype=float)
        if self.map is not None:
            return np.asarray(self.map(dsigma), dtype=float)
        t = 0.5 * (_NODES + 1.0)
        return sum(0.5 * w * (self.at(ti * dsigma) @ dsigma) for ti, w in zip(t, _WEIGHTS))

    @classmethod
    def constant(cls, S) -> "SynergyMap":
        S = np.asarray(S, dtype=float)
        return cls(lambda d: S, S.shape[1], derivative=lambda d: np.zeros(S.shape + (S.shape[1],)),
                   map=lambda d: S @ d, name="constant S", is_constant=True)
