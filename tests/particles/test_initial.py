"""The density-wave initial condition: the inverse of its CDF, and the wave it draws."""

import math

import numpy as np
import pytest

from particles.initial import density_wave_positions
from particles.models import ParticleParameterError


@pytest.mark.parametrize("amplitude, mode", [(0.1, 1), (-0.6, 3), (0.95, 2)])
def test_positions_invert_the_cdf_and_keep_ring_order(amplitude, mode):
    L = 40.0
    u = np.sort(np.random.default_rng(1).uniform(0.0, 1.0, 20000))
    x = density_wave_positions(u, L, amplitude, mode)
    k = 2 * math.pi * mode / L
    cdf = (x + amplitude * (1 - np.cos(k * x)) / k) / L
    assert np.max(np.abs(cdf - u)) < 1e-13            # Newton's fixed point, at round-off
    assert np.all(np.diff(x) >= 0.0)                  # sorted u -> ring order
    assert x.min() >= 0.0 and x.max() <= L


def test_the_drawn_wave_has_the_asked_amplitude():
    # 2 <sin k x> estimates A with variance (2 - A^2) / N for N independent positions
    n, A, L = 400000, 0.3, 100.0
    x = density_wave_positions(np.random.default_rng(7).uniform(0.0, 1.0, n), L, A, mode=2)
    estimate = 2 * np.sin(2 * 2 * math.pi / L * x).mean()
    assert abs(estimate - A) < 5 * math.sqrt((2 - A * A) / n)


@pytest.mark.parametrize("amplitude, mode", [(1.0, 1), (-1.5, 1), (float("nan"), 1),
                                             (0.1, 0), (0.1, 1.5)])
def test_bad_wave_is_refused(amplitude, mode):
    with pytest.raises(ParticleParameterError):
        density_wave_positions(np.array([0.5]), 10.0, amplitude, mode)
