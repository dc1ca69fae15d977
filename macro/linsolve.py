"""Linear solves for Newton: a direct solver for small systems, AMG-preconditioned Krylov for large ones.

**Direct** (``method = "direct"``; small systems and all 2D ones up to the threshold below).
Factorising is the expensive part (SuperLU with minimum-degree ordering on AᵀA+A, symmetric mode
for the symmetric tangents of the laws).  Between time steps, and between Newton iterations, the
tangent changes little, so the last factorisation preconditions a Krylov solve (CG for symmetric,
GMRES otherwise) of the current tangent; only when that needs more than ``max_krylov`` iterations is
the current tangent factorised anew.  The Newton direction is that of the exact consistent tangent to
a relative Krylov tolerance of 1e-6 (an inexact Newton method: the residual still drops by about six
orders per iteration, and convergence is judged on the nonlinear residual alone).

**Iterative** (``method = "iterative"``).  The fill of a sparse factorisation grows much faster in 3D
than in 2D (SuperLU had not factorised 200,000 3D DOFs after 4 minutes at 5.5 GiB), so large systems
are solved by conjugate
gradients (the consistent tangents of all four laws are symmetric, see ``macro/README.md``; with a
Coulomb wall the tangent is not, and restarted GMRES is used) preconditioned by one
V-cycle of smoothed-aggregation algebraic multigrid (pyamg).  The hierarchy is built on the tangent
with the constrained DOFs put back as decoupled diagonal rows, so that the DOFs of one node stay one
block (node-wise aggregation, ``blocksize = dim``), with the rigid-body modes as near-null space, and
energy-minimising prolongation smoothing (measured at 10⁵ 3D DOFs: 23 CG iterations instead of 38 with
Jacobi smoothing, and no more set-up time).  CG is this module's own loop (see ``_dot`` for why).

The hierarchy is reused for later tangents (Newton iterations, time steps) while it still works: a
solve with an old hierarchy may take twice the iterations a fresh one needed for the same reduction
before the hierarchy is rebuilt and the solve continues from where it stopped; a solve that converged
but more than ``REBUILD_SLOWDOWN`` times slower per decade of residual reduction than right after the
set-up marks the hierarchy for rebuilding before the next solve.

Tolerance (inexact Newton, tied to Newton's own test ‖R_free‖ <= tol · ref): Newton passes the
absolute residual ``target`` = 0.1 · tol · ref that the linear solve has to reach, so the error of the
linear solve alone never keeps Newton from converging, and a nearly linear step (the instantaneous
load, a short creep step) needs one Newton iteration as with the direct solver.  The relative
tolerance η = target / ‖b‖ (b = R_free) is therefore tight far from convergence and loose close to it;
it is kept <= ``ETA_MAX`` = 1e-2 (every Newton direction good to two digits) and >= ``ETA_MIN`` = 1e-11
(about what CG reaches in double precision).  The true residual ‖b - A x‖ is checked after the Krylov
method returns.  If a freshly built hierarchy does not
reach the tolerance within ``max_iterations``, :class:`LinearSolverError` says so (it is not retried
with a shorter time step: that would not change a preconditioner that does not work).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

METHODS = ("auto", "direct", "iterative")
# "auto" switches to the iterative solver above these numbers of free DOFs.  Measured on the development
# machine (benchmarks/bench_macro.py, time per creep step direct / iterative): 3D P1, 10,000 DOFs
# 0.35 / 0.44 s, 20,000 DOFs 1.39 / 1.19 s; in 2D the factorisation stays cheap: axisymmetric P2, 50,000
# DOFs 1.5 / 3.8 s, 200,000 DOFs 2.5 / 13.6 s (1.7 / 1.3 GiB).  The 2D threshold is where the direct
# solver's memory, growing a little faster than the DOFs, would approach 10 GiB.
AUTO_ITERATIVE_ABOVE = {2: 1_000_000, 3: 20_000}
ETA_MIN, ETA_MAX = 1e-11, 1e-2
REBUILD_SLOWDOWN = 1.5


class LinearSolverError(RuntimeError):
    """The iterative linear solver did not reach its tolerance."""


@dataclass(frozen=True)
class LinearSolverOptions:
    """Choice of the linear solver (model TOML: table ``[custom.linear_solver]``).

    method: "auto" (direct up to ``iterative_above`` free DOFs, iterative above), "direct" or
    "iterative"; iterative_above: the threshold for "auto" (default: 20,000 in 3D, 1,000,000 in 2D);
    max_iterations: Krylov iterations allowed per linear solve with a fresh AMG hierarchy."""

    method: str = "auto"
    iterative_above: int | None = None
    max_iterations: int = 500

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method {self.method!r}: expected one of {', '.join(METHODS)}")
        if self.iterative_above is not None and not (
            isinstance(self.iterative_above, (int, np.integer)) and self.iterative_above >= 0
        ):
            raise ValueError(f"iterative_above {self.iterative_above!r}: expected a number of DOFs >= 0")
        if not (isinstance(self.max_iterations, (int, np.integer)) and self.max_iterations >= 1):
            raise ValueError(f"max_iterations {self.max_iterations!r}: expected an integer >= 1")

    def resolve(self, nfree: int, dim: int) -> str:
        if self.method != "auto":
            return self.method
        limit = self.iterative_above if self.iterative_above is not None else AUTO_ITERATIVE_ABOVE[3 if dim >= 3 else 2]
        return "iterative" if nfree > limit else "direct"


def as_options(spec) -> LinearSolverOptions:
    """A method name, a :class:`LinearSolverOptions`, a dict of its fields, or None (defaults)."""
    if spec is None:
        return LinearSolverOptions()
    if isinstance(spec, LinearSolverOptions):
        return spec
    if isinstance(spec, str):
        return LinearSolverOptions(method=spec)
    if isinstance(spec, dict):
        return LinearSolverOptions(**spec)
    raise TypeError(f"linear solver {spec!r}: expected a method name or LinearSolverOptions")


class LinearSolver:
    """Solves the free-DOF tangent systems of one problem.

    ``near_nullspace`` (ndofs, k) holds the rigid-body modes on *all* DOFs, or is a callable returning
    them, called at the first AMG set-up only (a direct solve never needs them); ``free`` the DOFs that
    are unknowns of the system; ``blocksize`` is the number of DOFs per node in that full numbering.
    Without them the AMG works on the free system with its default (constant) near-null space."""

    def __init__(
        self,
        symmetric: bool = True,
        rtol: float = 1e-6,
        max_krylov: int = 25,
        options=None,
        dim: int = 3,
        near_nullspace: np.ndarray | Callable[[], np.ndarray] | None = None,
        free: np.ndarray | None = None,
        blocksize: int = 1,
    ):
        self.symmetric, self.rtol, self.max_krylov = symmetric, rtol, max_krylov
        self.options = as_options(options)
        self.dim = dim
        self.near_nullspace, self.free, self.blocksize = near_nullspace, free, blocksize
        self._amg_space = None  # what _setup needs of free and the near-null space, see _amg_inputs
        self.method = None if self.options.method == "auto" else self.options.method
        self.lu = None
        self.factorisations = 0
        self.krylov_iterations = 0
        self.amg_setups = 0
        self.amg_levels, self.amg_complexity = 0, 0.0
        self.solves = 0
        self._amg = None  # (preconditioner LinearOperator, use CG?)
        self._per_decade = None  # Krylov iterations per decade of residual reduction, fresh hierarchy

    @property
    def near_nullspace(self) -> np.ndarray | None:
        if callable(self._near_nullspace):
            self._near_nullspace = np.asarray(self._near_nullspace())
        return self._near_nullspace

    @near_nullspace.setter
    def near_nullspace(self, value):
        self._near_nullspace = value
        self._amg_space = None

    @property
    def free(self) -> np.ndarray | None:
        return self._free

    @free.setter
    def free(self, value):
        self._free = value
        self._amg_space = None

    def reset(self):
        self.lu = None
        self._amg = None

    def solve(self, A, b: np.ndarray, target: float | None = None) -> np.ndarray:
        """x with A x = b; ``target``: absolute residual norm that suffices (used by the iterative
        solver; the direct one solves to its own fixed relative tolerance)."""
        if b.size == 0:
            return b.copy()
        if self.method is None:
            self.method = self.options.resolve(A.shape[0], self.dim)
        self.solves += 1
        if self.method == "iterative":
            return self._solve_iterative(A, b, target)
        return self._solve_direct(A, b)

    # -- direct --------------------------------------------------------------------------------------
    def _factorise(self, A):
        opts = dict(permc_spec="MMD_AT_PLUS_A")
        if self.symmetric:
            opts.update(diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        self.lu = sla.splu(A.tocsc(), **opts)
        self.factorisations += 1

    def _solve_direct(self, A, b):
        if self.lu is not None:
            M = sla.LinearOperator(A.shape, matvec=self.lu.solve, dtype=float)
            count = [0]

            def cb(_):
                count[0] += 1

            if self.symmetric:
                x, info = sla.cg(A, b, rtol=self.rtol, atol=0.0, maxiter=self.max_krylov, M=M, callback=cb)
            else:
                x, info = sla.gmres(
                    A,
                    b,
                    rtol=self.rtol,
                    atol=0.0,
                    restart=self.max_krylov,
                    maxiter=1,
                    M=M,
                    callback=cb,
                    callback_type="pr_norm",
                )
            self.krylov_iterations += count[0]
            if info == 0 and np.all(np.isfinite(x)):
                return x
        self._factorise(A)
        x = self.lu.solve(b)
        if not np.all(np.isfinite(x)):
            raise np.linalg.LinAlgError(
                "the tangent matrix is singular (are rigid-body motions constrained by the displacement conditions?)"
            )
        return x

    # -- iterative -----------------------------------------------------------------------------------
    def _setup(self, A):
        import pyamg  # imported here: only large models need it

        use_cg = self.symmetric
        if use_cg:
            # CG needs a symmetric matrix; the laws' tangents are symmetric up to rounding in the
            # assembly (measured 2e-16 relative), so anything larger means a non-symmetric tangent
            asym = abs(A - A.T).max() if A.nnz else 0.0
            if asym > 1e-10 * abs(A).max():
                use_cg = False
        n = A.shape[0]
        constrained, B = self._amg_inputs(n)
        if constrained is not None:
            # the constrained DOFs' decoupled rows: see _amg_inputs for why
            N = B.shape[0]
            free = self.free
            coo = A.tocoo()
            d = float(np.abs(A.diagonal()).mean()) or 1.0
            Af = sp.csr_matrix(
                (
                    np.concatenate([coo.data, np.full(constrained.size, d)]),
                    (np.concatenate([free[coo.row], constrained]), np.concatenate([free[coo.col], constrained])),
                ),
                shape=(N, N),
            )
            bs = self.blocksize if N % self.blocksize == 0 else 1
            mat = Af.tobsr(blocksize=(bs, bs)) if bs > 1 else Af
            ml = pyamg.smoothed_aggregation_solver(
                mat, B=B, symmetry="symmetric" if use_cg else "nonsymmetric", smooth="energy"
            )
            cycle = _v_cycle(ml)
            work = np.zeros(N)

            def apply(v):
                work[:] = 0.0
                work[free] = v
                return cycle(work)[free]
        else:
            ml = pyamg.smoothed_aggregation_solver(
                A.tocsr(), B=B, symmetry="symmetric" if use_cg else "nonsymmetric", smooth="energy"
            )
            apply = _v_cycle(ml)
        self._amg = (sla.LinearOperator((n, n), matvec=apply, dtype=float), use_cg)
        self.amg_levels = len(ml.levels)
        self.amg_complexity = ml.operator_complexity()
        self.amg_setups += 1

    def _amg_inputs(self, n: int):
        """(constrained DOFs, near-null space on the full numbering with their rows zero) for a hierarchy
        on the full numbering, or (None, near-null space rows of the n unknowns, or None) for one on the
        system itself.  Computed at the first set-up and kept: they depend on ``free`` and the near-null
        space alone, not on the tangent."""
        if self._amg_space is None:
            B, free = self.near_nullspace, self.free
            if B is None:
                space = (None, None)
            elif free is not None:
                if len(free) != n:
                    raise ValueError(f"a system of {n} unknowns, but {len(free)} free DOFs")
                if len(free) != B.shape[0]:
                    # the constrained DOFs are put back as decoupled rows (see _setup) so that the
                    # blocks of the full numbering are whole nodes; the near-null space is zero there,
                    # so the coarse spaces do not contain them and the smoother solves them exactly
                    constrained = np.setdiff1d(np.arange(B.shape[0]), free)
                    Bf = np.array(B, dtype=float)
                    Bf[constrained] = 0.0
                    space = (constrained, Bf)
                else:
                    # every DOF is free, but the system's row i is still DOF free[i]: the modes must be
                    # sampled at those DOFs in that order (B[:n] would be right only for free = 0..n-1)
                    space = (None, B[free])
            elif B.shape[0] == n:
                space = (None, B)
            else:
                # without free, nothing says which n of the near-null space's rows are the unknowns
                raise ValueError(
                    f"a near-null space on {B.shape[0]} DOFs for a system of {n} unknowns needs the free DOFs"
                )
            self._amg_space = space
        return self._amg_space

    def _krylov(self, A, b, x, tol_abs, cap):
        """Krylov iterations from x until the true residual is <= tol_abs or cap iterations; returns
        (x, iterations, initial residual norm, final residual norm)."""
        M, use_cg = self._amg
        its = 0
        r = vector_norm(b - A @ x) if x.any() else vector_norm(b)
        r0 = r
        while r > tol_abs and its < cap and np.isfinite(r):
            if use_cg:
                x, n_it = _pcg(A, b, x, M.matvec, tol_abs, cap - its)
            else:
                count = [0]

                def cb(_):
                    count[0] += 1

                restart = min(50, cap - its)
                x, _ = sla.gmres(
                    A,
                    b,
                    x0=x,
                    rtol=tol_abs / vector_norm(b),
                    atol=0.0,
                    restart=restart,
                    maxiter=math.ceil((cap - its) / restart),
                    M=M,
                    callback=cb,
                    callback_type="pr_norm",
                )
                n_it = count[0]
            # the Krylov methods test a recursively updated (GMRES: preconditioned) residual; the true
            # one decides, and a round without iterations (that residual already small) would not
            # progress, so it counts as one
            its += max(n_it, 1)
            r = vector_norm(b - A @ x)
        return x, its, r0, r

    def _solve_iterative(self, A, b, target):
        bnorm = vector_norm(b)
        if bnorm == 0.0:
            return np.zeros_like(b)
        eta = self.rtol if target is None else min(ETA_MAX, max(ETA_MIN, target / bnorm))
        tol_abs = eta * bnorm
        decades = -math.log10(eta)
        x = np.zeros_like(b)
        if self._amg is not None:
            # an old hierarchy: allowed twice what a fresh one needed for this reduction
            cap = self.options.max_iterations
            if self._per_decade is not None:
                cap = min(cap, max(10, math.ceil(2.0 * self._per_decade * decades)))
            x, its, r0, r = self._krylov(A, b, x, tol_abs, cap)
            self.krylov_iterations += its
            if r <= tol_abs:
                rate = its / max(math.log10(r0 / max(r, 1e-300)), 1e-3)
                if self._per_decade is not None and rate > REBUILD_SLOWDOWN * self._per_decade:
                    self._amg = None  # worked, but slowly: rebuild before the next solve
                return x
            if not np.all(np.isfinite(x)):
                x = np.zeros_like(b)
        self._setup(A)
        x, its, r0, r = self._krylov(A, b, x, tol_abs, self.options.max_iterations)
        self.krylov_iterations += its
        if not (r <= tol_abs and np.all(np.isfinite(x))):
            kind = "CG" if self._amg[1] else "GMRES"
            self._amg = None
            raise LinearSolverError(
                f"the iterative linear solver ({kind} with smoothed-aggregation AMG) did not converge: "
                f"relative residual {r / bnorm:.2e} after {its} iterations, needed {eta:.2e} "
                f"(max_iterations = {self.options.max_iterations}); raise linear_solver.max_iterations "
                'or use the direct solver (method = "direct")'
            )
        if its >= 5:  # the rate of very short solves says little about the preconditioner
            self._per_decade = its / max(math.log10(r0 / max(r, 1e-300)), 1e-3)
        return x


def _dot(a, b) -> float:
    # not ndarray.dot: OpenBLAS threads a dot product of this length, and on a machine whose cores are
    # shared its worker threads (which spin after each call) slowed every CG iteration down by a factor
    # of about 2.5 (20,000 3D DOFs: 2.3 s per time step instead of 0.85 s); einsum's own loop has no
    # threads and is faster than a BLAS call even alone
    return float(np.einsum("i,i->", a, b))


def vector_norm(a) -> float:
    """2-norm without BLAS (see _dot); used for Newton's residual norms too."""
    return math.sqrt(_dot(a, a))


def _pcg(A, b, x, M, tol_abs, maxiter):
    """Preconditioned conjugate gradients from x until ‖b - A x‖ <= tol_abs (recursive residual) or
    maxiter iterations; returns (x, iterations)."""
    x = x.copy()
    r = b - A @ x
    rr = _dot(r, r)
    if math.sqrt(rr) <= tol_abs:
        return x, 0
    z = M(r)
    p = z.copy()
    rz = _dot(r, z)
    for k in range(1, maxiter + 1):
        q = A @ p
        pq = _dot(p, q)
        if not pq > 0.0:  # breakdown: the matrix (or preconditioner) is not positive definite
            return x, k
        alpha = rz / pq
        x += alpha * p
        r -= alpha * q
        if vector_norm(r) <= tol_abs:
            return x, k
        z = M(r)
        rz_new = _dot(r, z)
        p *= rz_new / rz
        p += z
        rz = rz_new
    return x, maxiter


def _v_cycle(ml):
    """One V-cycle of the hierarchy from a zero initial guess: the same cycle as pyamg's
    ``aspreconditioner``, without the two residual evaluations and norms on the finest level that its
    ``solve(maxiter=1)`` adds to each application (measured: about a third of the time per CG iteration)."""
    levels, coarse = ml.levels, ml.coarse_solver

    def cycle(b, lvl=0):
        L = levels[lvl]
        x = np.zeros_like(b)
        L.presmoother(L.A, x, b)
        rc = L.R @ (b - L.A @ x)
        xc = coarse(levels[-1].A, rc) if lvl == len(levels) - 2 else cycle(rc, lvl + 1)
        x += L.P @ xc
        L.postsmoother(L.A, x, b)
        return x

    if len(levels) == 1:
        return lambda b: coarse(levels[0].A, b)
    return cycle
