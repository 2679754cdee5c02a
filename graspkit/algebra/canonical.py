"""The canonical form of the FGM (cFGM, Sec. 3.1-3.2).

With inputs dphi_i (default ``dw, dsigma_r``) and outputs dphi_d (the rest), eq. (16) splits
Phi* = [Phi_d*, Phi_i*]; the canonical form is ``[I, Phi_i]`` with Phi_i = Phi_d*^-1 Phi_i*
(eq. 17), so that ``dphi_d = -Phi_i dphi_i`` (eq. 18). Its blocks (eq. 19) are named by
output and input: ``W[x]`` is the block of output x for the first input (dw, or du), ``R[x]``
for the second (dsigma_r, or deta), so that ``dx = -(W[x] d(first) + R[x] d(second))``.

Footnote 5's other input choices are ``inputs=("u", "sigma_r")``, ``("w", "eta")`` and
``("u", "eta")``. For another actuation chain (:mod:`graspkit.model.actuation`) the second input is
its reference (default) or its actuation force, e.g. ``("w", "q_r")`` or ``("w", "tau")`` for
compliant joints alone. Phi_d* is factorized (LU), never inverted explicitly.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.linalg.lapack

from ..errors import InputError, SingularFGMError
from ..model.actuation import Actuation, actuation
from ..model.layout import BlockLayout
from .fgm import FGM

__all__ = [
    "DEFAULT_INPUTS",
    "INPUT_CHOICES",
    "CanonicalForm",
    "canonical_form",
    "check_inputs",
    "singularity_diagnosis",
]

DEFAULT_INPUTS = ("w", "sigma_r")
#: footnote 5: the first input is the wrench or the object displacement, the second the
#: synergy reference or the synergy actuation force
INPUT_CHOICES = (("w", "u"), ("sigma_r", "eta"))
#: Phi_d* is taken as singular below this reciprocal condition number (1-norm)
SINGULAR_RCOND = 1e3 * np.finfo(float).eps


def check_inputs(inputs, act: Actuation | None = None) -> tuple[str, str]:
    """Validate an input choice for the actuation ``act`` (default: the soft synergy); None
    means its default (dw and its reference). Returns the choice as a tuple (first, second)."""
    act = actuation() if act is None else act
    if inputs is None:
        return act.default_inputs
    inputs = tuple(inputs)
    choices = act.input_choices
    if len(inputs) != 2 or inputs[0] not in choices[0] or inputs[1] not in choices[1]:
        valid = ", ".join(f"({a}, {b})" for a in choices[0] for b in choices[1])
        raise InputError(
            f"inputs {inputs} are not a valid choice for the actuation {act.describe()}; expected one of {valid}"
        )
    return inputs  # type: ignore[return-value]


@dataclass(frozen=True)
class CanonicalForm:
    """Phi_i of eq. (17) with named blocks, and its certificates.

    ``phi_i`` has shape (r_Phi, #inputs): rows laid out by ``dependent``, columns by
    ``independent``. ``condition_number`` is the 1-norm condition estimate of Phi_d* (None
    when the method does not factorize it); ``residual`` is
    ||Phi_d* Phi_i - Phi_i*||_F / ||Phi_i*||_F.
    """

    phi_i: np.ndarray
    dependent: BlockLayout
    independent: BlockLayout
    condition_number: float | None
    residual: float
    method: str
    #: GEROME-B's pivots as (equation, variable) pairs, in elimination order
    pivots: tuple[tuple[str, str], ...] = ()

    @property
    def inputs(self) -> tuple[str, str]:
        return self.independent.names  # type: ignore[return-value]

    def block(self, output: str, input: str) -> np.ndarray:
        """The block of eq. (19) mapping input ``input`` to output ``output``."""
        return self.phi_i[self.dependent.slice(output), self.independent.slice(input)]

    @property
    def W(self) -> dict[str, np.ndarray]:
        """Blocks of the first input (dw by default): ``W[x]``, x among the outputs."""
        return {x: self.block(x, self.inputs[0]) for x in self.dependent.names}

    @property
    def R(self) -> dict[str, np.ndarray]:
        """Blocks of the second input (dsigma_r by default): ``R[x]``, x among the outputs."""
        return {x: self.block(x, self.inputs[1]) for x in self.dependent.names}

    def response(self, inputs: Mapping[str, object] | None = None, **kw) -> dict[str, np.ndarray]:
        """Eq. (18): the outputs for given inputs, e.g. ``response(dw=..., dsigma_r=...)``.

        Inputs are named with or without the leading ``d``; a missing input is zero.
        """
        given = dict(inputs or {}, **kw)
        named = {}
        known = (*self.dependent.names, *self.independent.names)
        for key, value in given.items():
            name = key[1:] if key.startswith("d") and key[1:] in known else key
            if name not in self.independent:
                raise InputError(
                    f"input {key!r} is not an input of this canonical form; the inputs are "
                    + ", ".join("d" + n for n in self.independent.names)
                )
            named[name] = value
        x = self.independent.join(named)
        return self.dependent.split(-(self.phi_i @ x))

    # --- the named properties of Sec. 3.2 ------------------------------------------------
    def _require(self, first=None, second=None, what="") -> None:
        if (first and self.inputs[0] != first) or (second and self.inputs[1] != second):
            raise InputError(
                f"{what} is defined for inputs with d{first or self.inputs[0]} and "
                f"d{second or self.inputs[1]}; this canonical form has inputs "
                + ", ".join("d" + n for n in self.inputs)
            )

    @property
    def controllable_internal_forces(self) -> np.ndarray:
        """R_f (Sec. 3.2.1): its columns span the contact forces the actuation can generate."""
        return self.R["fc"]

    @property
    def contact_force_transmission(self) -> np.ndarray:
        """-W_f (Sec. 3.2.2): contact force variation per external wrench variation."""
        self._require(first="w", what="the contact force transmission -W_f")
        return -self.W["fc"]

    @property
    def controllable_object_displacements(self) -> np.ndarray:
        """R_u (Sec. 3.2.3): its columns span the object displacements the actuation can impose."""
        self._require(first="w", what="the controllable object displacements R_u")
        return self.R["u"]

    @property
    def grasp_compliance(self) -> np.ndarray:
        """C_g = -W_u (Sec. 3.2.4): du = C_g dw at constant actuation. Shape (#w, #w)."""
        self._require(first="w", what="the grasp compliance C_g = -W_u")
        return -self.W["u"]

    @property
    def grasp_stiffness(self) -> np.ndarray:
        """K_g = -W_w for input du (footnote 5): dw = K_g du at constant actuation."""
        self._require(first="u", what="the grasp stiffness -W_w")
        return -self.W["w"]


def split_columns(fgm: FGM, inputs: tuple[str, str]) -> tuple[BlockLayout, BlockLayout]:
    dependent = fgm.cols.sub(v for v in fgm.cols.names if v not in inputs)
    return dependent, fgm.cols.sub(inputs)


def canonical_form(fgm: FGM, *, inputs=None) -> CanonicalForm:
    """The cFGM of ``fgm`` for the given input choice (default: dw and the actuation's
    reference), by LU factorization of Phi_d*.

    Raises :class:`SingularFGMError` when Phi_d* is (numerically) singular, naming the
    variable and equation blocks involved.
    """
    inputs = check_inputs(inputs, fgm.actuation)
    dependent, independent = split_columns(fgm, inputs)
    # Fortran order, as LAPACK takes them (no copies inside the calls)
    phi_d = np.asfortranarray(fgm.columns(dependent.names))
    phi_i_star = np.asfortranarray(fgm.columns(independent.names))
    # LAPACK directly (getrf, gecon, getrs): scipy.linalg's wrappers add checks that cost more
    # than the factorization at this size; a singular Phi_d* is caught by its condition below
    lu, piv, info = scipy.linalg.lapack.dgetrf(phi_d)
    anorm = float(np.abs(phi_d).sum(axis=0).max(initial=0.0))  # the 1-norm
    rcond = scipy.linalg.lapack.dgecon(lu, anorm, norm="1")[0] if info == 0 else 0.0
    if not rcond > SINGULAR_RCOND:
        raise singularity_diagnosis(phi_d, dependent, fgm.rows, inputs)
    phi_i = scipy.linalg.lapack.dgetrs(lu, piv, phi_i_star)[0]
    phi_i.setflags(write=False)
    return CanonicalForm(
        phi_i=phi_i,
        dependent=dependent,
        independent=independent,
        condition_number=float(1.0 / rcond),
        residual=residual_of(phi_d, phi_i, phi_i_star),
        method="lu",
    )


def residual_of(phi_d: np.ndarray, phi_i: np.ndarray, phi_i_star: np.ndarray) -> float:
    scale = max(np.linalg.norm(phi_i_star), np.finfo(float).tiny)
    return float(np.linalg.norm(phi_d @ phi_i - phi_i_star) / scale)


def singularity_diagnosis(phi_d, dependent: BlockLayout, rows: BlockLayout, inputs) -> SingularFGMError:
    """A :class:`SingularFGMError` naming the blocks that carry Phi_d*'s null vectors."""
    U, s, Vt = np.linalg.svd(phi_d)
    tol = max(phi_d.shape) * np.finfo(float).eps * s[0] * 1e3
    k = max(int(np.sum(s <= tol)), 1)
    right = np.sum(Vt[-k:] ** 2, axis=0)
    left = np.sum(U[:, -k:] ** 2, axis=1)

    def involved(layout: BlockLayout, weights: np.ndarray) -> tuple[str, ...]:
        share = {n: float(np.sum(weights[layout.slice(n)])) for n in layout.names}
        total = sum(share.values()) or 1.0
        return tuple(n for n in layout.names if share[n] / total > 0.05)

    variables, equations = involved(dependent, right), involved(rows, left)
    hint = ""
    if "u" in variables and "w" in inputs:
        hint = " (the object is not held: some object displacement meets no contact stiffness)"
    elif "q" in variables:
        hint = " (some joint motion meets no stiffness)"
    message = (
        f"the FGM has no canonical form for inputs {', '.join('d' + i for i in inputs)}: "
        f"Phi_d* is singular (rank deficiency {k}, condition > {1 / SINGULAR_RCOND:.1e}); "
        f"its null vectors involve variables {', '.join(variables)} and equations {', '.join(equations)}{hint}"
    )
    return SingularFGMError(message, variables=variables, equations=equations)
