"""Decomposition of the solution space of the FGE (Sec. 4).

The solution space is the nullspace Gamma of the FGM (dimension #w + #sigma when the FGM has
full row rank). A *task* is a (non-)nullity pattern: variables Z required to be zero and
variables N required to be non-zero (Sec. 4.1). Its dimension is

    dim{Z = 0} - dim( sum over n in N of {Z = 0, n = 0} )

and its basis spans a complement of that sum inside {Z = 0}.

{Z = 0} is found by the RREF method of eqs. (24)-(26), applied recursively to one variable
group at a time: with Gamma = [Gamma_a; Gamma_b], rref([Gamma_b^T | I]) = [[U_b; 0] | Pi_b]
and Gamma Pi_b^T's last c_gamma - rank(Gamma_b) columns span the solutions with dphi_b = 0.
Each {Z = 0, n = 0} comes out of that recursion as {Z = 0}'s basis times known coefficients
(the kept rows of Pi_b), so the sum and its complement inside {Z = 0} are found in those
coefficients: by an SVD of the small coefficient matrix in floating point (stacking the bases
themselves would compare the rounding of different RREFs), by exact RREF otherwise.

In floating point the FGM is first equilibrated (power-of-two row and column scaling, which
keeps every nullity pattern; balanced by Ruiz's iteration before an SVD), its nullspace taken by
SVD with rank tolerance ``rtol * sigma_max``, and RREF pivots below ``rtol * max|entry|`` count
as zero. Given its
canonical form with Phi_d* well conditioned, the nullspace is read off it instead: with
Phi_d* invertible the FGM has full row rank and Gamma = [-Phi_i; I] (dependent rows, then the
inputs) is a basis, orthonormalized by QR in the equilibrated coordinates, which exploits the
FGM's block structure and skips the SVD. With
``exact=True`` the FGM is rationalized and everything runs in exact rational arithmetic.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.linalg
from scipy.linalg import lapack

from ..errors import InputError
from ..model.layout import BlockLayout
from .fgm import FGM
from .linalg import (
    DEFAULT_RTOL,
    column_scaling,
    equilibrate,
    nullspace,
    nullspace_exact,
    orthogonal_complement,
    orthonormal_basis,
    rationalize,
    rref_exact,
    rref_null_rows,
)
from .presentation import present
from .tasks import TASKS, Task, tasks_for

__all__ = ["Task", "TASKS", "tasks_for", "Subspace", "SolutionSpace", "Decomposition", "solution_space", "decompose"]


@dataclass(frozen=True)
class Subspace:
    """A task's subspace: its dimension and a basis (columns, in the FGM's variable units).

    ``basis`` has shape (c_Phi, dim); ``blocks()`` splits it by variable, each block of shape
    (block size, dim). Basis vectors are normalized so that the block of the first non-zero
    variable (or the whole vector, for tasks without one) is in reduced echelon form, unless
    that would make the basis ill-conditioned (see ``form`` and ``condition``). The basis is
    presented when first read (a batch that keeps only dimensions never pays for it).
    """

    name: str
    zero: tuple[str, ...]
    nonzero: tuple[str, ...]
    dim: int
    layout: BlockLayout
    _space: "SolutionSpace" = field(repr=False, compare=False)
    _work: np.ndarray = field(repr=False, compare=False)  # a basis in the space's work coordinates

    @cached_property
    def _presented(self) -> tuple[np.ndarray, float, str]:
        return self._space._finish(self._work, self.zero, self.nonzero)

    @property
    def basis(self) -> np.ndarray:
        return self._presented[0]

    @property
    def condition(self) -> float:
        """Normalized condition number of ``basis`` (columns at unit norm; 1 is orthonormal)."""
        return self._presented[1]

    @property
    def form(self) -> str:
        """How the basis is presented: "echelon" (the lead block in reduced echelon form),
        "pivoted" (its best-conditioned entries an identity), "orthonormal" or "empty"."""
        return self._presented[2]

    def blocks(self) -> dict[str, np.ndarray]:
        return self.layout.split(self.basis, axis=0)

    def vector(self, i: int) -> dict[str, np.ndarray]:
        """Basis vector ``i`` split into named blocks."""
        return self.layout.split(self.basis[:, i])


class _Float:
    exact = False

    def __init__(self, rtol: float):
        self.rtol = rtol
        self.max_tolerance = 0.0

    @staticmethod
    def scale(B: np.ndarray) -> float:
        """The magnitude of a basis: its largest entry."""
        return float(abs(B).max()) if B.size else 0.0

    def restrict(self, B: np.ndarray, rows: slice, scale: float) -> tuple[np.ndarray, np.ndarray]:
        """(B C, C), C's columns the row operations of rref([B[rows]^T | I]) without a pivot:
        span(B C) is the part of span(B) where ``rows`` vanish, set to exact zeros there. RREF
        pivots below ``rtol`` times ``scale``, the magnitude of B (never the block's own, which
        may be pure rounding noise), count as zero."""
        tol = self.rtol * scale
        self.max_tolerance = max(self.max_tolerance, tol)
        C = rref_null_rows(B[rows].T, tol=tol).T
        out = B @ C
        out[rows] = 0.0
        return out, C

    def complement(self, coefficients, k: int) -> np.ndarray:
        """A basis (k, k - rank) of a complement of the span of the coefficient columns in R^k:
        the sum of the {Z = 0, n = 0} inside {Z = 0}, decided by an SVD of the small, column-
        normalized coefficient matrix (the stacked bases themselves carry the rounding of every
        RREF before them). One coefficient matrix has full column rank: its columns are rows of
        an RREF's row operations, whose singular values are at least 1 ([-L2 L1^-1, I] P)."""
        if len(coefficients) == 1:  # one span: of full rank (rows of an invertible row-operation matrix)
            return orthogonal_complement(coefficients[0])
        C = np.hstack(coefficients)
        norms = np.sqrt(np.einsum("ij,ij->j", C, C))
        kept = norms > 0
        if not kept.all():
            C, norms = C[:, kept], norms[kept]
        if not norms.size:
            return np.eye(k)
        U, s, _, info = lapack.dgesdd(C / norms, compute_uv=1, full_matrices=1)
        if info:  # pragma: no cover - gesdd did not converge
            U, s, _ = np.linalg.svd(C / norms, full_matrices=True)
        rank = int(np.count_nonzero(s > self.rtol * s[0]))
        return U[:, rank:]

    eye = staticmethod(np.eye)
    ncols = staticmethod(lambda B: B.shape[1])
    to_float = staticmethod(lambda B: B)


class _Exact:
    exact = True
    rtol = 0.0
    max_tolerance = 0.0

    scale = staticmethod(lambda B: None)

    @staticmethod
    def restrict(B, rows: slice, scale=None):
        """(B C, C) as :meth:`_Float.restrict`, in exact rational arithmetic."""
        idx = list(range(rows.start, rows.stop))
        X = B.extract(idx, list(range(B.cols))).T
        R, piv = rref_exact(X.row_join(_Exact.eye(X.rows)), ncols=len(idx))
        C = R[len(piv) :, len(idx) :].T
        return B @ C, C  # the rows ``rows`` of B C are zero already

    @staticmethod
    def eye(n):
        import sympy

        return sympy.eye(n)

    def complement(self, coefficients, k: int):
        """Unit vectors completing the span of the coefficient columns to R^k (exact RREF)."""
        import sympy

        m = sum(c.cols for c in coefficients)
        stacked = sympy.Matrix.hstack(*coefficients, sympy.eye(k))
        _, piv = rref_exact(stacked)
        return sympy.eye(k).extract(list(range(k)), [p - m for p in piv if p >= m])

    ncols = staticmethod(lambda B: B.cols)
    to_float = staticmethod(lambda B: np.array(B.tolist(), dtype=float).reshape(B.rows, B.cols))


@dataclass(frozen=True)
class SolutionSpace:
    """The nullspace of an FGM and the tools to read (non-)nullity patterns off it.

    ``gamma`` (shape (c_Phi, nullity)) is a basis in the FGM's variable units; ``rank`` the
    FGM's rank; ``certificate`` the tolerances and singular values that decided it.
    """

    gamma: np.ndarray
    layout: BlockLayout
    rank: int
    certificate: dict
    method: str
    _work: object  # the basis the RREF method runs on (scaled float, or exact rational)
    _scale: np.ndarray  # column scaling: dphi = scale * (work coordinates)
    _backend: object
    _cache: dict = field(default_factory=dict, repr=False, compare=False)  # {Z = 0} bases by Z
    #: the FGM in work coordinates (Phi* diag(scale)), to put presented bases back on it exactly
    _matrix: np.ndarray | None = field(default=None, repr=False, compare=False)

    @property
    def dim(self) -> int:
        return self.gamma.shape[1]

    @property
    def _matrix_max(self) -> float:
        if "matrix_max" not in self._cache:
            self._cache["matrix_max"] = max(float(abs(self._matrix).max()), 1e-300)
        return self._cache["matrix_max"]

    def _check_names(self, names: Iterable[str], what: str, task: str | None = None) -> tuple[str, ...]:
        names = tuple(names)
        bad = [n for n in names if n not in self.layout.names]
        if bad:
            what = what if task is None else f"{what} {task!r}"
            raise InputError(f"{what} names unknown variable(s) {bad}; the variables are {', '.join(self.layout.names)}")
        return names

    def _restrict(self, B, name: str, key: tuple[str, ...]):
        """RREF method (eqs. 24-26): the part of span(B) where the variable ``name`` vanishes,
        B the basis of {``key`` = 0}. Returns (its basis B C, the coefficients C in terms of B's
        columns)."""
        rows = self.layout.slice(name)
        be = self._backend
        k = be.ncols(B)
        if k == 0 or rows.start == rows.stop:
            return B, be.eye(k)
        scales = self._cache.setdefault("scales", {})  # by Z, beside the bases: a basis serves several RREFs
        if key not in scales:
            scales[key] = be.scale(B)
        return be.restrict(B, rows, scales[key])

    def zero_space(self, zero: Iterable[str]):
        """Basis (in work coordinates) of {Z = 0}, one RREF per variable (recursive use); the
        bases of the prefixes are kept, since the tasks of Sec. 4.1 share them."""
        return self._zero_space(self._check_names(zero, "zero"))

    def _zero_space(self, names: tuple[str, ...]):
        cache = self._cache
        B, done = self._work, ()
        for name in names:
            key = done + (name,)
            if key not in cache:
                cache[key] = self._restrict(B, name, done)
            B, done = cache[key][0], key
        return B

    def subspace(self, name: str, *, zero: Iterable[str] = (), nonzero: Iterable[str] = ()) -> Subspace:
        """The subspace of the task with ``zero`` variables zero and ``nonzero`` ones non-zero."""
        zero = self._check_names(zero, "task", name)
        nonzero = self._check_names(nonzero, "task", name)
        be = self._backend
        BZ = self._zero_space(zero)
        k = be.ncols(BZ)
        if nonzero and k:
            for n in nonzero:  # {Z = 0, n = 0}, shared with other tasks
                self._zero_space(zero + (n,))
            coefficients = [self._cache[zero + (n,)][1] for n in nonzero]  # in terms of BZ's columns
            complement = BZ @ be.complement(coefficients, k)
        else:
            complement = BZ
        work = be.to_float(complement)
        return Subspace(name, zero, nonzero, work.shape[1], self.layout, self, work)

    def _finish(self, work: np.ndarray, zero: tuple[str, ...], nonzero: tuple[str, ...]) -> tuple[np.ndarray, float, str]:
        """A subspace's presented basis (FGM units), its condition and form, from its basis in
        work coordinates."""
        if not self._backend.exact and self._matrix is not None:
            work = self._onto_zero_space(work, zero)
        basis, condition, form = self._present(work * self._scale[:, None], nonzero)
        basis.setflags(write=False)
        return basis, condition, form

    def _onto_zero_space(self, V: np.ndarray, zero: tuple[str, ...]) -> np.ndarray:
        """V (work coordinates) moved onto {Phi* dphi = 0, Z = 0} exactly, by the least correction
        of its free rows. The RREF method zeroes the Z rows of combinations whose Z part is at its
        pivot tolerance, which leaves a residual of that order where the geometry is nearly
        degenerate; the correction removes it (it is skipped at rounding level)."""
        if V.size == 0:
            return V
        residual = self._matrix @ V  # V's Z rows are zero
        if float(abs(residual).max()) <= 1e-14 * self._matrix_max * float(abs(V).max()):
            return V
        free = np.ones(V.shape[0], bool)
        if zero:
            free[self.layout.indices(zero)] = False
        A = self._matrix[:, free]
        out = V.copy()
        out[free] -= scipy.linalg.lstsq(A, residual, lapack_driver="gelsy", check_finite=False)[0]
        return out

    def _present(self, V: np.ndarray, lead: tuple[str, ...]) -> tuple[np.ndarray, float, str]:
        """See :func:`graspkit.algebra.presentation.present`; ``lead`` names the lead block."""
        rows = self.layout.span(lead) if lead else slice(None)  # a slice where the lead blocks are adjacent
        return present(V, self.layout.indices(lead) if rows is None else rows)


#: the canonical form gives the nullspace when cond(Phi_d*) is below this
CANONICAL_MAX_CONDITION = 1e8
#: Ruiz iterations of the equilibration before an SVD rank decision (they stop once balanced)
RUIZ_ITERATIONS = 30


def _canonical_nullspace(cols: BlockLayout, canonical) -> np.ndarray:
    """Gamma = [-Phi_i; I] (eq. 18) in the FGM's variable order: the outputs' rows -Phi_i, the
    inputs' an identity."""
    gamma = np.zeros((cols.total, canonical.independent.total))
    for layout, block in ((canonical.dependent, -canonical.phi_i), (canonical.independent, None)):
        for name in layout.names:
            rows, part = cols.slice(name), layout.slice(name)
            if block is None:
                gamma[rows, part] = np.eye(part.stop - part.start)
            else:
                gamma[rows] = block[part]
    return gamma


def solution_space(
    fgm: FGM,
    *,
    rtol: float = DEFAULT_RTOL,
    exact: bool = False,
    max_denominator: int = 10**6,
    canonical=None,
) -> SolutionSpace:
    """The solution space of ``fgm`` (Sec. 4): float with relative tolerance ``rtol``, or exact.

    ``exact=True`` rounds each FGM entry to the closest rational with denominator at most
    ``max_denominator`` and computes nullspace and RREFs exactly (small problems only). It is
    meant for exactly rational data (like the paper's example): rounding entries one by one
    breaks the exact dependencies between them that floating-point data carry.
    """
    if not (isinstance(rtol, (int, float)) and 0 < rtol < 1):
        raise InputError(f"rtol must be a number in (0, 1); got {rtol!r}")
    n = fgm.cols.total
    if exact:
        A = rationalize(fgm.matrix, max_denominator=max_denominator)
        work, rank = nullspace_exact(A)
        backend: object = _Exact()
        scale = np.ones(n)
        gamma = _Exact.to_float(work)
        cert = {"tolerance": 0.0, "max_denominator": max_denominator}
        method = "exact"
    else:
        cond = getattr(canonical, "condition_number", None)
        if cond is not None and cond < CANONICAL_MAX_CONDITION:
            c = column_scaling(fgm.matrix)
            work = orthonormal_basis(_canonical_nullspace(fgm.cols, canonical) / c[:, None])
            rank = fgm.shape[0]
            cert = {"tolerance": 0.0, "sigma_max": None, "sigma_min_kept": None, "sigma_max_dropped": None,
                    "nullspace": f"canonical form (cond(Phi_d*) {cond:.3g})"}
        else:  # the rank by SVD: Ruiz-balanced, so that soft springs beside stiff ones are not taken for zero
            r, c = equilibrate(fgm.matrix, iterations=RUIZ_ITERATIONS)
            work, rank, cert = nullspace(r[:, None] * fgm.matrix * c[None, :], rtol=rtol)
            cert["nullspace"] = "SVD"
        backend = _Float(rtol)
        scale = c
        gamma = work * c[:, None]
        method = "rref"
    cert = dict(cert, rtol=0.0 if exact else rtol)
    gamma.setflags(write=False)
    return SolutionSpace(gamma, fgm.cols, rank, cert, method, work, scale, backend, _matrix=fgm.matrix * scale[None, :])


@dataclass(frozen=True)
class Decomposition:
    """Every task subspace of Sec. 4.1 for one FGM, with the certificates that decided them."""

    space: SolutionSpace
    subspaces: dict[str, Subspace]
    #: the task definitions the subspaces were computed for
    tasks: dict = field(default_factory=dict)

    @property
    def solution_space_dim(self) -> int:
        return self.space.dim

    @property
    def rank(self) -> int:
        return self.space.rank

    @property
    def tolerances(self) -> dict:
        """Relative tolerance, the absolute SVD rank tolerance (on the equilibrated FGM) and the
        largest absolute RREF pivot tolerance used."""
        return {
            "rtol": self.space.certificate["rtol"],
            "rank_tolerance": self.space.certificate["tolerance"],
            "rref_tolerance": float(self.space._backend.max_tolerance),
            "sigma_min_kept": self.space.certificate.get("sigma_min_kept"),
            "sigma_max_dropped": self.space.certificate.get("sigma_max_dropped"),
            "nullspace": self.space.certificate.get("nullspace", "exact"),
            "method": self.space.method,
        }

    def __getitem__(self, name: str) -> Subspace:
        try:
            return self.subspaces[name]
        except KeyError:
            raise InputError(f"no subspace {name!r}; the subspaces are {', '.join(self.subspaces)}") from None


def decompose(
    fgm: FGM,
    *,
    tasks: Mapping[str, Task] | None = None,
    rtol: float = DEFAULT_RTOL,
    exact: bool = False,
    max_denominator: int = 10**6,
    canonical=None,
) -> Decomposition:
    """Solution space of ``fgm`` and the subspaces of ``tasks`` (default: :func:`tasks_for`
    its actuation).

    ``canonical`` (the FGM's :class:`~graspkit.algebra.canonical.CanonicalForm`) lets the nullspace be
    read off it instead of an SVD, when Phi_d* is well conditioned."""
    space = solution_space(fgm, rtol=rtol, exact=exact, max_denominator=max_denominator, canonical=canonical)
    tasks = tasks_for(fgm.actuation) if tasks is None else tasks
    subs = {name: space.subspace(name, zero=t.zero, nonzero=t.nonzero) for name, t in tasks.items()}
    return Decomposition(space, subs, dict(tasks))
