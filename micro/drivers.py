"""Drivers: operations that steer the punch during a run, and probes that measure the specimen.

* `StressServo` holds the punch stress at a target (ramped from zero over ramp_time, at most at
  punch_velocity), for creep tests. PI control on the punch speed:
  v = v_max * clip((e + I / T_i) / (BAND * F_target), -1, 1), e the force error, I its integral. The
  proportional band sets the loop's time constant tau = BAND * H sigma / (v_max E) (several wave
  transits of the specimen for the paper's cases, so it stays stable); the integral term, with
  T_i = INTEGRAL_TIMES * tau estimated on the fly, removes the steady error a creeping specimen would
  otherwise leave (BAND * v_creep / v_max). The integral is frozen while the output saturates.
  tau falls with the stress (tau = BAND H strain / v_max, strain the specimen's at the load), while the
  time a wave needs to cross the specimen, t_wave = H sqrt(rho / E), grows with density scaling: once
  tau is shorter than about t_wave the loop chases its own echo and settles into a limit cycle, the
  punch swinging between +-v_max and the mean load 2-40 % off the target (measured on the 230-particle
  polyethylene specimen at 238 K: tau / t_wave = 0.41 at 0.129 MPa x 10 and 0.44, 0.28 at 0.257 MPa
  x 30, x 100 cycled, the load 11 % low over the first's hour, 4 % low and 2 % high over 5-10 ms of
  the others; 0.78, 2.4 and above held). So when
  the modulus is first known (half the load), the proportional band is widened from BAND to make
  tau = TAU_WAVES * t_wave wherever it was shorter (the 1-hour holds at 0.086-0.257 MPa then ended
  within 1e-5 of their levels); the
  punch still moves at up to v_max on a large error (a lower speed limit instead slowed the loading
  itself: x 10 then moved the 0.257 MPa creep curve by 10 % against the real masses). Above the
  bound the band stays BAND, and such runs are bit for bit what they were.
* `StrainHold` stops the punch at a strain and keeps it there, for relaxation tests.
* `LateralProbe` measures the lateral (radial) strain of the particle cloud — the least-squares
  scale factor rho = (1 + eps_lat) rho_0 of the particles that started in the middle third of the
  height (away from the friction-constrained ends) — and the confining stress on a lateral wall.
"""

from __future__ import annotations

import math

import numpy as np

BAND = 0.1
INTEGRAL_TIMES = 5.0
SERVO_EVERY = 10  # steps between servo updates (the force is averaged over them)
TAU_WAVES = 1.0  # the loop's time constant at least this many wave transits of the specimen


class WallForceMeter:
    """Mean wall forces (all ranks) over the steps since its previous reading, from the running sum
    the time loop keeps; several meters (curve, servo) read the same sum independently."""

    def __init__(self, sim):
        self.last = sim.walls.force_sum.copy()
        self.last_step = sim.step

    def mean(self, sim) -> np.ndarray:
        steps = sim.step - self.last_step
        if steps == 0:
            return sim.domain.allreduce_sum(sim.walls.force.copy())
        d = sim.domain.allreduce_sum(sim.walls.force_sum - self.last) / steps
        self.last = sim.walls.force_sum.copy()
        self.last_step = sim.step
        return d

    def state(self, prefix: str, sim) -> dict:
        """For a checkpoint (collective): the sum already read, over all ranks."""
        return {f"{prefix}.last": sim.domain.allreduce_sum(self.last), f"{prefix}.last_step": np.int64(self.last_step)}

    def restore(self, data, prefix: str, sim) -> None:
        self.last = sim.on_wall_ranks(data[f"{prefix}.last"])
        self.last_step = int(data[f"{prefix}.last_step"])


class StressServo:
    def __init__(self, test, target_stress: float, ramp_time: float, v_max: float):
        self.test = test
        self.target = target_stress
        self.ramp = ramp_time
        self.v_max = v_max
        self.band = BAND  # the proportional band (of the target force), wider where the loop would cycle
        # built on the whole system (before the domain splits it): the same sum on every rank
        self.mass = float(np.sum(test.sim.p.mass))
        self.meter = WallForceMeter(test.sim)
        self.integral = 0.0
        self.t_i = None

    def __call__(self, sim) -> None:
        k = self.test.punch
        steps = sim.step - self.meter.last_step
        f = self.meter.mean(sim)[k, 2]
        ramp = 1.0 if self.ramp <= 0 else min(1.0, sim.time / self.ramp)
        sp = self.test.specimen
        f_target = self.target * sp.area
        e = f_target * ramp - f
        strain = self.test.strain(sim)
        if self.t_i is None and f > 0.5 * f_target and strain > 0:
            # tau = BAND H sigma / (v_max E) with the specimen's secant modulus E = sigma / strain
            tau = BAND * sp.height * strain / self.v_max
            tau_min = TAU_WAVES * self.wave_transit_time(f / sp.area / strain)
            if tau < tau_min:
                self.band = BAND * tau_min / tau
                tau = tau_min
            self.t_i = INTEGRAL_TIMES * tau
        u = e / (self.band * f_target)
        if self.t_i is not None:
            u_i = self.integral / (self.t_i * self.band * f_target)
            if abs(u + u_i) < 1.0:  # anti-windup
                self.integral += e * steps * sim.dt
            u += self.integral / (self.t_i * self.band * f_target)
        sim.walls.vel[k, 2] = -self.v_max * max(-1.0, min(1.0, u))

    def wave_transit_time(self, modulus: float) -> float:
        """H sqrt(rho / E), rho the specimen's mass (density scaling included) over its volume."""
        sp = self.test.specimen
        return sp.height * math.sqrt(self.mass / (sp.area * sp.height) / modulus)

    def state(self) -> dict:
        return {
            "servo.integral": np.float64(self.integral),
            "servo.t_i": np.float64(np.nan if self.t_i is None else self.t_i),
            "servo.band": np.float64(self.band),
        }

    def restore(self, data) -> None:
        self.integral = float(data["servo.integral"])
        t_i = float(data["servo.t_i"])
        self.t_i = None if math.isnan(t_i) else t_i
        # a checkpoint from before the bound: the run goes on as it began, with BAND
        self.band = float(data["servo.band"]) if "servo.band" in data else BAND


class StrainHold:
    def __init__(self, test, strain: float):
        self.test = test
        self.z_hold = test.specimen.z_top - strain * test.specimen.height

    def __call__(self, sim) -> None:
        k = self.test.punch
        if sim.walls.geom[k, 2] <= self.z_hold:
            sim.walls.geom[k, 2] = self.z_hold
            sim.walls.vel[k] = 0.0


class LateralProbe:
    def __init__(self, x_all: np.ndarray, specimen):
        """x_all: the whole system's initial positions (rows = global ids)."""
        h = specimen.z_top - specimen.z_base
        z = x_all[:, 2] - specimen.z_base
        self.selected = (z > h / 3) & (z < 2 * h / 3)
        self.axis = np.asarray(specimen.axis_xy, dtype=float)
        self.rho0 = np.hypot(x_all[:, 0] - self.axis[0], x_all[:, 1] - self.axis[1])

    def lateral_strain(self, sim) -> float:
        n = sim.n_local
        gid = sim.p.gid[:n]
        sel = self.selected[gid]
        rho = np.hypot(sim.p.x[:n][sel, 0] - self.axis[0], sim.p.x[:n][sel, 1] - self.axis[1])
        rho0 = self.rho0[gid[sel]]
        num, den = sim.domain.allreduce_sum(np.array([np.sum(rho * rho0), np.sum(rho0**2)]))
        return float(num / den - 1.0) if den > 0 else math.nan
