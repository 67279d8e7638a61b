"""Pair counts of ring positions within given distances (the correlation integral's kernel)."""

import numpy as np
from numba import njit


@njit(cache=True)
def ring_pair_counts(x, length, radii):
    """counts[k]: the pairs of the sorted positions ``x`` (ascending, in [0, length)) whose
    minimum-image distance on the ring is at most radii[k] (ascending, each below length / 2).
    Every pair is counted once, from the particle behind it, at its forward gap: j follows i
    around the ring and x_j (+ length past the seam) <= x_i + R. Cost: the pairs within the
    largest radius, each placed by a binary search over the radii."""
    n = x.shape[0]
    nr = radii.shape[0]
    first = np.zeros(nr, dtype=np.int64)      # pairs whose smallest enclosing radius is k
    if nr == 0:
        return first.astype(np.float64)
    rmax = radii[nr - 1]
    for i in range(n):
        xi = x[i]
        for step in range(1, n):
            j = i + step
            xj = x[j] if j < n else x[j - n] + length
            if xj > xi + rmax:
                break
            lo, hi = 0, nr - 1                # the smallest k with xj <= xi + radii[k]
            while lo < hi:
                mid = (lo + hi) // 2
                if xj <= xi + radii[mid]:
                    hi = mid
                else:
                    lo = mid + 1
            first[lo] += 1
    return np.cumsum(first).astype(np.float64)
