"""The hcs_instability group's helpers: the onset crossing and the onset modes."""

import math

import numpy as np

from validation.groups.hcs_instability import first_crossing, onset_modes


def test_first_crossing_interpolates_and_says_never():
    s = np.array([0.0, 1.0, 2.0, 3.0])
    y = np.array([1.0, 2.0, 6.0, 3.0])
    assert first_crossing(s, y, 4.0) == 1.5           # between s = 1 and 2, linear
    assert first_crossing(s, y, 1.0) == 0.0
    assert math.isnan(first_crossing(s, y, 7.0))


def test_onset_modes_span_the_band():
    modes = onset_modes(2000, [0.03, 0.15], 8)
    k = 2 * math.pi * np.asarray(modes) / 2000
    assert len(modes) == 8 and modes == sorted(set(modes))
    assert abs(k[0] - 0.03) < 2 * math.pi / 2000 and abs(k[-1] - 0.15) < 2 * math.pi / 2000
