"""Frozen shaft wall (artificial ground freezing): a frozen cylinder a <= r <= b under external earth
pressure p, inner face free during the unsupported period.

Plane strain on a quarter annulus (symmetry on both axes), or — with ``axisymmetric_height`` — an
axisymmetric ring of that height with u_z = 0 on its top and bottom (the same plane-strain state in the
axisymmetric formulation; a cross-check, and the starting point for depth-dependent models in
``icebond macro run``).  The load is applied at t = 0 and held; creep follows with adaptive steps.

Outputs in the directory ``out``: ``convergence.csv`` (time_s, convergence_m: inward radial
displacement of the inner wall), ``profile.csv`` (r_m, sigma_r_Pa, sigma_theta_Pa, sigma_z_Pa,
eq_creep_strain along a radius at the final time, compression negative), ``fields.pvd`` + ``.vtu``,
``convergence.png``, ``profile.png`` and ``design.json`` (classic thickness formulas next to the FEM).

Temperature (the card needs [temperature]): ``temperature`` K uniform, or ``temperature_inner`` and
``temperature_outer`` on the two faces with steady radial conduction through the wall in between
(T = T_a + (T_b - T_a) ln(r/a)/ln(b/a), solved on the model's mesh by :mod:`macro.thermal`).  Then
``temperature.csv`` (r_m, temperature_K along the profile's radius) is written too, the VTK files carry
``temperature``, and ``design.json`` a ``temperature`` entry.  The design formulas assume a uniform
wall: they are evaluated with the card at the largest shift factor in the wall (its warmest part,
which creeps fastest and is weakest for Q > 0), the conservative reading.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from icebond.common.atomic import write_json
from icebond.common.constants import MELTING_POINT

from . import closed_forms, design, meshes, temperature, thermal
from .discretisation import Discretisation
from .laws import card_law, law_from_card
from .loads import Dirichlet, LoadSet, Pressure
from .output import Projector, VTKSeries, plot_curves, write_csv
from .solver import Controls, Output, Problem, TimeStepping
from .validity import ValidityMonitor, guard


@dataclass(frozen=True)
class ShaftModel:
    inner_radius: float
    outer_radius: float
    pressure: float
    duration: float
    axisymmetric_height: float | None = None
    order: int = 2
    radial_elements: int = 16
    angular_elements: int = 16
    grading: float = 3.0  # outer/inner radial element size
    creep_increment: float = 2e-4
    dt_initial: float | None = None
    allowable_convergence: float | None = None  # m; default 1 % of the inner radius
    design_rate: float | None = None  # 1/s for the strength; default: card rate_0
    vtk_frames: int = 8
    temperature: float | None = None  # K, uniform
    temperature_inner: float | None = None  # K at r = a, with temperature_outer: conduction
    temperature_outer: float | None = None  # K at r = b

    def __post_init__(self):
        checks = [
            ("inner_radius", self.inner_radius > 0),
            ("outer_radius", self.outer_radius > self.inner_radius),
            ("pressure", self.pressure >= 0),
            ("duration", self.duration >= 0),
        ]
        for name, ok in checks:
            if not ok or not math.isfinite(getattr(self, name)):
                expected = {
                    "inner_radius": "a radius > 0 in m",
                    "outer_radius": f"a radius > inner_radius = {self.inner_radius!r} m",
                    "pressure": "a pressure >= 0 in Pa",
                    "duration": "a time >= 0 in s",
                }[name]
                raise ValueError(f"shaft {name} = {getattr(self, name)!r}: expected {expected}")
        from .solver import duration_problem

        bad = duration_problem(self.duration)
        if bad:
            raise ValueError(f"shaft duration = {self.duration!r}: expected {bad}")
        for name, low in (("radial_elements", 1), ("angular_elements", 2), ("vtk_frames", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"shaft {name} = {v!r}: expected an integer >= {low}")
        if self.order not in (1, 2):
            raise ValueError(f"shaft order = {self.order!r}: expected 1 or 2")
        for name, what in (
            ("allowable_convergence", "a convergence > 0 in m"),
            ("design_rate", "a strain rate > 0 in 1/s"),
            ("creep_increment", "a strain > 0"),
            ("dt_initial", "a time step > 0 in s"),
        ):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and v > 0 and math.isfinite(v)):
                raise ValueError(f"shaft {name} = {v!r}: expected {what}")
        if self.axisymmetric_height is None and (self.angular_elements < 2 or self.angular_elements % 2):
            # the stress profile is probed along 45 degrees, which must be a line of element edges
            raise ValueError(f"shaft angular_elements = {self.angular_elements!r}: expected an even number >= 2")
        if self.axisymmetric_height is not None and not self.axisymmetric_height > 0:
            raise ValueError(f"shaft axisymmetric_height = {self.axisymmetric_height!r}: expected a height > 0 in m")
        if self.order not in (1, 2):
            raise ValueError(f"shaft order = {self.order!r}: expected 1 or 2")
        faces = (self.temperature_inner, self.temperature_outer)
        if (faces[0] is None) != (faces[1] is None):
            given = "temperature_inner" if faces[0] is not None else "temperature_outer"
            other = "temperature_outer" if faces[0] is not None else "temperature_inner"
            raise ValueError(
                f"shaft {given} = {faces[0] if faces[0] is not None else faces[1]!r}: expected "
                f"{other} as well (the conduction profile needs both faces)"
            )
        if self.temperature is not None and faces[0] is not None:
            raise ValueError(
                f"shaft temperature = {self.temperature!r}: expected either a uniform "
                "temperature or temperature_inner/temperature_outer, not both"
            )
        for name in ("temperature", "temperature_inner", "temperature_outer"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ValueError(f"shaft {name} = {v!r}: expected an absolute temperature > 0 in K")
            if v is not None and v > MELTING_POINT:
                raise ValueError(
                    f"shaft {name} = {v!r}: expected a frozen wall's temperature, <= {MELTING_POINT} K "
                    "(0 C): above it the ground has thawed and the card does not apply"
                )

    @property
    def temperature_span(self) -> tuple[float, float] | None:
        """Lowest and highest temperature of the wall (K), None without a temperature."""
        given = [v for v in (self.temperature, self.temperature_inner, self.temperature_outer) if v is not None]
        return (min(given), max(given)) if given else None


@dataclass
class ShaftResult:
    time: np.ndarray
    convergence: np.ndarray
    profile: dict
    design: dict
    steps: int
    out: Path | None
    validity: dict | None = None  # macro/validity.py ValidityReport.as_dict()
    temperature: dict | None = None  # r_m, temperature_K along the profile radius (with a temperature)


def build(card, model: ShaftModel):
    a, b = model.inner_radius, model.outer_radius
    if model.axisymmetric_height is None:
        mesh = meshes.quarter_annulus(a, b, model.radial_elements, model.angular_elements, model.grading)
        disc = Discretisation(mesh, "plane-strain", model.order)
        bcs = [Dirichlet("x_axis", ("y",)), Dirichlet("y_axis", ("x",))]
        inner = "inner"
        outer = "outer"
    else:
        h = model.axisymmetric_height
        nz = max(1, int(round(model.radial_elements * h / (b - a) / 2)))
        mesh = meshes.rectangle(a, b, 0.0, h, model.radial_elements, nz, grading_x=model.grading)
        disc = Discretisation(mesh, "axisymmetric", model.order)
        bcs = [Dirichlet("bottom", ("z",)), Dirichlet("top", ("z",))]
        inner, outer = "left", "right"
    loads = LoadSet(disc, bcs, [Pressure(outer, model.pressure)])
    field = None
    if model.temperature is not None:
        field = model.temperature
    elif model.temperature_inner is not None:
        field = thermal.SteadyConduction({inner: model.temperature_inner, outer: model.temperature_outer})
    temp = thermal.point_temperature(card, disc, field)
    problem = Problem(disc, law_from_card(card), loads, strength=card.strength, temperature=temp)
    return problem, inner


def temperature_profile(problem, model: ShaftModel, r) -> np.ndarray:
    """The temperature (K) at radii r along the profile's radius (the field itself, not a projection)."""
    if problem.disc.formulation == "axisymmetric":
        pts = np.vstack([r, np.full_like(r, 0.5 * model.axisymmetric_height)])
    else:
        pts = np.vstack([r * np.cos(np.pi / 4), r * np.sin(np.pi / 4)])
    return problem.temperature.at(pts)


def inner_wall_convergence(problem, inner: str):
    """Function u -> mean inward radial displacement of the inner-wall DOFs."""
    basis = problem.disc.basis
    facets = problem.disc.mesh.boundaries[inner]
    dofs = basis.get_dofs(facets)
    ux, uy = dofs.all("u^1"), dofs.all("u^2")
    x = basis.doflocs[:, ux]
    r = np.sqrt(x[0] ** 2 + x[1] ** 2)
    if problem.disc.formulation == "axisymmetric":
        return lambda u: -float(np.mean(u[ux]))
    return lambda u: -float(np.mean((u[ux] * x[0] + u[uy] * x[1]) / r))


def radial_profile(problem, state, model: ShaftModel, npts: int = 41) -> dict:
    a, b = model.inner_radius, model.outer_radius
    r = np.linspace(a, b, npts)
    r[0], r[-1] = a * (1 + 1e-9), b * (1 - 1e-9)
    proj = Projector(problem.disc)
    fields = problem.fields(state)
    s = proj(fields["stress"])
    p = proj(fields["eq_creep_strain"])
    if problem.disc.formulation == "axisymmetric":
        pts = np.vstack([r, np.full_like(r, 0.5 * model.axisymmetric_height)])
        sv, pv = proj.probe(s, pts), proj.probe(p, pts)
        return {"r_m": r, "sigma_r_Pa": sv[0], "sigma_theta_Pa": sv[2], "sigma_z_Pa": sv[1], "eq_creep_strain": pv}
    th = np.pi / 4
    pts = np.vstack([r * np.cos(th), r * np.sin(th)])
    sv, pv = proj.probe(s, pts), proj.probe(p, pts)
    c, sn = np.cos(th), np.sin(th)
    sxy = sv[5] / np.sqrt(2)
    sr = c * c * sv[0] + sn * sn * sv[1] + 2 * c * sn * sxy
    st = sn * sn * sv[0] + c * c * sv[1] - 2 * c * sn * sxy
    return {"r_m": r, "sigma_r_Pa": sr, "sigma_theta_Pa": st, "sigma_z_Pa": sv[2], "eq_creep_strain": pv}


def design_check(card, model: ShaftModel, fem_convergence: float) -> dict:
    a, b, p, t = model.inner_radius, model.outer_radius, model.pressure, model.duration
    E, nu = card.elastic.youngs_modulus, card.elastic.poisson
    law = card_law(card.law)
    own = law.norton(card) if law.norton is not None else None  # the card's own dashpot: exact
    A, n, alpha = own if own is not None else (0.0, 1.0, 0.0)
    u_allow = model.allowable_convergence or 0.01 * a
    out = {
        "inner_radius_m": a,
        "outer_radius_m": b,
        "thickness_m": b - a,
        "pressure_Pa": p,
        "duration_s": t,
        "allowable_convergence_m": u_allow,
        "fem_convergence_m": fem_convergence,
    }
    if own is None and law.creeps and p > 0 and t > 0:
        # no closed form for this law (norton-branches, a plug-in): Vyalov's procedure, an equivalent
        # power-hardening law fitted to the card's own creep curves
        eq = design.equivalent_hardening_law(card, p, t)
        A, n, alpha = eq["A"], eq["n"], eq["hardening"]
        out["equivalent_creep_law"] = eq
    out["estimate_convergence_m"] = design.convergence_estimate(a, b, p, E, nu, A, n, t, alpha)
    out["deformation_criterion_thickness_m"] = design.deformation_criterion_thickness(
        a, p, E, nu, A, n, t, u_allow, alpha
    )
    if card.strength is not None:
        rate = model.design_rate or card.strength.rate_0
        sigma = float(card.strength.strength(rate))
        out.update(
            {
                "design_rate_per_s": rate,
                "design_strength_Pa": sigma,
                "lame_clapeyron_thickness_m": design.lame_clapeyron_thickness(a, p, sigma),
                "domke_thickness_m": design.domke_thickness(a, p, sigma),
            }
        )
    if own is not None and alpha == 0.0:
        out["steady_convergence_rate_m_per_s"] = closed_forms.norton_tube_convergence_rate(a, b, p, A, n)
    elif own is not None:
        # strain hardening has no steady rate: the stationary solution's creep and its (decaying,
        # ∝ t^(-α/(1+α))) rate at the end of the period
        u_cr = float(closed_forms.norton_tube_creep_convergence(a, b, p, A, n, t, alpha))
        out["stationary_creep_convergence_m"] = u_cr
        out["stationary_convergence_rate_at_end_m_per_s"] = u_cr / ((1 + alpha) * t) if t > 0 else math.inf
    for key in [k for k, v in out.items() if isinstance(v, float) and not math.isfinite(v)]:
        out[key] = None  # JSON has no infinity: null, and why beside it
        out[f"{key.removesuffix('_m').removesuffix('_m_per_s')}_note"] = _WHY_NONE.get(key, "not defined")
    return out


# why a design number is null (infinite: no finite wall does it)
_WHY_NONE = {
    "deformation_criterion_thickness_m": "no wall up to 50 x the inner radius keeps the convergence within the "
    "allowable one in the duration: the allowable convergence is below what the "
    "pressure causes at any thickness",
    "lame_clapeyron_thickness_m": "the design strength is at most twice the pressure: no thickness holds it elastically "
    "(Lame-Clapeyron)",
    "stationary_convergence_rate_at_end_m_per_s": "the duration is 0",
}


def lame_inner_von_mises(card, model: ShaftModel) -> float:
    """von Mises stress of the elastic (glassy) Lame field at the inner wall, where it is largest:
    sigma_r = 0, sigma_theta = -2 p b^2 / (b^2 - a^2), plane strain sigma_z = nu sigma_theta."""
    a, b, p, nu = model.inner_radius, model.outer_radius, model.pressure, card.elastic.poisson
    st = 2.0 * p * b * b / (b * b - a * a)
    return st * math.sqrt(1.0 - nu + nu * nu)


def run_shaft(
    card, model: ShaftModel, out=None, log=None, allow_extrapolation: bool = False, progress: bool = False
) -> ShaftResult:
    """Run the shaft wall; outside the card's [validity] it stops before starting unless
    allow_extrapolation (macro/validity.py)."""
    problem, inner = build(card, model)  # bad inputs first, then the validity
    temp = problem.temperature
    validity = guard(
        card,
        model.duration,
        lame_inner_von_mises(card, model),
        allow_extrapolation,
        log,
        temperature_K=model.temperature_span,
    )
    conv = inner_wall_convergence(problem, inner)
    series = []

    def record(_, state):
        series.append((state.t, conv(state.u)))

    outputs = [Output(record), Output(ValidityMonitor(validity, log))]
    if out is not None:
        frames = (
            tuple(np.geomspace(model.duration * 1e-3, model.duration, model.vtk_frames - 1))
            if model.duration > 0 and model.vtk_frames > 1
            else ()
        )
        outputs.append(Output(VTKSeries(out, meta=card.to_dict(), validity=validity), every=0, times=frames))
    controls = Controls(model.duration, dt_initial=model.dt_initial, creep_increment=model.creep_increment)
    state = TimeStepping(problem, controls, outputs, log=log, progress=progress).run()
    t, c = map(np.array, zip(*series))
    profile = radial_profile(problem, state, model)
    tprofile = None
    if temp is None:
        check = design_check(card, model, float(c[-1]))
    else:
        tprofile = {"r_m": profile["r_m"], "temperature_K": temperature_profile(problem, model, profile["r_m"])}
        # the faces are the extremes of the conduction field; quadrature points lie just inside them
        a_max = float(max(np.max(temp.shift), *np.atleast_1d(card.temperature.shift_factor(model.temperature_span))))
        check = design_check(temperature.shifted(card, a_max), model, float(c[-1]))
        lo, hi = model.temperature_span
        check["temperature"] = {
            "field": "uniform" if model.temperature is not None else "steady radial conduction",
            "inner_K": float(tprofile["temperature_K"][0]),
            "outer_K": float(tprofile["temperature_K"][-1]),
            "min_K": lo,
            "max_K": hi,
            "reference_K": card.temperature.reference,
            "law": card.temperature.law,
            "shift_factor_min": float(
                min(np.min(temp.shift), *np.atleast_1d(card.temperature.shift_factor(model.temperature_span)))
            ),
            "shift_factor_max": a_max,
            "design_formulas_shift_factor": a_max,
            "note": "the design formulas assume a uniform wall: evaluated with every rate of the card x the "
            "largest shift factor in the wall (its warmest part)",
        }
    model_dict = {
        k: v for k, v in asdict(model).items() if not (k.startswith("temperature") and v is None)
    }  # as before without a temperature
    if out is not None:
        out = Path(out)
        write_csv(out / "convergence.csv", ["time_s", "convergence_m"], zip(t, c))
        keys = ["r_m", "sigma_r_Pa", "sigma_theta_Pa", "sigma_z_Pa", "eq_creep_strain"]
        write_csv(out / "profile.csv", keys, zip(*(profile[k] for k in keys)))
        write_json(out / "validity.json", validity.as_dict())
        if tprofile is not None:
            write_csv(
                out / "temperature.csv", ["r_m", "temperature_K"], zip(tprofile["r_m"], tprofile["temperature_K"])
            )
        write_json(
            out / "design.json",
            {"model": model_dict, "design": check, "validity": validity.as_dict(), "card": card.to_dict()},
        )
        plot_curves(
            out / "convergence.png",
            [(t / 86400, c * 1e3, "FEM", "-")],
            "time (days)",
            "inner-wall convergence (mm)",
            "Frozen shaft wall: convergence",
        )
        plot_curves(
            out / "profile.png",
            [
                (profile["r_m"], profile[k] / 1e6, k.split("_")[1], "-")
                for k in ("sigma_r_Pa", "sigma_theta_Pa", "sigma_z_Pa")
            ],
            "r (m)",
            "stress (MPa)",
            f"Stresses at t = {model.duration:.3g} s",
        )
    return ShaftResult(
        t, c, profile, check, state.step, Path(out) if out is not None else None, validity.as_dict(), tprofile
    )
