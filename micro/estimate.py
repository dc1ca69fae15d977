"""How big and how long a micro run is, before anything is built: the counts from the specimen volume
and porosity, the fixed time step from the particle's Rayleigh time and its bond's stiffness, the wall
time from the measured throughput of this machine. An estimate, for the plan a command prints and for
the limits it refuses beyond (common/plan.py); the run itself proposes its exact step."""

from __future__ import annotations

import math

from icebond.common.plan import Plan

from .case import Case
from .timestep import BOND_FRACTION, RAYLEIGH_FRACTION

# particle-steps/s of one core with creep bonds (benchmarks/bench_micro_step.py, 2026-12-24: 1.16e6 on
# full-size sand, 1.68e6 on the 230-sphere specimen)
THROUGHPUT = 1.2e6
ADAPTIVE_GAIN = 2.0  # the adaptive step takes 1.2-3.9x fewer steps than the fixed one (docs/paper/README.md)
BONDS_PER_PARTICLE = 4.8  # the paper's 1100 / 230 at 100 % (half at 75 %): a count for the plan only
LIMITS = {"particles": 2.0e6, "steps": 2.0e8, "vtk_frames": 2000, "seconds": 7 * 86400}  # one run


def estimate_case(case: Case) -> dict:
    """particles, bonds, dt_s (the fixed step), steps (with the adaptive step ADAPTIVE_GAIN fewer), frames,
    seconds (one core)."""
    pk, pm, bm, ld = case.packing, case.particle_material, case.bond_material, case.loading
    if pk.file is not None:
        with open(case.resolve(pk.file)) as fh:
            n = max(0, sum(1 for line in fh if line.strip()) - 1)
        d = pk.particle_diameter or (pk.specimen_diameter / max(n, 1) ** (1 / 3))
    else:
        area = math.pi * 0.25 * pk.specimen_diameter**2 if pk.shape == "cylinder" else pk.specimen_diameter**2
        d = pk.particle_diameter
        n = (1.0 - pk.porosity) * area * pk.specimen_height / (math.pi * d**3 / 6.0)
    rho = pm.density * ld.density_scaling
    g = pm.youngs_modulus / (2 * (1 + pm.poisson))
    t_rayleigh = math.pi * 0.5 * d * math.sqrt(rho / g) / (0.1631 * pm.poisson + 0.8766)
    mass = rho * math.pi * d**3 / 6.0
    # a particle's bonds in parallel: the coordination 2 x bonds per particle, each E_b A_b / d
    k_bonds = 2 * BONDS_PER_PARTICLE * bm.youngs_modulus * math.pi * 0.25 * min(bm.diameter, d) ** 2 / d
    dt = ld.time_step or min(RAYLEIGH_FRACTION * t_rayleigh, BOND_FRACTION * 2.0 * math.sqrt(0.5 * mass / k_bonds))
    t_ends = []
    if ld.end_strain is not None and ld.control == "velocity" and ld.hold_strain is None:
        t_ends.append(ld.end_strain * pk.specimen_height / ld.punch_velocity)
    if ld.end_time is not None:
        t_ends.append(ld.end_time)
    t_end = min(t_ends) if t_ends else math.nan
    steps = t_end / dt
    if ld.time_step_control == "adaptive":
        steps /= ADAPTIVE_GAIN
    return {
        "particles": n,
        "bonds": BONDS_PER_PARTICLE * n,
        "dt_s": dt,
        "steps": steps,
        "time_step_control": ld.time_step_control,
        "vtk_frames": case.output.vtk_frames,
        "seconds": n * steps / THROUGHPUT,
        "simulated_time_s": t_end,
    }


def case_plan(case: Case, command: str, plan: Plan | None = None) -> Plan:
    """The plan lines and limits of one run of `case` (added to `plan` if given)."""
    e = estimate_case(case)
    plan = plan or Plan(command)
    step = "adaptive steps" if e["time_step_control"] == "adaptive" else f"steps of {e['dt_s']:.3g} s"
    plan.add(
        f"{case.name}: about {e['particles']:,.0f} particles ({e['bonds']:,.0f} bonds), {e['steps']:,.0f} {step} "
        f"to t = {e['simulated_time_s']:.4g} s, {e['vtk_frames']} ParaView frames"
    )
    plan.seconds = (plan.seconds or 0.0) + e["seconds"]
    plan.limit(f"{case.name}: particles", e["particles"], LIMITS["particles"])
    plan.limit(f"{case.name}: steps", e["steps"], LIMITS["steps"])
    plan.limit(f"{case.name}: ParaView frames", e["vtk_frames"], LIMITS["vtk_frames"])
    plan.limit(f"{case.name}: estimated time", e["seconds"] / 86400, LIMITS["seconds"] / 86400, " days")
    return plan


def items_plan(items, command: str, ranks: int = 1, shown: int = 8, repeat: int = 1, what: str = "") -> Plan:
    """The plan of a farm of runs (BatchItems), `repeat` times over (a calibration's samples); the wall
    time spread over `ranks`."""
    plan = Plan(command)
    total = 0.0
    for k, it in enumerate(items):
        sub = case_plan(it.case, command)
        total += sub.seconds
        plan.exceeded += sub.exceeded
        if k < shown:
            plan.lines += sub.lines
    if len(items) > shown:
        plan.add(f"... and {len(items) - shown} more runs")
    n = len(items) * repeat
    plan.add(f"{n:,} runs{what} on {ranks} rank(s)")
    plan.seconds = total * repeat / max(ranks, 1)
    plan.limit("runs", n, LIMITS_FARM["runs"])
    plan.limit("estimated time", plan.seconds / 86400, LIMITS_FARM["seconds"] / 86400, " days")
    return plan


LIMITS_FARM = {"runs": 20000, "seconds": 14 * 86400}  # a farm (batch, campaign, calibration, experiments)
