"""Quasi-static implicit time stepping with Newton, line search and creep-controlled adaptive steps.

Each step solves R(u) = f_int(u; history, Δt) - f_ext(t) - f_wall(u) = 0 on the free DOFs with the
consistent tangent of the law (and of the wall).  Displacement conditions are imposed by setting the
constrained DOFs to their values at the end of the step before the first iteration, so the Newton
increments of those DOFs are zero and only the free-free block of the tangent is needed.

Step control: the step is accepted when Newton converges (‖R_free‖ <= tol · ‖f_int‖ or ‖f_ext‖); its
length then adapts to keep the largest equivalent creep-strain increment near ``creep_increment``
(steps that exceed it by more than ``reject_factor`` are redone shorter).  When Newton fails the step
is cut by ``cut_factor`` and retried, with a message saying where and why, until ``dt_min``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from . import tensor
from .discretisation import FreeSystem
from .laws import creep_strain, equivalent_creep_strain, init_history
from .linsolve import LinearSolver, LinearSolverError, vector_norm

FORCE_FLOOR = 1e-6  # of the largest force seen: the residual scale once every force has relaxed away


class ConvergenceError(RuntimeError):
    """Newton did not converge even with the smallest allowed time step, or the iterative linear
    solver did not converge."""


class _NewtonFailure(Exception):
    pass


# the shortest duration a creep run may have (0 is the elastic response alone): below a microsecond the
# step sizes reach the floating-point floor and the result means nothing
MIN_DURATION = 1e-6


def duration_problem(duration) -> str | None:
    """What is wrong with a duration (None: fine): a finite time of 0, or of at least MIN_DURATION, in s."""
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration >= 0):
        return "a time >= 0 in s"
    if 0 < duration < MIN_DURATION:
        return f"0 (the elastic response) or a time >= {MIN_DURATION:g} s"
    return None


@dataclass(frozen=True)
class Controls:
    duration: float
    dt_initial: float | None = None
    dt_min: float | None = None
    dt_max: float | None = None
    creep_increment: float = 2e-4  # target largest equivalent creep strain increment per step
    growth: float = 1.5  # largest ratio of consecutive steps
    reject_factor: float = 2.0
    cut_factor: float = 0.25
    tolerance: float = 1e-8  # relative residual
    max_iterations: int = 20
    max_steps: int = 100000
    fixed_steps: bool = False  # keep dt = dt_initial (benchmarks, convergence studies)

    def __post_init__(self):
        bad = duration_problem(self.duration)
        if bad:
            raise ValueError(f"duration {self.duration!r}: expected {bad}")
        for name in ("dt_initial", "dt_min", "dt_max"):
            v = getattr(self, name)
            if v is not None and not (v > 0 and np.isfinite(v)):
                raise ValueError(f"{name} {v!r}: expected a time step > 0 in s")
        if not self.creep_increment > 0:
            raise ValueError(f"creep_increment {self.creep_increment!r}: expected a strain > 0")

    def resolved(self):
        dt0 = self.dt_initial or max(self.duration, 1e-300) * 1e-4
        dt_max = self.dt_max or max(self.duration, 1e-300) / 10.0
        dt_min = self.dt_min or dt0 * 1e-6
        return dt0, dt_min, dt_max


@dataclass
class State:
    t: float
    step: int
    u: np.ndarray
    history: dict
    wall_slip: list
    strain: np.ndarray
    stress: np.ndarray
    creep_increment: np.ndarray
    strain_rate: np.ndarray
    dt: float = 0.0
    iterations: int = 0
    wall_traction: list = field(default_factory=list)


class Problem:
    """A discretised body with a law, loads and optional walls; owns the linear solver.

    ``linear_solver``: "auto" (default: direct for small systems, AMG-preconditioned Krylov above a
    number of free DOFs), "direct", "iterative", or a :class:`macro.linsolve.LinearSolverOptions`.
    ``temperature``: a :class:`macro.thermal.PointTemperature` (from :func:`macro.thermal.point_temperature`);
    the law then runs in reduced time, each point's step a_T Δt, and the strength reads the reduced rate."""

    def __init__(self, disc, law, loads, walls=(), strength=None, linear_solver=None, temperature=None):
        self.disc, self.law, self.loads = disc, law, loads
        self.temperature = temperature
        self.walls = list(walls)
        self.strength = strength
        self.system = FreeSystem(disc, loads.constrained)
        self.wall_maps = [self.system.scatter_pairs(w.dofs) for w in self.walls]
        self.free = self.system.free
        # largest force norm of any converged step: residuals are measured against at least
        # FORCE_FLOOR of it, so a body that relaxes to zero stress (Norton n < 1 does, in finite time)
        # under held displacements and no load still converges instead of chasing round-off
        self.force_scale = 0.0
        # the wall's friction makes the tangent non-symmetric; the laws' tangents are symmetric.  The
        # rigid-body modes are passed uncomputed: only an AMG set-up needs them, a direct solve never
        self.solver = LinearSolver(
            symmetric=not self.walls,
            options=linear_solver,
            dim=disc.dim,
            near_nullspace=disc.rigid_body_modes,
            free=self.free,
            blocksize=disc.node_blocksize(),
        )

    def initial_state(self) -> State:
        pts = self.disc.point_shape
        z = tensor.zeros(pts)
        return State(
            0.0,
            0,
            np.zeros(self.disc.ndofs),
            init_history(self.law, pts),
            [w.init_history() for w in self.walls],
            z,
            z.copy(),
            np.zeros(pts),
            np.zeros(pts),
        )

    # -- one evaluation of the residual at a trial displacement ----------------------------------
    def evaluate(self, u, state: State, dt: float, f_ext: np.ndarray):
        eps = self.disc.strain(u)
        upd = self.law.update(eps, state.history, self.reduced_step(dt))
        f = self.disc.internal_force(upd.stress)
        ref = vector_norm(f)
        walls = []
        for wall, slip in zip(self.walls, state.wall_slip):
            traction, D, new_slip = wall.update(u, slip)
            fw = wall.force(traction)
            f -= fw
            walls.append((traction, D, new_slip))
        r = f_ext - f
        ref = max(ref, vector_norm(f_ext), FORCE_FLOOR * self.force_scale)
        return eps, upd, walls, r, ref

    def reduced_step(self, dt: float):
        """The law's time step: dt itself without a temperature (the arithmetic of old), else a_T dt
        (a number for a uniform temperature, one per quadrature point for a field)."""
        if self.temperature is None or dt == 0.0:
            return dt
        return dt * self.temperature.shift

    def matrix(self, upd, walls):
        extra = [(m, w.element_matrices(D)) for m, w, (_, D, _) in zip(self.wall_maps, self.walls, walls)]
        return self.system.assemble(upd.tangent, extra)

    # -- Newton for one step --------------------------------------------------------------------
    def solve_step(
        self, state: State, t_new: float, dt: float, controls: Controls, predictor: np.ndarray | None = None
    ) -> State:
        u = state.u.copy() if predictor is None else predictor.copy()
        dofs, vals = self.loads.prescribed(t_new)
        u[dofs] = vals
        f_ext = self.loads.external_force(t_new)
        eps, upd, walls, r, ref = self.evaluate(u, state, dt, f_ext)
        free = self.free
        rnorm = vector_norm(r[free])
        for it in range(controls.max_iterations + 1):
            if not np.isfinite(rnorm):
                raise _NewtonFailure(f"the residual is not finite at iteration {it}")
            if rnorm <= controls.tolerance * ref or rnorm == 0.0:
                break
            if it == controls.max_iterations:
                raise _NewtonFailure(f"residual {rnorm / ref:.2e} (relative) after {it} iterations")
            K = self.matrix(upd, walls)
            try:
                # inexact Newton: the linear residual need only be a tenth of what Newton accepts
                du_free = self.solver.solve(K, r[free], target=0.1 * controls.tolerance * ref)
            except LinearSolverError as exc:
                # a preconditioner that does not converge is not helped by a shorter step: stop here
                raise ConvergenceError(
                    f"at t = {t_new:.6g} s (dt = {dt:.3g} s), Newton iteration {it}: {exc}"
                ) from None
            except (RuntimeError, np.linalg.LinAlgError) as exc:
                raise _NewtonFailure(f"linear solve failed: {exc}") from None
            # backtracking line search on the residual norm
            alpha, best = 1.0, None
            for _ in range(8):
                u_try = u.copy()
                u_try[free] += alpha * du_free
                trial = self.evaluate(u_try, state, dt, f_ext)
                tn = vector_norm(trial[3][free])
                if best is None or tn < best[0]:
                    best = (tn, u_try, trial)
                if np.isfinite(tn) and tn <= (1.0 - 1e-4 * alpha) * rnorm:
                    break
                alpha *= 0.5
            rnorm, u, (eps, upd, walls, r, ref) = best
        rate = tensor.equivalent_strain(eps - state.strain) / dt if dt > 0 else np.full(self.disc.point_shape, np.nan)
        self.force_scale = max(self.force_scale, ref)
        return State(
            t_new,
            state.step + 1,
            u,
            upd.history,
            [w[2] for w in walls],
            eps,
            upd.stress,
            upd.creep_increment,
            rate,
            dt,
            it,
            [w[0] for w in walls],
        )

    # -- derived quadrature fields ---------------------------------------------------------------
    def fields(self, state: State) -> dict:
        pts = self.disc.point_shape
        s = state.stress
        out = {
            "stress": s,
            "von_mises": tensor.von_mises(s),
            "mean_stress": tensor.mean_stress(s),
            "creep_strain": creep_strain(state.history, pts),
            "eq_creep_strain": equivalent_creep_strain(state.history, pts),
        }
        if self.strength is not None:
            rate = np.where(np.isfinite(state.strain_rate), state.strain_rate, self.strength.rate_0)
            # the strength law is a power of the rate; a point at rest would have zero strength, so
            # rates are floored at 1e-6 rate_0 (documented in macro/README.md)
            if self.temperature is not None:
                rate = rate / self.temperature.shift  # σ_f = σ_0 (rate/(a_T rate_0))^k
            rate = np.maximum(rate, 1e-6 * self.strength.rate_0)
            out["utilisation"] = out["von_mises"] / self.strength.strength(rate)
        if self.temperature is not None:
            out["temperature"] = np.broadcast_to(self.temperature.kelvin, pts).astype(float)
        return out


@dataclass
class Output:
    """An operation run after steps: ``every`` n-th step, at each time in ``times``, and at the end."""

    action: Callable
    every: int = 1
    times: tuple = ()


class TimeStepping:
    """Runs the time stepping of a problem and calls its outputs (in order) when triggered (micro's
    particle system is micro.simulation.Simulation; this one steps an FE problem in time)."""

    def __init__(
        self, problem: Problem, controls: Controls, outputs=(), log: Callable | None = None, progress: bool = False
    ):
        """progress: a bar in per cent of the duration with an ETA on a terminal (tqdm); without a terminal
        (a log, a pipe) a line through ``log`` at every tenth of the duration. The steps grow as the creep
        slows down, so the ETA errs long."""
        self.problem, self.controls, self.outputs = problem, controls, list(outputs)
        self.log = log or (lambda msg: None)
        self.progress = progress
        self.steps_rejected = 0
        self.newton_failures = 0

    def _stops(self):
        c = self.controls
        pts = list(self.problem.loads.breakpoints()) + [t for o in self.outputs for t in o.times]
        return np.unique([p for p in pts if 0 < p < c.duration] + [c.duration])

    def run(self) -> State:
        self._reported = 0  # tenths of the duration reported without a terminal
        bar = None
        if self.progress and self.controls.duration > 0:
            from tqdm import tqdm

            bar = tqdm(
                total=100.0,
                unit="%",
                dynamic_ncols=True,
                mininterval=0.5,
                disable=None,
                bar_format="{l_bar}{bar}| {n:.1f}/100 % of the duration [{elapsed}<{remaining}]",
            )
        try:
            return self._run(bar)
        finally:
            if bar is not None:
                bar.close()

    def _run(self, bar) -> State:
        p, c = self.problem, self.controls
        dt0, dt_min, dt_max = c.resolved()
        state = p.initial_state()
        try:
            state = replace(p.solve_step(state, 0.0, 0.0, c), step=0)
        except _NewtonFailure as exc:
            raise ConvergenceError(
                f"Newton did not converge for the instantaneous load at t = 0: {exc}. "
                "Check the loads and the displacement conditions"
            ) from None
        self._emit(state, final=c.duration == 0)
        stops = self._stops()
        dt = dt0
        previous_du = None
        while state.t < c.duration * (1 - 1e-12) and c.duration > 0:
            if state.step >= c.max_steps:
                raise ConvergenceError(
                    f"reached max_steps = {c.max_steps} at t = {state.t:.4g} s of "
                    f"{c.duration:.4g} s; raise max_steps or creep_increment"
                )
            nxt = stops[stops > state.t * (1 + 1e-12) + 1e-300][0]
            step_dt = min(dt, dt_max, nxt - state.t)
            if nxt - state.t - step_dt < 1e-3 * step_dt:  # do not leave a sliver before a stop
                step_dt = nxt - state.t
            t_new = nxt if step_dt == nxt - state.t else state.t + step_dt
            predictor = None
            if previous_du is not None and not self._loads_change(state.t, t_new):
                predictor = state.u + previous_du * (step_dt / state.dt)
            try:
                new = p.solve_step(state, t_new, step_dt, c, predictor)
            except _NewtonFailure as exc:
                self.newton_failures += 1
                smaller = step_dt * c.cut_factor
                if smaller < dt_min or c.fixed_steps:
                    raise ConvergenceError(
                        f"Newton did not converge at t = {t_new:.6g} s with "
                        f"dt = {step_dt:.3g} s ({exc}); dt_min = {dt_min:.3g} s "
                        "reached"
                    ) from None
                self.log(
                    f"Newton did not converge at t = {t_new:.6g} s, dt = {step_dt:.3g} s ({exc}); "
                    f"retrying with dt = {smaller:.3g} s"
                )
                dt = smaller
                p.solver.reset()
                continue
            dp = float(new.creep_increment.max(initial=0.0))
            if not c.fixed_steps and dp > c.reject_factor * c.creep_increment and step_dt * 0.2 >= dt_min:
                self.steps_rejected += 1
                dt = step_dt * max(0.2, 0.8 * c.creep_increment / dp)
                continue
            previous_du = new.u - state.u if not self._loads_change(state.t, t_new) else None
            state = new
            if not c.fixed_steps:
                factor = c.growth if dp == 0 else min(c.growth, max(0.5, 0.9 * c.creep_increment / dp))
                proposal = step_dt * factor
                truncated = step_dt < dt * (1 - 1e-9)  # shortened to land on a stop
                dt = min(dt_max, (proposal if proposal < step_dt else dt) if truncated else proposal)
            final = state.t >= c.duration * (1 - 1e-12)
            self._emit(state, final=final)
            if bar is not None:
                bar.update(min(100.0, 100.0 * state.t / c.duration) - bar.n)
                if bar.disable and self.progress:  # no terminal (a log, a pipe): a line every tenth
                    tenth = int(10 * state.t / c.duration + 1e-9)
                    if tenth > self._reported:
                        self._reported = tenth
                        self.log(f"t = {state.t:.4g} s of {c.duration:.4g} s ({10 * tenth} %), {state.step} steps")
        return state

    def _loads_change(self, t0, t1) -> bool:
        loads = self.problem.loads
        if not np.allclose(loads.external_force(t0), loads.external_force(t1), rtol=1e-14, atol=0):
            return True
        return not np.allclose(loads.prescribed(t0)[1], loads.prescribed(t1)[1], rtol=1e-14, atol=0)

    def _emit(self, state: State, final: bool):
        for out in self.outputs:
            hit = (
                final
                or state.step == 0
                or (out.every and state.step % out.every == 0)
                or any(abs(state.t - t) <= 1e-9 * max(1.0, abs(t)) for t in out.times)
            )
            if hit:
                out.action(self.problem, state)
