"""Cell-list pair search for spheres: every pair with ``|x_i - x_j| < r_i + r_j + margin``.

Used twice: by the agglomerate generator (overlap relaxation, bond generation) and by the DEM to
rebuild its Verlet list whenever a particle has moved more than half a skin. The second use is
why speed matters (target: a few ms for ~10^4 particles) and why the grid must not assume a
compact specimen: after failure fragments fly away, and a dense grid over their bounding box
would cost memory proportional to its volume, not to N.

Grid. The cell edge is ``h = 2 max(r) + margin`` (plus 1e-9 relative, so that rounding of the
cell coordinates can never put a qualifying pair two cells apart): a pair can only be found in
the same or an adjacent cell. Integer cell coordinates are taken relative to the lower corner of
the bounding box.

* Dense mode (the usual case): when ``nx*ny*nz <= 4 N + 64`` the cell id is the linear index, so
  cells are buckets without collisions and out-of-range neighbours are simply skipped.
* Hashed mode (sparse/large bounding box): the cell coordinates are hashed into a table of
  ``2^k >= 2 N`` buckets. Memory stays O(N) however far particles fly. A bucket may then hold
  particles of several cells (collisions), and two stencil cells may share a bucket; each
  candidate's own cell coordinates are therefore compared with the stencil cell being visited,
  which both rejects collisions and guarantees that a pair is reported once.
* If the extent is absurdly large compared with ``h`` (cell coordinates beyond ~2^40) the cell
  edge is enlarged: a coarser grid is still correct, only slower.

Search. Particles are bucketed by a counting sort (O(N + buckets)) and copied, struct-of-arrays,
into bucket order. Each particle then scans only the "forward" half of its stencil (the rest of
its own cell and 13 of the 26 neighbours), so each pair of cells is visited once; in dense mode
those are 5 contiguous index ranges (three cells along x are consecutive buckets). Found pairs
are (min, max) of the original indices; a counting sort by the first index and an insertion
sort of each (short) row give the lexicographic order in O(P + N). The cost is O(N) for
particles of similar size; a few very large particles make ``h`` large and the search slower
(still correct). Measured on the 11,136-particle sand packing: about 2 ms with a Verlet skin
(see benchmarks/bench_generation.py).
"""

from __future__ import annotations

import numpy as np

from .jit import kernel

__all__ = ["find_pairs"]

_EMPTY = np.empty((0, 2), dtype=np.int64)


def _validate(x, r, margin):
    x = np.asarray(x)
    r = np.asarray(r)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"x: expected an (N, 3) array of positions, got shape {x.shape}")
    if r.ndim != 1 or r.shape[0] != x.shape[0]:
        raise ValueError(f"r: expected an (N,) array of radii matching x (N={x.shape[0]}), got shape {r.shape}")
    x = np.ascontiguousarray(x, dtype=np.float64)
    r = np.ascontiguousarray(r, dtype=np.float64)
    margin = float(margin)
    if not np.isfinite(margin) or margin < 0.0:
        raise ValueError(f"margin: expected a finite value >= 0, got {margin!r}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x: expected finite positions, got NaN or inf")
    if r.size and (not np.all(np.isfinite(r)) or r.min() < 0.0):
        raise ValueError(f"r: expected finite radii >= 0, got min {r.min()!r}")
    return x, r, margin


def find_pairs(x, r, margin) -> np.ndarray:
    """All pairs (i, j), i < j, with ``|x_i - x_j| < r_i + r_j + margin``.

    Returns an (P, 2) int64 array sorted lexicographically. ``x`` is (N, 3), ``r`` is (N,),
    ``margin >= 0`` (e.g. a Verlet skin or the maximum bond-generation gap).
    """
    x, r, margin = _validate(x, r, margin)
    return _find_pairs_kernel(x, r, margin)


@kernel
def _cell_key(ix, iy, iz, nx, ny, nz, dense, mask):
    """Bucket of a cell; -1 for a cell outside a dense grid (it holds no particle)."""
    if dense:
        if ix < 0 or iy < 0 or iz < 0 or ix >= nx or iy >= ny or iz >= nz:
            return -1
        return ix + nx * (iy + ny * iz)
    # Large odd multipliers mix the three coordinates; negatives are fine in two's complement.
    h = (ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791)
    return h & mask


@kernel
def _scan(q0, p, pa, pb, order, start, xs, ys, zs, rs, sx, sy, sz, margin, nx, ny, nz, dense, mask):
    """Pairs of the particles q0, q0+1, ... (bucket order) into pa/pb from index p.

    Half stencil: every pair of cells is visited once (own cell after q, then the 13 "forward"
    neighbours), so no candidate is tested twice and there is no "j > i" branch to mispredict.
    Returns (q, p): q == n when done, otherwise the first particle whose pairs did not fit
    (nothing of it was written; p is where it starts).
    """
    n = xs.shape[0]
    cap = pa.shape[0]
    ranges = np.empty((14, 2), dtype=np.int64)
    for q in range(q0, n):
        a = sx[q]
        b = sy[q]
        c = sz[q]
        nr = 0
        if dense:
            # Dense forward half = 5 contiguous bucket ranges: own cell after q together with
            # cell x+1, row (y+1, z) and rows (y-1..y+1, z+1), each spanning x-1..x+1.
            base = nx * (b + ny * c)
            ranges[0, 0] = q + 1
            ranges[0, 1] = start[base + min(a + 1, nx - 1) + 1]
            nr = 1
            for row in range(4):
                if row == 0:
                    bb = b + 1
                    cc = c
                else:
                    bb = b + row - 2
                    cc = c + 1
                if bb < 0 or bb >= ny or cc >= nz:
                    continue
                base = nx * (bb + ny * cc)
                ranges[nr, 0] = start[base + max(a - 1, 0)]
                ranges[nr, 1] = start[base + min(a + 1, nx - 1) + 1]
                nr += 1
        else:
            for off in range(13, 27):
                k = _cell_key(a + off % 3 - 1, b + (off // 3) % 3 - 1, c + off // 9 - 1, nx, ny, nz, dense, mask)
                ranges[nr, 0] = start[k]
                ranges[nr, 1] = start[k + 1]
                nr += 1
        xq = xs[q]
        yq = ys[q]
        zq = zs[q]
        rq = rs[q] + margin
        p_q = p
        for m in range(nr):
            off = 13 + m
            ox = a + off % 3 - 1
            oy = b + (off // 3) % 3 - 1
            oz = c + off // 9 - 1
            for t in range(ranges[m, 0], ranges[m, 1]):
                if not dense:
                    # Hash collisions and shared buckets: accept only the stencil cell itself,
                    # and in the own cell only the particles after q.
                    if sx[t] != ox or sy[t] != oy or sz[t] != oz:
                        continue
                    if m == 0 and t <= q:
                        continue
                d0 = xs[t] - xq
                d1 = ys[t] - yq
                d2 = zs[t] - zq
                sr = rq + rs[t]
                if d0 * d0 + d1 * d1 + d2 * d2 < sr * sr:
                    if p == cap:
                        return q, p_q
                    i = order[q]
                    j = order[t]
                    pa[p] = min(i, j)
                    pb[p] = max(i, j)
                    p += 1
    return n, p


@kernel
def _find_pairs_kernel(x, r, margin):
    n = x.shape[0]
    if n < 2:
        return np.empty((0, 2), dtype=np.int64)
    rmax = 0.0
    for i in range(n):
        if r[i] > rmax:
            rmax = r[i]
    h = (2.0 * rmax + margin) * (1.0 + 1e-9)
    if h <= 0.0:
        # All radii and margin are zero: the strict inequality d < 0 is never met.
        return np.empty((0, 2), dtype=np.int64)

    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = x[0, k]
        hi[k] = x[0, k]
    for i in range(1, n):
        for k in range(3):
            v = x[i, k]
            if v < lo[k]:
                lo[k] = v
            if v > hi[k]:
                hi[k] = v
    ext = max(hi[0] - lo[0], max(hi[1] - lo[1], hi[2] - lo[2]))
    # Keep integer cell coordinates far from int64 overflow (and from hash degeneracy).
    if ext / h > 2.0**40:
        h = ext / 2.0**40
    inv_h = 1.0 / h

    nx = np.int64((hi[0] - lo[0]) * inv_h) + 1
    ny = np.int64((hi[1] - lo[1]) * inv_h) + 1
    nz = np.int64((hi[2] - lo[2]) * inv_h) + 1
    # Compare in float: the product of three huge counts may overflow int64.
    dense = float(nx) * float(ny) * float(nz) <= 4.0 * n + 64.0
    if dense:
        nbuckets = nx * ny * nz
        mask = np.int64(0)
    else:
        nbuckets = np.int64(1)
        while nbuckets < 2 * n:
            nbuckets *= 2
        mask = nbuckets - 1

    cx = np.empty(n, dtype=np.int64)
    cy = np.empty(n, dtype=np.int64)
    cz = np.empty(n, dtype=np.int64)
    key = np.empty(n, dtype=np.int64)
    start = np.zeros(nbuckets + 1, dtype=np.int64)
    for i in range(n):
        a = np.int64((x[i, 0] - lo[0]) * inv_h)
        b = np.int64((x[i, 1] - lo[1]) * inv_h)
        c = np.int64((x[i, 2] - lo[2]) * inv_h)
        cx[i] = a
        cy[i] = b
        cz[i] = c
        k = _cell_key(a, b, c, nx, ny, nz, dense, mask)
        key[i] = k
        start[k + 1] += 1
    for k in range(nbuckets):
        start[k + 1] += start[k]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        k = key[i]
        order[fill[k]] = i
        fill[k] += 1

    # Struct-of-arrays copies in bucket order: the candidates of a cell (and, in dense mode, of
    # three consecutive cells along x) are contiguous in memory.
    xs = np.empty(n)
    ys = np.empty(n)
    zs = np.empty(n)
    rs = np.empty(n)
    sx = np.empty(n, dtype=np.int64)
    sy = np.empty(n, dtype=np.int64)
    sz = np.empty(n, dtype=np.int64)
    for q in range(n):
        j = order[q]
        xs[q] = x[j, 0]
        ys[q] = x[j, 1]
        zs[q] = x[j, 2]
        rs[q] = r[j]
        sx[q] = cx[j]
        sy[q] = cy[j]
        sz[q] = cz[j]

    cap = 4 * n + 16
    pa = np.empty(cap, dtype=np.int64)
    pb = np.empty(cap, dtype=np.int64)
    q = 0
    p = 0
    while True:
        q, p = _scan(q, p, pa, pb, order, start, xs, ys, zs, rs, sx, sy, sz, margin, nx, ny, nz, dense, mask)
        if q == n:
            break
        # Out of room: grow here, outside the hot loop (rebinding an array inside it makes numba
        # refcount on every iteration, which cost 3x the whole search), then resume at q.
        cap *= 2
        ga = np.empty(cap, dtype=np.int64)
        gb = np.empty(cap, dtype=np.int64)
        ga[:p] = pa[:p]
        gb[:p] = pb[:p]
        pa = ga
        pb = gb

    # Counting sort by first index, then the (short) rows by second index: O(P + N).
    rowstart = np.zeros(n + 1, dtype=np.int64)
    for k in range(p):
        rowstart[pa[k] + 1] += 1
    for i in range(n):
        rowstart[i + 1] += rowstart[i]
    pos = rowstart[:-1].copy()
    out = np.empty((p, 2), dtype=np.int64)
    for k in range(p):
        i = pa[k]
        out[pos[i], 0] = i
        out[pos[i], 1] = pb[k]
        pos[i] += 1
    for i in range(n):
        r0 = rowstart[i]
        for a in range(r0 + 1, rowstart[i + 1]):
            v = out[a, 1]
            c = a - 1
            while c >= r0 and out[c, 1] > v:
                out[c + 1, 1] = out[c, 1]
                c -= 1
            out[c + 1, 1] = v
    return out
