"""Box statistics of the particle codes: how many particles lie in each of n_boxes equal boxes
of the periodic interval [0, L)."""

import numpy as np
from numba import njit


@njit(cache=True)
def box_occupancy(x, length, n_boxes):
    """Counts N_b, b = 0 .. n_boxes - 1, of the positions x (unwrapped, any sign) in the boxes
    [b L / n_boxes, (b + 1) L / n_boxes) of the ring: box floor((x mod L) / L n_boxes), the
    last box also taking a position that rounds to L. One pass, no temporaries (the run loop
    calls it at every record)."""
    counts = np.zeros(n_boxes, dtype=np.int64)
    for k in range(x.shape[0]):
        turns = np.fmod(x[k], length)         # x mod L as numpy's mod (length > 0)
        if turns < 0.0:
            turns += length
        b = int(turns / length * n_boxes)
        counts[min(b, n_boxes - 1)] += 1
    return counts
