"""Bond generation: a solid (ice) bond for every pair whose surface gap lies in a window.

As in the paper (Sec. 2.7) and MUSEN's bond generator: a bond joins particles i and j when the
surface gap ``g = |x_i - x_j| - r_i - r_j`` satisfies ``lgen_min <= g <= lgen_max``; its diameter
is ``min(bond_diameter, 2 r_i, 2 r_j)`` so that a bond is never thicker than the smaller sphere.
``lgen_min`` may be negative: the packing generator leaves tiny overlaps (<= its max_overlap),
and a slightly negative lower limit makes sure such touching pairs are bonded too.
"""

from __future__ import annotations

import math

import numpy as np

from .neighbours import _validate, find_pairs

__all__ = ["generate_bonds"]


def _finite(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a finite number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    return v


def generate_bonds(x, r, lgen_min, lgen_max, bond_diameter):
    """Bonds for every pair with surface gap in ``[lgen_min, lgen_max]``.

    Returns ``pairs`` (B, 2) int64 with i < j, sorted lexicographically, and ``diameters`` (B,)
    float64 = ``min(bond_diameter, 2 r_i, 2 r_j)``.
    """
    lo = _finite("lgen_min", lgen_min)
    hi = _finite("lgen_max", lgen_max)
    db = _finite("bond_diameter", bond_diameter)
    if lo > hi:
        raise ValueError(f"lgen_min: expected a value <= lgen_max ({hi!r}), got {lgen_min!r}")
    if db <= 0.0:
        raise ValueError(f"bond_diameter: expected a value > 0, got {bond_diameter!r}")
    x, r, _ = _validate(x, r, 0.0)
    # Candidates from the cell list with a slightly widened margin, so that a gap equal to
    # lgen_max (strict '<' in find_pairs, different rounding) is never lost; the explicit gap
    # test below then decides the closed window [lgen_min, lgen_max].
    hi0 = max(hi, 0.0)
    rmax = float(r.max()) if r.size else 0.0
    cand = find_pairs(x, r, hi0 + 1e-9 * (hi0 + 2.0 * rmax))
    i, j = cand[:, 0], cand[:, 1]
    gap = np.sqrt(np.sum((x[j] - x[i]) ** 2, axis=1)) - r[i] - r[j]
    keep = (gap >= lo) & (gap <= hi)
    pairs = np.ascontiguousarray(cand[keep])
    diam = np.minimum(db, 2.0 * np.minimum(r[pairs[:, 0]], r[pairs[:, 1]]))
    return pairs, diam
