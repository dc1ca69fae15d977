"""Plain NumPy twins of icebond.micro.packing's kernels, for the tests (moved out of the library: the kernels are the code)."""

import numpy as np

from icebond.micro.packing import _FIRE, Box, Cylinder


def relax_step_reference(x, v, r, pairs, volume, state, tol):
    """NumPy twin of one relaxation iteration (:func:`_relax_step`).

    Returns ``(x, v, state, max_overlap, max_protrusion, max_force)`` as new arrays.
    """
    x = np.array(x, dtype=np.float64)
    v = np.array(v, dtype=np.float64)
    state = np.array(state, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    d = x[j] - x[i]
    dist = np.sqrt(np.sum(d * d, axis=1))
    ov = r[i] + r[j] - dist
    hit = (ov > 0.0) & (dist > 0.0)
    max_ov = float(max(0.0, ov.max(initial=0.0)))
    s = np.where(hit, ov / np.where(dist > 0.0, dist, 1.0), 0.0)[:, None] * d
    f = np.zeros_like(x)
    np.add.at(f, i, -s)
    np.add.at(f, j, s)
    w, prot = _wall_push_reference(volume, x, r)
    f += w
    max_w = float(prot.max())
    max_f = float(np.sqrt(np.sum(f * f, axis=1)).max())
    if max_ov < tol and max_w < tol:
        return x, v, state, max_ov, max_w, max_f
    dt, alpha, npos = state
    dt_max, n_min, f_inc, f_dec, alpha0, f_alpha, cap_frac, _ = _FIRE
    pw = np.sum(f * v)
    if pw > 0.0:
        ff = np.sum(f * f)
        c = alpha * np.sqrt(np.sum(v * v) / ff) if ff > 0.0 else 0.0
        v = (1.0 - alpha) * v + c * f
        npos += 1.0
        if npos > n_min:
            dt = min(dt * f_inc, dt_max)
            alpha *= f_alpha
    else:
        npos, dt, alpha = 0.0, dt * f_dec, alpha0
        v = np.zeros_like(v)
    v = v + dt * f
    step = dt * np.sqrt(np.sum(v * v, axis=1))
    cap = cap_frac * r
    v = np.where((step > cap)[:, None], v * (cap / np.where(step > 0.0, step, 1.0))[:, None], v)
    return x + dt * v, v, np.array([dt, alpha, npos]), max_ov, max_w, max_f


def _wall_push_reference(volume, x, r):
    w = np.zeros_like(x)
    if isinstance(volume, Cylinder):
        rho = np.hypot(x[:, 0], x[:, 1])
        ov = rho + r - 0.5 * volume.diameter
        m = (ov > 0) & (rho > 0)
        w[m, :2] -= (ov[m] / rho[m])[:, None] * x[m, :2]
        lo = r - x[:, 2]
        hi = x[:, 2] + r - volume.height
        w[:, 2] += np.maximum(lo, 0.0) - np.maximum(hi, 0.0)
        prot = np.maximum(ov, np.maximum(lo, hi))
    elif isinstance(volume, Box):
        ell = np.array([volume.lx, volume.ly, volume.lz])
        lo = r[:, None] - x
        hi = x + r[:, None] - ell
        w += np.maximum(lo, 0.0) - np.maximum(hi, 0.0)
        prot = np.maximum(lo.max(axis=1), hi.max(axis=1))
    else:
        rho = np.sqrt(np.sum(x * x, axis=1))
        ov = rho + r - 0.5 * volume.diameter
        m = (ov > 0) & (rho > 0)
        w[m] -= (ov[m] / rho[m])[:, None] * x[m]
        prot = ov
    return w, prot
