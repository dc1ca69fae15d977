"""Silo of frozen humid bulk material: self-weight, Coulomb wall friction, creep settlement.

Axisymmetric cylinder 0 <= r <= R, 0 <= z <= H filled at t = 0 (gravity applied at once): u_r = 0 on
the axis, the floor fixed (rough), the wall r = R a rigid Coulomb interface with friction μ
(:mod:`macro.wall`), free top surface.  While the material creeps, wall pressure and settlement evolve.

Janssen's theory assumes the friction fully mobilised and a constant lateral ratio K = σ_h/σ_v; the
elastic FEM at t = 0 has neither exactly (K varies with depth and near the floor the wall sticks), so
the comparison in the tests is of the profile's trend: the wall pressure follows the Janssen curve for
the FEM's own mean lateral ratio within the stated tolerance in the upper part of the silo, and
saturates with depth instead of growing hydrostatically (see macro/README.md for the figures).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from icebond.common.atomic import write_json

from . import closed_forms, meshes
from .discretisation import Discretisation
from .laws import law_from_card
from .loads import Dirichlet, Gravity, LoadSet
from .output import VTKSeries, plot_curves, write_csv
from .solver import Controls, Output, Problem, TimeStepping
from .validity import ValidityMonitor, guard
from .wall import CoulombWall, WallInterface


@dataclass(frozen=True)
class SiloModel:
    radius: float
    height: float
    density: float
    wall_friction: float
    duration: float
    gravity: float = 9.81
    order: int = 2
    radial_elements: int = 8
    vertical_elements: int = 32
    creep_increment: float = 5e-4
    dt_initial: float | None = None
    penalty: float = 100.0
    snapshots: int = 6
    vtk: bool = True

    def __post_init__(self):
        for name in ("radius", "height", "density", "gravity"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0 and math.isfinite(v)):
                raise ValueError(f"silo {name} = {v!r}: expected a number > 0 (SI units)")
        if not 0 <= self.wall_friction <= MAX_WALL_FRICTION:
            hint = (
                " (a friction coefficient, tan of the angle, not the angle in degrees)"
                if self.wall_friction > 1
                else ""
            )
            raise ValueError(
                f"silo wall_friction = {self.wall_friction!r}: expected a coefficient in "
                f"[0, {MAX_WALL_FRICTION:g}]{hint}"
            )
        from .solver import duration_problem

        bad = duration_problem(self.duration)
        if bad:
            raise ValueError(f"silo duration = {self.duration!r}: expected {bad}")
        for name, low in (("radial_elements", 1), ("vertical_elements", 1), ("snapshots", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"silo {name} = {v!r}: expected an integer >= {low}")
        if self.order not in (1, 2):
            raise ValueError(f"silo order = {self.order!r}: expected 1 or 2")


MAX_WALL_FRICTION = 2.0  # mu = tan(63 deg): rougher than any wall a bulk solid slides on


@dataclass
class SiloResult:
    time: np.ndarray
    settlement: np.ndarray  # downward displacement of the top surface on the axis, m
    wall_depth: np.ndarray  # depth below the top of the wall points, m
    wall_pressure: dict  # time -> wall pressure (Pa) at wall_depth
    wall_shear: dict
    lateral_ratio: float  # mean σ_rr/σ_zz near the wall at t = 0 (upper half)
    steps: int
    validity: dict | None = None  # macro/validity.py ValidityReport.as_dict()


def build(card, model: SiloModel, linear_solver=None):
    mesh = meshes.rectangle(0.0, model.radius, 0.0, model.height, model.radial_elements, model.vertical_elements)
    disc = Discretisation(mesh, "axisymmetric", model.order)
    loads = LoadSet(
        disc,
        [Dirichlet("left", ("r",)), Dirichlet("bottom", ("r", "z"))],
        [Gravity(model.density, (0.0, -model.gravity))],
    )
    wall = WallInterface(
        disc, CoulombWall("right", model.wall_friction, penalty=model.penalty), card.elastic.youngs_modulus
    )
    return Problem(disc, law_from_card(card), loads, walls=[wall], strength=card.strength, linear_solver=linear_solver)


def _wall_profile(problem, state, height):
    wall = problem.walls[0]
    z = wall.x[1].ravel()
    order = np.argsort(-z)
    p = wall.normal_pressure(state.wall_traction[0]).ravel()[order]
    s = wall.shear_traction(state.wall_traction[0]).ravel()[order]
    return height - z[order], p, s


def lateral_ratio(problem, state, model) -> float:
    """Mean σ_rr/σ_zz in the outer element column over the upper half (where Janssen is checked)."""
    x = problem.disc.x
    sel = (
        (x[0] > model.radius * (1 - 1.0 / model.radial_elements))
        & (x[1] > 0.5 * model.height)
        & (x[1] < model.height * (1 - 2.0 / model.vertical_elements))
    )
    return float(np.mean(state.stress[0][sel] / state.stress[1][sel]))


def run_silo(
    card, model: SiloModel, out=None, log=None, allow_extrapolation: bool = False, progress: bool = False
) -> SiloResult:
    """Run the silo; outside the card's [validity] (duration) it stops before starting unless
    allow_extrapolation; stresses and strains beyond the range during the run are reported."""
    problem = build(card, model)  # bad inputs first, then the validity
    validity = guard(card, model.duration, None, allow_extrapolation, log)
    dofs = problem.disc.basis.get_dofs(problem.disc.mesh.boundaries["top"]).all("u^2")
    top_axis = dofs[np.argmin(problem.disc.basis.doflocs[0, dofs])]
    series, snaps = [], {}
    times = (
        tuple(np.geomspace(model.duration * 1e-3, model.duration, model.snapshots - 1))
        if model.duration > 0 and model.snapshots > 1
        else ()
    )

    def record(prob, state):
        series.append((state.t, -float(state.u[top_axis])))
        if (
            state.step == 0
            or any(abs(state.t - t) <= 1e-9 * t for t in times)
            or state.t >= model.duration * (1 - 1e-12)
        ):
            snaps[state.t] = _wall_profile(prob, state, model.height)
        if state.step == 0:
            snaps["K"] = lateral_ratio(prob, state, model)

    outputs = [Output(record, every=1, times=times), Output(ValidityMonitor(validity, log))]
    if out is not None and model.vtk:
        outputs.append(Output(VTKSeries(out, meta=card.to_dict(), validity=validity), every=0, times=times))
    controls = Controls(model.duration, dt_initial=model.dt_initial, creep_increment=model.creep_increment)
    state = TimeStepping(problem, controls, outputs, log=log, progress=progress).run()
    K = snaps.pop("K")
    t, settle = map(np.array, zip(*series))
    depth = next(iter(snaps.values()))[0]
    pressure = {k: v[1] for k, v in snaps.items()}
    shear = {k: v[2] for k, v in snaps.items()}
    res = SiloResult(t, settle, depth, pressure, shear, K, state.step, validity.as_dict())
    if out is not None:
        _write(out, card, model, res)
    return res


def _write(out, card, model, res: SiloResult):
    out = Path(out)
    gamma = model.density * model.gravity
    jan = closed_forms.janssen_wall_pressure(
        res.wall_depth, gamma, 2 * model.radius, model.wall_friction, res.lateral_ratio
    )
    times = sorted(res.wall_pressure)
    header = ["depth_m"] + [f"p_wall_Pa_t{t:.6g}" for t in times] + ["janssen_Pa"]
    write_csv(out / "wall_pressure.csv", header, zip(res.wall_depth, *(res.wall_pressure[t] for t in times), jan))
    write_csv(out / "settlement.csv", ["time_s", "settlement_m"], zip(res.time, res.settlement))
    write_json(out / "validity.json", res.validity)
    write_json(
        out / "silo.json",
        {
            "model": asdict(model),
            "lateral_ratio_t0": res.lateral_ratio,
            "validity": res.validity,
            "card": card.to_dict(),
        },
    )
    curves = [(res.wall_pressure[t] / 1e3, res.wall_depth, f"FEM t = {t / 86400:.3g} d", "-") for t in times]
    curves.append((jan / 1e3, res.wall_depth, f"Janssen (K = {res.lateral_ratio:.3f})", "k--"))
    plot_curves(out / "wall_pressure.png", curves, "wall pressure (kPa)", "depth (m)", "Silo wall pressure")
    plot_curves(
        out / "settlement.png",
        [(res.time / 86400, res.settlement * 1e3, "", "-")],
        "time (days)",
        "settlement of the top (mm)",
        "Silo: creep settlement",
    )
