"""Agglomerate (packing) generator: random placement + overlap relaxation (paper Sec. 2.7).

Placement. N = round((1 - porosity) V / V_p) spheres (V_p: mean particle volume; with
``size_spread`` s the diameters are uniform in d (1 +- s), so V_p = pi/6 d^3 (1 + s^2)). Centres
are drawn uniformly in the container shrunk by each radius, so every sphere starts inside it; at
the porosities of interest they overlap heavily.

Relaxation. As in the paper and MUSEN's package generator, each iteration detects the overlaps,
computes a force proportional to each overlap (pair: overlap along the line of centres; wall:
protrusion along the inward normal) and shifts the particles by it. The shift comes from a damped
pseudo-dynamics with unit masses (MUSEN also equalises the masses of all size fractions): FIRE
(Bitzek et al., PRL 97, 170201, 2006) mixes the velocity towards the force, grows the step while
the motion goes downhill and stops dead (halving the step) when it goes uphill. MUSEN's generator
does the same thing by hand (it keeps 40 % of the previous move, raises its force coefficient
while the moves are small and lowers it when a particle would move more than 0.1 radius); FIRE
is the standard, well-tested form of that idea. Each move is capped at 0.1 radius as in MUSEN.
The loop stops when the largest pair overlap and the largest wall protrusion are both below
``max_overlap``; the result is checked again with a fresh pair search.

Why not a plain Jacobi step ``x += k F``: it is the same algorithm without memory and it does
reproduce the sand counts (with k = 0.1, ~15,000 iterations, ~20 s), but close to jamming it
creeps: for d = 1.8 mm at porosity 0.44 in the 10 x 16 mm cylinder (only 5.6 particle diameters
across, so the walls make this nearly as dense as random close packing gets there) it had not
converged after 200,000 iterations for any of the seeds tried. FIRE with the time step capped at
0.5 (in units where mass = stiffness = 1) converges in a few thousand; with a cap of 1.0 the
step for particles with many contacts exceeds the stability limit, FIRE keeps resetting, and it
often creeps like the Jacobi step. The bond counts do not depend on this cap (checked 0.3-0.7).

Jamming and restarts. In that small cylinder, about 60 % of random placements relax into a
*jammed* state: mechanically stable, net force on every particle ~0, overlaps of 1e-6-1e-5 m
that no number of iterations removes. This is detected (largest net force below 1e-6 times the
largest overlap) and the generator restarts from a fresh random placement drawn from the same
seeded stream (so restarts are reproducible); ``max_iterations`` counts all attempts together.
When every attempt jams the porosity is too low for a random packing in that container and a
RuntimeError says so. The sand case (20 diameters across) converges in one attempt.

What this means for bonds. The relaxation approaches contact from the overlapping side and stops
as soon as the largest overlap is below ``max_overlap``, so particles that end up touching keep
overlaps in (0, max_overlap). About half of the pairs bonded with L_gen^max = 0.7 mm are such
contacts: bond generation must use ``lgen_min = -max_overlap`` (or any small negative value, as
the paper says: "in most cases, minimum distance is set to a negative value"). With
``lgen_min = 0`` most of these contacts are lost.

Kernels take arrays only; the container is passed as an integer code and three numbers.
tests/reference/packing_reference.py ``relax_step_reference`` is the NumPy twin of one iteration (forces + FIRE move).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from .jit import kernel
from .neighbours import find_pairs

__all__ = ["Box", "Cylinder", "Sphere", "fire_state", "generate_packing"]

# Container kinds as the kernels see them (integer code + three float parameters).
_CYLINDER, _BOX, _SPHERE = 0, 1, 2


def _positive(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a positive number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name}: expected a finite value > 0, got {value!r}")
    return v


@dataclass(frozen=True)
class Cylinder:
    """Cylinder with its axis along z, centred at x = y = 0, base at z = 0."""

    diameter: float
    height: float

    def __post_init__(self):
        object.__setattr__(self, "diameter", _positive("diameter", self.diameter))
        object.__setattr__(self, "height", _positive("height", self.height))

    @property
    def volume(self) -> float:
        return math.pi * 0.25 * self.diameter**2 * self.height

    @property
    def inscribed_diameter(self) -> float:
        return min(self.diameter, self.height)

    def protrusion(self, x, r) -> np.ndarray:
        """How far each sphere sticks out of the container (<= 0: inside)."""
        x = np.asarray(x, dtype=np.float64)
        r = np.asarray(r, dtype=np.float64)
        rho = np.hypot(x[:, 0], x[:, 1])
        return np.max(np.stack([rho + r - 0.5 * self.diameter, r - x[:, 2], x[:, 2] + r - self.height]), axis=0)

    def contains(self, x, r, tol=0.0) -> np.ndarray:
        """True for each sphere lying inside the container (to within ``tol``)."""
        return self.protrusion(x, r) <= tol

    def _code(self):
        return _CYLINDER, np.array([0.5 * self.diameter, self.height, 0.0])

    def _sample_centres(self, rng, r):
        # Centres uniform in the cylinder shrunk by each radius, so every sphere starts inside.
        rad = 0.5 * self.diameter - r
        rho = rad * np.sqrt(rng.random(r.size))
        phi = 2.0 * np.pi * rng.random(r.size)
        z = r + (self.height - 2.0 * r) * rng.random(r.size)
        return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


@dataclass(frozen=True)
class Box:
    """Rectangular box with one corner at the origin, edges lx, ly, lz along x, y, z."""

    lx: float
    ly: float
    lz: float

    def __post_init__(self):
        for name in ("lx", "ly", "lz"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))

    @property
    def volume(self) -> float:
        return self.lx * self.ly * self.lz

    @property
    def inscribed_diameter(self) -> float:
        return min(self.lx, self.ly, self.lz)

    def protrusion(self, x, r) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        r = np.asarray(r, dtype=np.float64)
        ell = np.array([self.lx, self.ly, self.lz])
        lo = r[:, None] - x
        hi = x + r[:, None] - ell
        return np.maximum(lo.max(axis=1), hi.max(axis=1))

    def contains(self, x, r, tol=0.0) -> np.ndarray:
        return self.protrusion(x, r) <= tol

    def _code(self):
        return _BOX, np.array([self.lx, self.ly, self.lz])

    def _sample_centres(self, rng, r):
        ell = np.array([self.lx, self.ly, self.lz])
        u = rng.random((r.size, 3))
        return r[:, None] + (ell - 2.0 * r[:, None]) * u


@dataclass(frozen=True)
class Sphere:
    """Sphere of the given diameter centred at the origin."""

    diameter: float

    def __post_init__(self):
        object.__setattr__(self, "diameter", _positive("diameter", self.diameter))

    @property
    def volume(self) -> float:
        return math.pi / 6.0 * self.diameter**3

    @property
    def inscribed_diameter(self) -> float:
        return self.diameter

    def protrusion(self, x, r) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        return np.sqrt(np.sum(x * x, axis=1)) + np.asarray(r, dtype=np.float64) - 0.5 * self.diameter

    def contains(self, x, r, tol=0.0) -> np.ndarray:
        return self.protrusion(x, r) <= tol

    def _code(self):
        return _SPHERE, np.array([0.5 * self.diameter, 0.0, 0.0])

    def _sample_centres(self, rng, r):
        # Uniform in a ball: isotropic direction, radius ~ u^(1/3).
        g = rng.standard_normal((r.size, 3))
        g /= np.linalg.norm(g, axis=1)[:, None]
        rad = (0.5 * self.diameter - r) * np.cbrt(rng.random(r.size))
        return g * rad[:, None]


# --------------------------------------------------------------------------------------------
# Relaxation kernels
# --------------------------------------------------------------------------------------------


@kernel
def _wall_push(kind, gp, x0, x1, x2, ri, out):
    """Inward displacement that removes the wall protrusion of one sphere; returns the protrusion."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    worst = -np.inf
    if kind == 0:
        rho = math.sqrt(x0 * x0 + x1 * x1)
        ov = rho + ri - gp[0]
        worst = ov
        if ov > 0.0 and rho > 0.0:
            out[0] -= ov * x0 / rho
            out[1] -= ov * x1 / rho
        ov = ri - x2
        worst = max(worst, ov)
        if ov > 0.0:
            out[2] += ov
        ov = x2 + ri - gp[1]
        worst = max(worst, ov)
        if ov > 0.0:
            out[2] -= ov
    elif kind == 1:
        for k in range(3):
            xk = x0 if k == 0 else (x1 if k == 1 else x2)
            ov = ri - xk
            worst = max(worst, ov)
            if ov > 0.0:
                out[k] += ov
            ov = xk + ri - gp[k]
            worst = max(worst, ov)
            if ov > 0.0:
                out[k] -= ov
    else:
        rho = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        ov = rho + ri - gp[0]
        worst = ov
        if ov > 0.0 and rho > 0.0:
            out[0] -= ov * x0 / rho
            out[1] -= ov * x1 / rho
            out[2] -= ov * x2 / rho
    return worst


# FIRE settings: Bitzek et al. (2006) defaults except the step cap dt_max (0.5, see the module
# docstring). Time is in units where mass = stiffness = 1, so a step of dt moves a particle by
# about dt^2 times its overlap. Packed as one array for the kernels.
_FIRE_DT0 = 0.1
_FIRE_DT_MAX = 0.5
_FIRE_N_MIN = 5
_FIRE_F_INC = 1.1
_FIRE_F_DEC = 0.5
_FIRE_ALPHA0 = 0.1
_FIRE_F_ALPHA = 0.99
# Largest move per iteration, as a fraction of the particle radius (MUSEN uses the same 0.1).
_STEP_CAP = 0.1
_FIRE = np.array(
    [_FIRE_DT_MAX, _FIRE_N_MIN, _FIRE_F_INC, _FIRE_F_DEC, _FIRE_ALPHA0, _FIRE_F_ALPHA, _STEP_CAP, _FIRE_DT0]
)
# A relaxation whose largest net force is below this fraction of its largest overlap sits in a
# mechanically stable (jammed) state: more iterations will not remove the overlaps.
_JAM_RATIO = 1e-6
# Verlet skin of the relaxation's pair list, as a fraction of the smallest radius.
_SKIN = 0.5


def fire_state():
    """Initial FIRE state ``[dt, alpha, n_positive]`` for the kernel (and its NumPy twin in tests/reference)."""
    return np.array([_FIRE_DT0, _FIRE_ALPHA0, 0.0])


@kernel
def _overlap_forces(x, r, pairs, kind, gp, f):
    """Overlap "forces" (stiffness 1: force = overlap along the normal) at the current positions.

    Returns (max pair overlap, max wall protrusion, max |net force| on a particle).
    """
    n = x.shape[0]
    for i in range(n):
        f[i, 0] = 0.0
        f[i, 1] = 0.0
        f[i, 2] = 0.0
    max_ov = 0.0
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        d0 = x[j, 0] - x[i, 0]
        d1 = x[j, 1] - x[i, 1]
        d2 = x[j, 2] - x[i, 2]
        dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        ov = r[i] + r[j] - dist
        if ov <= 0.0:
            continue
        if ov > max_ov:
            max_ov = ov
        # Coincident centres (probability zero for random input) get pushed apart by the others.
        if dist > 0.0:
            s = ov / dist
            f[i, 0] -= s * d0
            f[i, 1] -= s * d1
            f[i, 2] -= s * d2
            f[j, 0] += s * d0
            f[j, 1] += s * d1
            f[j, 2] += s * d2
    w = np.empty(3)
    max_w = -np.inf
    max_f2 = 0.0
    for i in range(n):
        pr = _wall_push(kind, gp, x[i, 0], x[i, 1], x[i, 2], r[i], w)
        if pr > max_w:
            max_w = pr
        f[i, 0] += w[0]
        f[i, 1] += w[1]
        f[i, 2] += w[2]
        f2 = f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1] + f[i, 2] * f[i, 2]
        if f2 > max_f2:
            max_f2 = f2
    return max_ov, max_w, math.sqrt(max_f2)


@kernel
def _fire_move(x, v, f, r, state, prm):
    """FIRE update of velocities and positions from forces ``f`` (in place; updates ``state``)."""
    n = x.shape[0]
    dt = state[0]
    alpha = state[1]
    npos = state[2]
    dt_max, n_min, f_inc, f_dec, alpha0, f_alpha, cap_frac = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5], prm[6]
    pw = 0.0
    vv = 0.0
    ff = 0.0
    for i in range(n):
        for k in range(3):
            pw += f[i, k] * v[i, k]
            vv += v[i, k] * v[i, k]
            ff += f[i, k] * f[i, k]
    if pw > 0.0:
        # Downhill: steer the velocity towards the force, and speed up after n_min good steps.
        c = alpha * math.sqrt(vv / ff) if ff > 0.0 else 0.0
        for i in range(n):
            for k in range(3):
                v[i, k] = (1.0 - alpha) * v[i, k] + c * f[i, k]
        npos += 1.0
        if npos > n_min:
            dt = min(dt * f_inc, dt_max)
            alpha *= f_alpha
    else:
        # Uphill: stop dead, halve the step, restart the mixing.
        npos = 0.0
        dt *= f_dec
        alpha = alpha0
        for i in range(n):
            for k in range(3):
                v[i, k] = 0.0
    for i in range(n):
        v0 = v[i, 0] + dt * f[i, 0]
        v1 = v[i, 1] + dt * f[i, 1]
        v2 = v[i, 2] + dt * f[i, 2]
        step = dt * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        cap = cap_frac * r[i]
        if step > cap:
            c = cap / step
            v0 *= c
            v1 *= c
            v2 *= c
        v[i, 0] = v0
        v[i, 1] = v1
        v[i, 2] = v2
        x[i, 0] += dt * v0
        x[i, 1] += dt * v1
        x[i, 2] += dt * v2
    state[0] = dt
    state[1] = alpha
    state[2] = npos


@kernel
def _relax_step(x, v, r, pairs, kind, gp, state, prm, tol, f):
    """One relaxation iteration in place: forces at the current positions, then a FIRE move.

    Returns (max pair overlap, max wall protrusion, max |net force|) measured *before* the move;
    when both overlaps are already below ``tol`` nothing moves.
    """
    max_ov, max_w, max_f = _overlap_forces(x, r, pairs, kind, gp, f)
    if max_ov < tol and max_w < tol:
        return max_ov, max_w, max_f
    _fire_move(x, v, f, r, state, prm)
    return max_ov, max_w, max_f


_CONVERGED, _JAMMED, _EXHAUSTED, _REBUILD = 0, 1, 2, 3


@kernel
def _relax_chunk(x, v, f, r, pairs, xb, kind, gp, state, prm, skin, tol, jam_ratio, max_iterations):
    """Relaxation iterations (in place) on one Verlet list. Returns (status, iterations, max_ov, max_w).

    status: 0 converged (both maxima below ``tol``), 1 jammed (net forces vanish while overlaps
    remain), 2 out of iterations, 3 the list must be rebuilt: a particle has moved more than half
    a skin since ``xb`` (the positions at the last build), so an overlapping pair might be missing.
    The rebuild is left to the caller: calling another module's numba kernel from here would
    freeze a copy of it into this module's cache, which numba does not invalidate when the other
    module changes.
    """
    n = x.shape[0]
    half2 = 0.25 * skin * skin
    max_ov = np.inf
    max_w = np.inf
    for it in range(max_iterations):
        worst = 0.0
        for i in range(n):
            e0 = x[i, 0] - xb[i, 0]
            e1 = x[i, 1] - xb[i, 1]
            e2 = x[i, 2] - xb[i, 2]
            e = e0 * e0 + e1 * e1 + e2 * e2
            if e > worst:
                worst = e
        if worst > half2:
            return _REBUILD, it, max_ov, max_w
        max_ov, max_w, max_f = _relax_step(x, v, r, pairs, kind, gp, state, prm, tol, f)
        if max_ov < tol and max_w < tol:
            return _CONVERGED, it + 1, max_ov, max_w
        if max_f < jam_ratio * max(max_ov, max_w):
            return _JAMMED, it + 1, max_ov, max_w
    return _EXHAUSTED, max_iterations, max_ov, max_w


def _relax(x, r, kind, gp, skin, tol, max_iterations):
    """Relax one placement in place; returns (status, iterations, max_ov, max_w), status 0-2."""
    v = np.zeros_like(x)
    f = np.empty_like(x)
    state = fire_state()
    used = 0
    while True:
        pairs = find_pairs(x, r, skin)
        xb = x.copy()
        status, its, max_ov, max_w = _relax_chunk(
            x, v, f, r, pairs, xb, kind, gp, state, _FIRE, skin, tol, _JAM_RATIO, max_iterations - used
        )
        used += its
        if status != _REBUILD:
            return status, used, max_ov, max_w


def generate_packing(
    volume, particle_diameter, porosity, seed, max_overlap=1e-7, size_spread=0.0, max_iterations=200_000
):
    """Random dense packing of spheres in ``volume`` (:class:`Cylinder`, :class:`Box`, :class:`Sphere`).

    Returns positions ``x`` (N, 3) and radii ``r`` (N,), N = round((1 - porosity) V / V_p) with
    V_p the mean particle volume. Reproducible: the same arguments give bit-identical output.
    """
    if not isinstance(volume, (Cylinder, Box, Sphere)):
        raise ValueError(f"volume: expected a Cylinder, Box or Sphere, got {type(volume).__name__}")
    d = _positive("particle_diameter", particle_diameter)
    try:
        phi = float(porosity)
    except (TypeError, ValueError):
        raise ValueError(f"porosity: expected a number in (0, 1), got {porosity!r}") from None
    if not (0.0 < phi < 1.0):
        raise ValueError(f"porosity: expected a value in (0, 1), got {porosity!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
    tol = _positive("max_overlap", max_overlap)
    try:
        spread = float(size_spread)
    except (TypeError, ValueError):
        raise ValueError(f"size_spread: expected a number in [0, 1), got {size_spread!r}") from None
    if not (0.0 <= spread < 1.0):
        raise ValueError(f"size_spread: expected a value in [0, 1), got {size_spread!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, numbers.Integral) or max_iterations < 1:
        raise ValueError(f"max_iterations: expected a positive integer, got {max_iterations!r}")
    d_max = d * (1.0 + spread)
    if d_max >= volume.inscribed_diameter:
        raise ValueError(
            f"particle_diameter: largest particle ({d_max!r} m) does not fit into the volume "
            f"(smallest extent {volume.inscribed_diameter!r} m)"
        )

    # E[d^3] for d uniform in d (1 +- s) is d^3 (1 + s^2).
    vp = math.pi / 6.0 * d**3 * (1.0 + spread * spread)
    n = int(round((1.0 - phi) * volume.volume / vp))
    if n < 1:
        raise ValueError(f"porosity: {porosity!r} with particle_diameter {d!r} m leaves no particle in the volume")

    x, r, _ = _generate(volume, d, spread, n, int(seed), tol, int(max_iterations), phi)
    return x, r


def _generate(volume, d, spread, n, seed, tol, max_iterations, porosity):
    """Placement + relaxation with restarts; returns (x, r, info) with attempt statistics."""
    rng = np.random.default_rng(seed)
    if spread > 0.0:
        r = 0.5 * d * (1.0 + spread * (2.0 * rng.random(n) - 1.0))
    else:
        r = np.full(n, 0.5 * d)
    kind, gp = volume._code()
    skin = _SKIN * float(r.min())
    used = 0
    jammed = 0
    info = {}
    while True:
        # Each attempt draws fresh centres from the same stream, so restarts stay reproducible.
        x = np.ascontiguousarray(volume._sample_centres(rng, r), dtype=np.float64)
        status, its, max_ov, max_w = _relax(x, r, kind, gp, skin, tol, max_iterations - used)
        used += its
        if status == _CONVERGED:
            break
        if status == _JAMMED:
            jammed += 1
        if status == _EXHAUSTED or used >= max_iterations:
            raise RuntimeError(
                f"packing did not converge in {max_iterations} iterations ({jammed} random placements relaxed "
                f"into jammed states; last max overlap {max_ov:.3g} m, max protrusion {max_w:.3g} m, target "
                f"{tol:.3g} m): porosity {porosity!r} is "
                f"probably too low for a random packing of these particles in this volume"
            )
    # Independent check with a fresh pair search (the loop used a Verlet list).
    pairs = find_pairs(x, r, 0.0)
    dist = np.sqrt(np.sum((x[pairs[:, 1]] - x[pairs[:, 0]]) ** 2, axis=1))
    final_ov = float(np.max(r[pairs[:, 0]] + r[pairs[:, 1]] - dist, initial=0.0))
    final_w = float(volume.protrusion(x, r).max())
    if not (final_ov < tol and final_w < tol):
        raise RuntimeError(
            f"internal error: relaxed packing has overlap {final_ov:.3g} m / protrusion "
            f"{final_w:.3g} m above max_overlap {tol:.3g} m"
        )
    info.update(attempts=jammed + 1, jammed=jammed, iterations=used, max_overlap=final_ov, max_protrusion=final_w)
    return x, r, info
