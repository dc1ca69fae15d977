"""Plain NumPy twins of icebond.micro.neighbours's kernels, for the tests (moved out of the library: the kernels are the code)."""

import numpy as np

from icebond.micro.neighbours import _EMPTY, _validate


def find_pairs_reference(x, r, margin) -> np.ndarray:
    """Brute-force O(N^2) twin of :func:`find_pairs` (for tests; keep N to a few thousand)."""
    x, r, margin = _validate(x, r, margin)
    n = x.shape[0]
    out = [_EMPTY]
    for i in range(n - 1):
        d = x[i + 1 :] - x[i]
        d2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]
        s = r[i] + r[i + 1 :] + margin
        # Same arithmetic as the kernel (squared distances) so boundary cases agree bit for bit.
        j = np.nonzero(d2 < s * s)[0] + i + 1
        if j.size:
            out.append(np.column_stack([np.full(j.size, i, dtype=np.int64), j.astype(np.int64)]))
    return np.concatenate(out).astype(np.int64, copy=False)
