"""Uniaxial compression of a bonded agglomerate: the walls and loading of the test around a case's
system (micro/system.py), its samples, summary and outputs, and the run with checkpoints (micro/checkpoint.py).

Stress = punch force / initial specimen cross-section (compression positive), strain = punch
displacement / initial height. The punch force of a curve sample is the mean over the steps since
the previous sample, which filters the elastic waves a single-step reading would alias.

Young's modulus: least-squares slope of the curve points before the peak whose stress lies between
10 % and 50 % of the peak stress (YOUNGS_WINDOW): above the initial seating of the punch and below
the onset of bond breakage and creep-softening near the peak.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import checkpoint
from .behaviour import FAILURE_DROP, classify
from .case import Case, CaseError
from .checkpoint import CHECKPOINT
from .drivers import SERVO_EVERY, LateralProbe, StrainHold, StressServo, WallForceMeter
from .fragments import fragment_ids, fragment_stats
from .interrupt import deferred_interrupts
from .output import VTKSeries, write_csv, write_json
from .parallel import make_domain
from .simulation import Simulation
from .state import Walls
from .system import bond_params, make_bonds, make_packing, make_simulation

CURVE_HEADER = ["time_s", "strain", "stress_Pa", "broken_bonds"]
# samples kept besides the curve files: the wall forces, and the RMS normal stress of the intact bonds
# (the creep diagnostic at the peak, summarize)
DIAGNOSTIC_COLUMNS = ["wall_forces", "bond_stress_rms_Pa"]
PLANE_FRACTIONS = tuple(k / 10 for k in range(1, 10))
MIN_RUN_STEPS = 100  # a constant-speed run shorter than this resolves no curve (refused in build)   # the planes of plane_capacity, 10 % to 90 % height
LATERAL_HEADER = ["time_s", "lateral_strain", "lateral_stress_Pa"]
TIMESTEP_HEADER = ["time_s", "dt_s", "limited_by"]
YOUNGS_WINDOW = (0.1, 0.5)


@dataclass
class Specimen:
    area: float
    height: float
    z_base: float
    z_top: float
    axis_xy: tuple = (0.0, 0.0)  # the specimen's axis: the container's for a generated packing, else the centroid


@dataclass
class CompressionTest:
    """A built system, ready to run: the simulation plus what the analysis needs."""

    case: Case
    sim: Simulation
    specimen: Specimen
    time_step: dict
    n_end: int  # steps to the end at the initial time step
    t_end: float  # simulated time to the end
    n_particles: int
    n_bonds: int
    probe: LateralProbe
    curve: dict = field(default_factory=lambda: {k: [] for k in CURVE_HEADER + LATERAL_HEADER[1:] + DIAGNOSTIC_COLUMNS})
    meter: WallForceMeter = None
    servo: StressServo | None = None  # control = "stress"
    stopped_after_peak: bool = False
    mean_diameter: float = 0.0  # of the particles of the whole system
    # wall time of the run's earlier segments (restarts from checkpoints) and when this segment began;
    # None: a checkpoint written before wall time was recorded, so the total is unknown
    wall_before: float | None = 0.0
    segment_started: float = 0.0
    restarts: int = 0
    plane_capacity: dict = field(default_factory=dict)  # plane_capacity() of the bonds as built

    def wall_seconds(self) -> float | None:
        """Wall time of the whole run so far, over every restart (None if an old checkpoint lacked it)."""
        if self.wall_before is None:
            return None
        return self.wall_before + time.perf_counter() - self.segment_started

    def __post_init__(self):
        self.meter = WallForceMeter(self.sim)

    @property
    def punch(self) -> int:
        return self.sim.walls.index("punch")

    def strain(self, sim: Simulation) -> float:
        """Punch displacement / specimen height."""
        return (self.specimen.z_top - sim.walls.geom[self.punch, 2]) / self.specimen.height

    def sample(self, sim: Simulation) -> None:
        """One curve point: the wall forces averaged since the previous point."""
        f = self.meter.mean(sim)
        sp = self.specimen
        zp = sim.walls.geom[self.punch, 2]
        self.curve["time_s"].append(sim.time)
        self.curve["strain"].append(self.strain(sim))
        self.curve["stress_Pa"].append(f[self.punch, 2] / sp.area)
        self.curve["broken_bonds"].append(sim.broken_bonds())
        self.curve["lateral_strain"].append(self.probe.lateral_strain(sim))
        lateral = 0.0
        if "lateral" in sim.walls.names:
            k = sim.walls.index("lateral")
            lateral = f[k, 3] / (2.0 * math.pi * sim.walls.geom[k, 2] * (zp - sp.z_base))
        self.curve["lateral_stress_Pa"].append(lateral)
        self.curve["wall_forces"].append(f[:, :3].ravel().tolist())
        self.curve["bond_stress_rms_Pa"].append(bond_stress_rms(sim))

    def curve_arrays(self, raw: bool = False) -> dict:
        """The samples as arrays. Once the specimen has come apart (the first sample after the peak
        below (1 - FAILURE_DROP) x peak, the summary's `failed`) its lateral strain is undefined: the
        fragments fly off and the "strain" of the middle particles' radial positions means nothing, so
        it is NaN from there on (raw=True: as measured, for checkpoints). Only for the constant-speed
        test: under a stress servo or a strain hold the stress falls for other reasons (relaxation)."""
        c = {k: np.asarray(v, dtype=float if k != "broken_bonds" else np.int64) for k, v in self.curve.items()}
        ld = self.case.loading
        constant_speed = ld.control == "velocity" and ld.hold_strain is None
        k = None if raw or not constant_speed else came_apart_index(c["stress_Pa"])
        if k is not None:
            c["lateral_strain"][k:] = math.nan
        return c


def bond_stress_rms(sim: Simulation) -> float:
    """sqrt(mean sigma_n^2) over the intact bonds, each once, in bond-id order (on rank 0; NaN elsewhere:
    only rank 0 writes the summary; NaN too for a bond law that shows no normal_stress_Pa)."""
    name = sim.bond_law.outputs.get("normal_stress_Pa")
    if name is None:
        return math.nan
    got = sim.domain.gather_bonds(sim, {"sigma_n": getattr(sim.b, name), "broken": sim.b.broken})
    if got is None:
        return math.nan
    s = got["sigma_n"][~got["broken"]]
    return float(np.sqrt(np.mean(s * s))) if len(s) else 0.0


def plane_capacity(
    x: np.ndarray, pairs: np.ndarray, diameters: np.ndarray, strength: float, area: float, z_base: float, z_top: float
) -> dict:
    """An upper bound of the tensile strength from the bond strength, before anything runs: at each of
    the planes z = z_base + f (z_top - z_base), f in PLANE_FRACTIONS, the bonds whose ends lie on either
    side times their breaking force sigma_max A_b, over the specimen cross-section. A specimen pulled
    apart across a plane cannot carry more (contacts carry no tension); under compression it fails
    where bonds shear and bend, so its strength is that bound times a factor of order one
    (measured on the paper's Table 4 specimens: 2-3). Returns the smallest over the planes
    (``plane_capacity_Pa``, None if the normal strength is off) and the bonds crossing that plane."""
    if not math.isfinite(strength) or len(pairs) == 0:
        return {"plane_capacity_Pa": None, "plane_capacity_bonds": None}
    zi, zj = x[pairs[:, 0], 2], x[pairs[:, 1], 2]
    a_b = math.pi * 0.25 * np.asarray(diameters, dtype=float) ** 2
    best = None
    for f in PLANE_FRACTIONS:
        z = z_base + f * (z_top - z_base)
        crossing = (zi - z) * (zj - z) < 0.0
        cap = float(strength * np.sum(a_b[crossing]) / area)
        if best is None or cap < best[0]:
            best = (cap, int(crossing.sum()))
    return {"plane_capacity_Pa": best[0], "plane_capacity_bonds": best[1]}


def build(
    case: Case,
    x: np.ndarray | None = None,
    r: np.ndarray | None = None,
    bond_pairs: np.ndarray | None = None,
    bond_diameters: np.ndarray | None = None,
    domain=None,
) -> CompressionTest:
    """The system of a case: packing and bonds generated (or read, or given) and walls in place.

    Under mpiexec the system is made on rank 0 and shared, and the run is decomposed over the ranks.
    """
    domain = domain if domain is not None else make_domain()
    case.validate(case.name)

    def make():
        xx, rr = (x, r) if x is not None else make_packing(case)
        if bond_pairs is None:
            return (xx, rr) + make_bonds(case, xx, rr)
        return xx, rr, bond_pairs, bond_diameters

    x, r, bond_pairs, bond_diameters = domain.on_root(make)
    pk = case.packing
    area = math.pi * 0.25 * pk.specimen_diameter**2 if pk.shape == "cylinder" else pk.specimen_diameter**2
    z_base = float(np.min(x[:, 2] - r))
    z_top = float(np.max(x[:, 2] + r))
    axis_xy = (0.0, 0.0) if pk.file is None else (float(np.mean(x[:, 0])), float(np.mean(x[:, 1])))
    ld = case.loading
    specs = [
        {"name": "base", "kind": "plane", "point": (0.0, 0.0, z_base), "normal": (0.0, 0.0, 1.0), "mat": 1},
        {
            "name": "punch",
            "kind": "plane",
            "point": (0.0, 0.0, z_top),
            "normal": (0.0, 0.0, -1.0),
            "velocity": (0.0, 0.0, -ld.punch_velocity),
            "mat": 1,
        },
    ]
    if ld.lateral_wall:
        if pk.shape != "cylinder":
            raise CaseError("[loading] lateral_wall = true: expected [packing] shape = 'cylinder'")
        specs.append(
            {"name": "lateral", "kind": "cylinder", "radius": 0.5 * pk.specimen_diameter, "mat": 1, "center": axis_xy}
        )
    sim, bonds, time_step = make_simulation(case, x, r, bond_pairs, bond_diameters, Walls.build(specs), domain)
    dt, adaptive = time_step["time_step_s"], sim.adaptive

    def time_to(strain):  # at punch_velocity
        return strain * pk.specimen_height / ld.punch_velocity

    def steps_to(strain):
        return math.ceil(time_to(strain) / dt - 1e-9)

    ends, t_ends = [], []
    # the end strain fixes the duration only when the punch moves at constant speed throughout
    if ld.end_strain is not None and ld.control == "velocity" and ld.hold_strain is None:
        ends.append(steps_to(ld.end_strain))
        t_ends.append(time_to(ld.end_strain))
    if ld.end_time is not None:
        ends.append(math.ceil(ld.end_time / dt - 1e-9))
        t_ends.append(ld.end_time)
    if (
        ld.control == "velocity"
        and ld.end_strain is not None
        and ld.hold_strain is None
        and steps_to(ld.end_strain) < MIN_RUN_STEPS
    ):
        raise CaseError(
            f"{case.name}: [loading] end_strain = {ld.end_strain!r}: the run would end after "
            f"{steps_to(ld.end_strain)} steps, too short to resolve a curve and its modulus: expected an "
            f"end strain of at least {MIN_RUN_STEPS * dt * ld.punch_velocity / pk.specimen_height:.3g}"
        )
    specimen = Specimen(area, pk.specimen_height, z_base, z_top, axis_xy)
    test = CompressionTest(
        case=case,
        sim=sim,
        specimen=specimen,
        time_step=time_step,
        n_end=max(1, min(ends)),
        t_end=min(t_ends),
        n_particles=len(r),
        n_bonds=len(bond_pairs),
        probe=LateralProbe(x, specimen),
        mean_diameter=2.0 * float(np.mean(r)),
        plane_capacity=plane_capacity(
            x, bonds.pairs, bonds.diameter, getattr(bond_params(case), "normal_strength", math.inf), area, z_base, z_top
        ),
    )
    if ld.control == "stress":
        sim.walls.vel[test.punch] = 0.0
        test.servo = StressServo(test, ld.target_stress, ld.ramp_time, ld.punch_velocity)
        sim.add("servo", SERVO_EVERY, test.servo)
        if ld.end_strain is not None:  # creep to a strain (or failure): stop there
            sim.add("end_strain", SERVO_EVERY, lambda s: test.strain(s) >= ld.end_strain)
    if ld.hold_strain is not None:
        # the step at which the punch reaches the strain: the hold puts it exactly there and stops it
        if adaptive is None:
            sim.add("hold", max(1, steps_to(ld.hold_strain)), StrainHold(test, ld.hold_strain))
        else:
            sim.add_timed("hold", time_to(ld.hold_strain), StrainHold(test, ld.hold_strain))
    return test


def youngs_modulus(strain: np.ndarray, stress: np.ndarray, window=YOUNGS_WINDOW) -> float:
    """Slope of the curve before the peak between window[0] and window[1] of the peak stress."""
    if len(stress) < 2:
        return math.nan
    ip = int(np.argmax(stress))
    peak = stress[ip]
    if not peak > 0:
        return math.nan
    e, s = strain[: ip + 1], stress[: ip + 1]
    sel = (s >= window[0] * peak) & (s <= window[1] * peak)
    if sel.sum() < 3:
        sel = np.ones_like(s, dtype=bool)
    if sel.sum() < 2 or np.ptp(e[sel]) == 0:
        return math.nan
    return float(np.polyfit(e[sel], s[sel], 1)[0])


@dataclass
class CompressionResult:
    curve: dict
    summary: dict
    test: CompressionTest


def inertial_number(test: CompressionTest, stress: float) -> float:
    """I = strain rate x mean particle diameter x sqrt(density / stress) at the punch speed and the
    given stress (the peak): below ~1e-3 a granular test is quasi-static (GDR MiDi 2004), so inertia,
    and with it a density scaling, does not change it."""
    c = test.case
    rate = c.loading.punch_velocity / test.specimen.height
    d = test.mean_diameter
    rho = c.particle_material.density * c.loading.density_scaling
    return rate * d * math.sqrt(rho / stress) if stress > 0 else math.nan


def time_step_history(test: CompressionTest) -> list[tuple[float, float, str]]:
    """(time, dt, limited_by) at every change of the step (one row for a fixed step)."""
    sim = test.sim
    if sim.adaptive is None:
        return [(0.0, sim.dt, test.time_step["limited_by"])]
    return list(sim.adaptive.history)


def came_apart_index(stress) -> int | None:
    """Index of the first sample after the peak with stress below (1 - FAILURE_DROP) x peak, or None."""
    stress = np.asarray(stress, dtype=float)
    if len(stress) == 0 or not np.max(stress) > 0:
        return None
    ip = int(np.argmax(stress))
    below = np.flatnonzero(stress[ip:] < (1.0 - FAILURE_DROP) * stress[ip])
    return ip + int(below[0]) if len(below) else None


def curve_judgement(c: dict, youngs: float) -> dict:
    """Peak, failure and behaviour class of a curve (micro/behaviour.py); NaN-free curves only."""
    if len(c["stress_Pa"]) < 3 or not np.max(c["stress_Pa"]) > 0:
        return {"behaviour": None, "failed": False}
    try:
        return classify(c["strain"], c["stress_Pa"], c["lateral_strain"], youngs_modulus=youngs if youngs > 0 else None)
    except ValueError as exc:  # e.g. no elastic part to fit on a very short run
        return {"behaviour": None, "failed": False, "rule": f"not classified: {exc}"}


def summarize(test: CompressionTest, wall_seconds: float, completed: bool, fragments: dict | None = None) -> dict:
    c = test.curve_arrays()
    sim = test.sim
    stress, strain = c["stress_Pa"], c["strain"]
    youngs = youngs_modulus(strain, stress)
    judged = curve_judgement(c, youngs)
    ip = int(np.argmax(stress)) if len(stress) else 0
    peak = float(stress[ip]) if len(stress) else math.nan
    failed = bool(judged.get("failed"))
    dts = [d for _, d, _ in time_step_history(test)]
    bm = test.case.bond_material
    creep = creep_diagnostics(test, c, ip)
    return {
        "case": test.case.name,
        "completed": completed,
        "stopped_after_peak": test.stopped_after_peak,
        "n_particles": test.n_particles,
        "n_bonds": test.n_bonds,
        "n_broken_bonds": int(c["broken_bonds"][-1]) if len(stress) else 0,
        "youngs_modulus_Pa": youngs,
        "youngs_modulus_window": list(YOUNGS_WINDOW),
        "peak_stress_Pa": peak,
        "peak_strain": float(strain[ip]) if len(stress) else math.nan,
        # the peak is the breakage stress only if the specimen failed (a post-peak drop)
        "failed": failed,
        "breakage_stress_Pa": peak if failed else None,
        "breakage_strain": float(strain[ip]) if failed else None,
        "behaviour": judged.get("behaviour"),
        "dilatant": judged.get("dilatant"),
        "behaviour_rule": judged.get("rule"),
        "post_peak_drop": judged.get("post_peak_drop"),
        "yield_knee": judged.get("yield_knee"),
        # the classifier's measures (micro/behaviour.py), which grade a class miss in a calibration
        "failure_strain_span": judged.get("failure_strain_span"),
        "plastic_strain_at_peak": judged.get("plastic_strain_at_peak"),
        "elastic_strain_at_peak": judged.get("elastic_strain_at_peak"),
        "last_to_peak": judged.get("last_to_peak"),
        **(fragments or {}),
        "bond_law": bm.law,
        "temperature_K": test.case.temperature,
        **(bm.summary(test.case.temperature) if hasattr(bm, "summary") else {}),
        "density_scaling": test.case.loading.density_scaling,
        "inertial_number": inertial_number(test, peak),
        **creep,
        **test.plane_capacity,
        "time_step_control": test.case.loading.time_step_control,
        "steps": int(sim.step),
        "dt_s": sim.time / sim.step if sim.adaptive is not None and sim.step else sim.dt,
        "dt_min_s": min(dts),
        "dt_max_s": max(dts),
        "simulated_time_s": sim.time,
        "wall_seconds": wall_seconds,
        "time_step": test.time_step,
        "specimen_area_m2": test.specimen.area,
        "specimen_height_m": test.specimen.height,
        "contact_between_bonded": sim.contact_bonded,
        "neighbour_rebuilds": sim.n_rebuilds,
        "ranks": sim.domain.size,
        "case_sha256": test.case.digest(),
    }


def creep_diagnostics(test: CompressionTest, c: dict, ip: int) -> dict:
    """Whether the bonds creep faster than the test loads them, at the peak: the creep rate A |sigma|^m
    of the RMS bond stress then (A in Pa^-m s^-1, at the run's temperature) over the specimen's strain
    rate (punch speed / height). Above 1 the bonds relax within the loading (``bonds_relaxed``) and the
    particle skeleton, not the ice, carries the load."""
    bm = test.case.bond_material
    ld = test.case.loading
    rate = ld.punch_velocity / test.case.packing.specimen_height
    rms = c["bond_stress_rms_Pa"][ip] if len(c["bond_stress_rms_Pa"]) > ip else math.nan
    creep_rate = (
        bm.creep_rate(rms, test.case.temperature) if math.isfinite(rms) and hasattr(bm, "creep_rate") else math.nan
    )
    ratio = creep_rate / rate if ld.control == "velocity" else math.nan
    return {
        "bond_stress_rms_at_peak_Pa": rms,
        "bond_creep_rate_at_peak_per_s": creep_rate,
        "loading_rate_per_s": rate if ld.control == "velocity" else None,
        "creep_to_loading_rate_at_peak": ratio,
        "bonds_relaxed": bool(ratio > 1.0) if math.isfinite(ratio) else None,
    }


# why a summary number is null (NaN: not defined for this run)
_WHY_NONE = {
    "youngs_modulus_Pa": "fewer than two curve points before the peak (or no positive peak): no slope",
    "peak_stress_Pa": "no curve point",
    "peak_strain": "no curve point",
    "inertial_number": "no positive peak stress",
    "bond_stress_rms_at_peak_Pa": "no bond stress sample at the peak",
    "bond_creep_rate_at_peak_per_s": "no bond stress sample at the peak",
    "creep_to_loading_rate_at_peak": "not a constant-speed test, or no bond stress sample at the peak",
}


def _nan_to_none(d: dict) -> dict:
    """JSON has no NaN: a number the run leaves undefined is null, with `<key>_note` saying why."""
    out = {}
    for k, v in d.items():
        if isinstance(v, float) and not math.isfinite(v):
            out[k] = None
            out[f"{k}_note"] = _WHY_NONE.get(k, "not defined for this run")
        else:
            out[k] = v
    return out


def run(
    case: Case,
    out: str | Path | None = None,
    progress: bool | None = None,
    test: CompressionTest | None = None,
    restart: bool = False,
) -> CompressionResult:
    """Run a case to its end strain/time. With out, write curve.csv, summary.json and VTK series.

    With out, a checkpoint is kept in out/checkpoint.npz ([output] checkpoints over the run, and on
    Ctrl-C or any error); restart=True goes on from it exactly where it stopped. The outputs reached
    so far are always written (summary "completed": false) before an exception goes on. Ctrl-C and
    SIGTERM take effect only between whole steps (see micro/interrupt.py), so the interrupted run
    restarts to the same files bit for bit; an exception inside an operation (which ends its step before
    the operations after it) is caught up on restart (Simulation's Operation.last_step).
    """
    with deferred_interrupts():
        return _run(case, out, progress, test, restart)


def _run(case, out, progress, test, restart) -> CompressionResult:
    t0 = time.perf_counter()
    test = test or build(case)
    test.segment_started = t0
    sim = test.sim
    root = sim.domain.is_root
    out = Path(out) if out is not None else None
    vtk = VTKSeries(out) if out is not None and case.output.vtk_frames > 0 and root else None
    writes_vtk = out is not None and case.output.vtk_frames > 0
    if restart and out is not None and (out / CHECKPOINT).is_file():
        _restore(test, vtk, out / CHECKPOINT)

    def every(name, count, action):
        """`count` times over the run: in steps with a fixed time step, in time with an adaptive one."""
        if sim.adaptive is None:
            sim.add(name, max(1, test.n_end // count), action)
        else:
            sim.add_timed(name, test.t_end / count, action)

    every("curve", case.output.curve_points, _sampler(test, case.loading.stop_after_peak))
    if writes_vtk:
        write_frame = _frame_writer(vtk)
        if sim.step == 0:
            write_frame(sim)
        every("vtk", case.output.vtk_frames, write_frame)
    if out is not None and case.output.checkpoints > 0:
        every("checkpoint", case.output.checkpoints, lambda s: _checkpoint(test, vtk, out / CHECKPOINT))
    completed = False
    show = (case.output.progress if progress is None else progress) and root
    try:
        if sim.adaptive is None:
            sim.run(max(0, test.n_end - sim.step), progress=show)
        else:
            sim.run(end_time=test.t_end, progress=show)
        completed = True
    finally:
        # after a failure under MPI the other ranks may be anywhere: no collective can be trusted, so
        # only the periodic checkpoints are kept (the job is aborted by the caller); a signal stops
        # every rank at the same step, so then the whole state can still be gathered
        if completed or not sim.domain.parallel or sim.interrupted_cleanly:
            if out is not None and not completed and case.output.checkpoints > 0:
                _checkpoint(test, vtk, out / CHECKPOINT)
            if not test.curve["time_s"] or test.curve["time_s"][-1] != sim.time:
                test.sample(sim)
            frags = _fragments(sim)
            summary = summarize(test, test.wall_seconds(), completed, frags)
            summary["wall_seconds_this_segment"] = time.perf_counter() - t0
            summary["restarts"] = test.restarts
            summary["decomposition"] = sim.domain.stats()
            if out is not None and root:
                write_outputs(out, test, summary)
                if completed and (out / CHECKPOINT).exists():
                    (out / CHECKPOINT).unlink()
    return CompressionResult(curve=test.curve_arrays(), summary=summary, test=test)


def _fragments(sim: Simulation) -> dict:
    """n_fragments, largest_fragment_fraction, loose_particles, fragment_sizes of the intact-bond
    network now (collective; every rank gets them)."""
    n_total = int(sim.domain.allreduce_sum(int(sim.n_local)))
    bonds = sim.domain.gather_bonds(sim, {"broken": sim.b.broken})
    return sim.domain.on_root(lambda: fragment_stats(fragment_ids(n_total, bonds["pairs"], bonds["broken"])))


def _sampler(test: CompressionTest, stop_after_peak: float | None):
    """The curve sample; with stop_after_peak it stops the run once the stress has fallen below that
    fraction of the peak so far. Only after a bond has broken: the elastic waves of the first samples
    must not count as a failure, and a specimen fails by breaking bonds."""

    def sample(sim) -> bool:
        test.sample(sim)
        if stop_after_peak is None:
            return False
        s = test.curve["stress_Pa"]
        peak = max(s)
        if peak > 0 and s[-1] < stop_after_peak * peak and test.curve["broken_bonds"][-1] > 0:
            test.stopped_after_peak = True
            return True
        return False

    return sample


def _checkpoint(test: CompressionTest, vtk: VTKSeries | None, path: Path) -> None:
    import json

    extra = test.meter.state("meter", test.sim)
    if test.servo is not None:
        extra |= test.servo.meter.state("servo", test.sim) | test.servo.state()
    for k, v in test.curve_arrays(raw=True).items():
        extra[f"curve.{k}"] = v
    extra["case_sha256"] = np.array(test.case.digest())
    wall = test.wall_seconds()
    extra["wall_seconds"] = np.array(math.nan if wall is None else wall)
    extra["restarts"] = np.array(test.restarts)
    extra["vtk_frames"] = np.array(json.dumps(vtk.frames if vtk is not None else []))
    checkpoint.save(path, test.sim, extra)


def _restore(test: CompressionTest, vtk: VTKSeries | None, path: Path) -> None:
    import json

    data = checkpoint.load(path, test.sim, test.case.digest())
    n = len(data["curve.time_s"])  # a column added since the checkpoint was written starts unknown
    test.curve = {k: data[f"curve.{k}"].tolist() if f"curve.{k}" in data else [math.nan] * n for k in test.curve}
    wall = float(data["wall_seconds"]) if "wall_seconds" in data else math.nan
    test.wall_before = wall if math.isfinite(wall) else None
    test.restarts = int(data["restarts"]) + 1 if "restarts" in data else 1
    test.meter.restore(data, "meter", test.sim)
    if test.servo is not None:
        test.servo.meter.restore(data, "servo", test.sim)
        test.servo.restore(data)
    if vtk is not None:
        vtk.frames = [tuple(f) for f in json.loads(str(data["vtk_frames"]))]


def write_outputs(out: Path, test: CompressionTest, summary: dict) -> None:
    c = test.curve_arrays()
    write_csv(out / "curve.csv", CURVE_HEADER, [c[k] for k in CURVE_HEADER])
    write_csv(out / "lateral.csv", LATERAL_HEADER, [c[k] for k in LATERAL_HEADER])
    names = test.sim.walls.names
    wf = c["wall_forces"].reshape(len(c["time_s"]), -1)
    header = ["time_s"] + [f"{n}_f{a}_N" for n in names for a in "xyz"]
    write_csv(out / "walls.csv", header, [c["time_s"]] + [wf[:, k] for k in range(wf.shape[1])])
    hist = time_step_history(test)
    write_csv(out / "timestep.csv", TIMESTEP_HEADER, [[h[k] for h in hist] for k in range(3)])
    write_json(out / "summary.json", _nan_to_none(summary))


def _frame_writer(vtk: VTKSeries | None):
    """Writes one ParaView frame of the whole system (gathered on rank 0; vtk is None elsewhere)."""

    def write(sim: Simulation) -> None:
        p, b = sim.p, sim.b
        parts = sim.domain.gather_rows(sim, {"x": p.x, "r": p.r, "v": p.v, "f": p.f})
        shown = sim.bond_law.outputs
        bonds = sim.domain.gather_bonds(sim, {k: getattr(b, v) for k, v in shown.items()} | {"broken": b.broken})
        if vtk is None:
            return
        n = len(parts["r"])
        intact = np.bincount(bonds["pairs"][~bonds["broken"]].ravel(), minlength=n)
        vtk.write(
            sim.time,
            parts["x"],
            parts["r"],
            parts["v"],
            parts["f"],
            intact,
            fragment_ids(n, bonds["pairs"], bonds["broken"]),
            bonds["pairs"],
            {k: bonds[k] for k in shown},
            bonds["broken"],
        )

    return write
