"""The matrix-level grasp model: G, J, S, the stiffnesses and the preload derivative terms.

Symbols and shapes follow the paper (Table 1) and MODEL_CONVENTIONS.md:

========  =================  ===============================================================
name      shape              meaning
========  =================  ===============================================================
G         (#w, c)            grasp matrix, ``w + G fc = 0`` (eq. 1)
J         (c, #q)            hand Jacobian, ``tau = J^T fc`` (eq. 7)
S         (#q, #sigma)       synergy matrix, ``dq_r = S dsigma`` (eq. 11); identity = fully actuated
Kc        (c, c)             contact stiffness (eq. 9), block diagonal by contact
Kq        (#q, #q)           joint stiffness (eq. 10)
Ks        (#sigma, #sigma)   synergy stiffness K_sigma (eq. 13)
Qj        (#q, #q)           d(J^T fc)/dq at constant fc (eq. 8)
Uj        (#q, #w)           d(J^T fc)/du at constant fc (eq. 8)
Ug        (#w, #w)           d(G fc)/du at constant fc (eq. 2)
Qg        (#w, #q)           d(G fc)/dq at constant fc: rolling contacts only (None: the paper's
                             material points, whose G does not depend on q)
Sigma     (#sigma, #sigma)   d(S^T tau)/dsigma (eq. 12)
R         (#sigma, #q)       tendon matrix of an adaptive synergy: tendon lengths R q
Kt        (#sigma, #sigma)   tendon series stiffness of an adaptive synergy
Ke        (#q, #q)           return springs of an adaptive synergy's joints (default zero)
========  =================  ===============================================================

``actuation`` names the chain of actuation parts (:mod:`graspkit.model.actuation`; default the
paper's soft synergy). Each part needs its parameters and no others: compliant joints K_q, a
hard synergy S (default identity) and Sigma (default zero), a compliant synergy K_sigma, an
adaptive synergy R, K_t and K_e.

Every check happens once, here, at the boundary; the algebra downstream trusts the model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, ShapeError
from .actuation import PART_PARAMETERS, Actuation, actuation
from .stiffness import as_stiffness

__all__ = ["GraspModel"]


def _array(value, name: str, shape: tuple[int, int], meaning: str) -> np.ndarray:
    """A finite float matrix of exactly ``shape``; ``meaning`` spells the shape in symbols."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a numeric matrix of shape {meaning} = {shape}") from None
    if array.ndim == 1 and 1 in shape and array.size == max(shape):
        array = array.reshape(shape)
    if array.ndim == 0 and shape == (1, 1):
        array = array.reshape(1, 1)
    if array.shape != shape:
        raise ShapeError(f"{name} has shape {array.shape}; expected {meaning} = {shape}")
    if not np.isfinite(array).all():
        raise InputError(f"{name} has non-finite entries (nan or inf); expected finite values")
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class GraspModel:
    """A validated quasi-static grasp model (the inputs of eq. 14).

    Construct with keyword arguments; stiffnesses may be scalars, diagonals, per-contact
    blocks or full matrices (see :func:`graspkit.model.stiffness.as_stiffness`). ``S`` defaults to
    the identity (fully actuated hand), the preload terms ``Qj, Uj, Ug, Sigma`` to zero.
    ``contact_sizes`` gives c_i per contact (default: one block of size c).
    """

    G: np.ndarray
    J: np.ndarray
    Kc: object
    Kq: object = None
    Ks: object = None
    S: np.ndarray | None = None
    Qj: np.ndarray | None = None
    Uj: np.ndarray | None = None
    Ug: np.ndarray | None = None
    Sigma: np.ndarray | None = None
    Qg: np.ndarray | None = None
    contact_sizes: Sequence[int] | None = None
    R: np.ndarray | None = None
    Kt: object = None
    Ke: object = None
    actuation: Actuation | Sequence[str] | str = "soft_synergy"
    sizes: dict = field(init=False, repr=False, compare=False)
    #: the numbers behind the size keys of :data:`graspkit.model.actuation.PARAMETERS`
    size_of: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        G = np.asarray(self.G, dtype=float) if _numeric(self.G) else None
        J = np.asarray(self.J, dtype=float) if _numeric(self.J) else None
        if G is None or G.ndim != 2:
            raise ShapeError(f"G must be a 2-D matrix of shape (#w, c); got {_describe(self.G)}")
        if J is None or J.ndim != 2:
            raise ShapeError(f"J must be a 2-D matrix of shape (c, #q); got {_describe(self.J)}")
        nw, c = G.shape
        nq = J.shape[1]
        if nw == 0 or c == 0 or nq == 0:
            raise ShapeError(f"G {G.shape} and J {J.shape} must be non-empty (#w, c, #q > 0)")
        set_("G", _array(G, "G", (nw, c), "(#w, c)"))
        set_("J", _array(J, "J", (c, nq), f"(c, #q) with c = {c} from G's columns"))
        act = actuation(self.actuation)
        set_("actuation", act)
        chain = " -> ".join(act.parts)
        for name in ("Kq", "Ks", "S", "Sigma", "R", "Kt", "Ke"):
            if getattr(self, name) is not None and name not in act.parameters:
                owner = next(p for p, names in PART_PARAMETERS.items() if name in names)
                raise InputError(f"{name} is given, but the actuation {chain} has no {owner} (the part that uses {name})")
        if "S" in act.parameters:
            ns = self._synergy(nq)
        elif "R" in act.parameters:
            ns = self._tendons(nq)
        else:
            ns = nq

        sizes_c = [c] if self.contact_sizes is None else [int(s) for s in self.contact_sizes]
        if any(s <= 0 for s in sizes_c) or sum(sizes_c) != c:
            raise ShapeError(
                f"contact_sizes {list(sizes_c)} must be positive and add up to c = {c} (G's columns)"
            )
        set_("contact_sizes", tuple(sizes_c))
        set_("Kc", as_stiffness(self.Kc, name="Kc", block_sizes=sizes_c))
        required = {"Kq": ("the joint stiffness K_q", nq), "Ks": ("the synergy stiffness K_sigma", ns),
                    "Kt": ("the tendon stiffness K_t", ns)}
        for name, (what, n) in required.items():
            if name in act.parameters:
                if getattr(self, name) is None:
                    raise InputError(f"{name} ({what}) is required by the actuation {chain}: a scalar, a diagonal or a matrix")
                set_(name, as_stiffness(getattr(self, name), name=name, block_sizes=[1] * n))
        if "Ke" in act.parameters:
            value = np.zeros((nq, nq)) if self.Ke is None else self.Ke
            set_("Ke", as_stiffness(value, name="Ke", block_sizes=[1] * nq, allow_zero=True))
        for name, shape, meaning in (
            ("Qj", (nq, nq), "(#q, #q)"),
            ("Uj", (nq, nw), "(#q, #w)"),
            ("Ug", (nw, nw), "(#w, #w)"),
            ("Sigma", (ns, ns), "(#sigma, #sigma)"),
            ("Qg", (nw, nq), "(#w, #q)"),
        ):
            if (name == "Sigma" and name not in act.parameters) or (name == "Qg" and self.Qg is None):
                continue
            value = getattr(self, name)
            set_(name, _array(np.zeros(shape) if value is None else value, name, shape, meaning))
        size_of = {"fc": c, "q": nq, "w": nw, "sigma": ns}
        set_("size_of", size_of)
        set_("sizes", {v: size_of[k] for v, k in act.variables})

    def _synergy(self, nq: int) -> int:
        if self.S is None:
            S = np.eye(nq)
        else:
            S = np.asarray(self.S, dtype=float) if _numeric(self.S) else None
            if S is None or S.ndim not in (1, 2):
                raise ShapeError(f"S must be a matrix of shape (#q, #sigma) with #q = {nq}; got {_describe(self.S)}")
            if S.ndim == 1:
                S = S.reshape(-1, 1)
            if S.shape[0] != nq:
                raise ShapeError(
                    f"S has shape {S.shape}; expected (#q, #sigma) with #q = {nq} rows, one per hand joint"
                )
        ns = S.shape[1]
        if ns == 0:
            raise ShapeError("S has no columns; expected at least one synergy (#sigma >= 1)")
        if ns > nq:
            raise ShapeError(
                f"S has {ns} synergies for {nq} joints; expected #sigma <= #q (use S = I for a fully actuated hand)"
            )
        object.__setattr__(self, "S", _array(S, "S", (nq, ns), "(#q, #sigma)"))
        return ns

    def _tendons(self, nq: int) -> int:
        if self.R is None:
            raise InputError("R (the tendon matrix, one row of joint coefficients per tendon) is required by an adaptive synergy")
        R = np.asarray(self.R, dtype=float) if _numeric(self.R) else None
        if R is None or R.ndim not in (1, 2):
            raise ShapeError(f"R must be a matrix of shape (#tendons, #q) with #q = {nq}; got {_describe(self.R)}")
        R = R.reshape(1, -1) if R.ndim == 1 else R
        if R.shape[1] != nq or R.shape[0] == 0:
            raise ShapeError(f"R has shape {R.shape}; expected (#tendons, #q) with #q = {nq} columns, one per hand joint")
        object.__setattr__(self, "R", _array(R, "R", R.shape, "(#tendons, #q)"))
        return R.shape[0]

    def parameters(self) -> dict[str, np.ndarray]:
        """The matrices the actuation's equations use, by model attribute (and Q_g, when the
        model has it)."""
        out = {n: getattr(self, n) for n in self.actuation.parameters}
        if self.Qg is not None:
            out["Qg"] = self.Qg
        return out

    @property
    def n_contacts(self) -> int:
        return len(self.contact_sizes)

    def arrays(self) -> dict[str, np.ndarray]:
        """The model's matrices by name (what a matrix file holds)."""
        out = {n: np.asarray(v) for n, v in self.parameters().items()}
        out["contact_sizes"] = np.asarray(self.contact_sizes, dtype=int)
        out["actuation"] = np.asarray(",".join(self.actuation.parts))
        return out


def _numeric(value) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def _describe(value) -> str:
    try:
        return f"shape {np.shape(value)}"
    except Exception:  # pragma: no cover - exotic objects
        return type(value).__name__
