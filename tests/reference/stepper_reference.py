"""Plain NumPy twins of icebond.micro.stepper's kernels, for the tests (moved out of the library: the kernels are the code)."""

import numpy as np


def leapfrog_reference(x, v, w, f, t, roll, mass, inertia, gravity, dt, n_local, x_ref):
    """NumPy twin of :func:`leapfrog`."""
    s = slice(0, n_local)
    v[s] += f[s] / mass[s, None] * dt + np.asarray(gravity) * dt
    x[s] += v[s] * dt
    w[s] += t[s] / inertia[s, None] * dt
    wm = np.linalg.norm(w[s], axis=1)
    stop = roll[s] * dt / inertia[s]
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(wm <= stop, 0.0, 1.0 - stop / wm)
    w[s] *= np.where(roll[s] > 0, scale, 1.0)[:, None]
    d = np.sum((x[s] - x_ref[s]) ** 2, axis=1)
    sp = np.sum(v[s] ** 2, axis=1)
    return (float(np.max(d)) if n_local else 0.0), (float(np.max(sp)) if n_local else 0.0)
