"""Initial conditions for the particle codes beyond the uniform Gaussian gas of the models."""

from __future__ import annotations

import numpy as np

from .models import ParticleParameterError

#: iterations of :func:`density_wave_positions` (safeguarded Newton: quadratic near the root,
#: and where a step is replaced by bisection each halves the bracket, so 60 reach round-off
#: from any start; the fixed count keeps the result a pure function of its inputs)
NEWTON_ITERATIONS = 60


def density_wave_positions(u: np.ndarray, length: float, amplitude: float,
                           mode: int = 1) -> np.ndarray:
    """Positions with density proportional to 1 + A sin(k x), k = 2 pi mode / L, on [0, L].

    Each uniform u in [0, 1) is mapped through the inverse of the cumulative distribution,
    x = F^{-1}(u), F(x) = (x + A (1 - cos k x) / k) / L, by Newton's method from x = u L
    (F' = (1 + A sin k x) / L > 0 for |A| < 1). F is increasing, so sorted u give positions
    in ring order (what the ring MD needs); the map draws nothing, so the caller's generator
    alone sets the sample. The wave's amplitude in the estimator 2 <sin k x> is A in
    expectation.

    Parameters
    ----------
    u : array of uniforms in [0, 1).
    length : ring length L > 0.
    amplitude : A, with |A| < 1 (the density stays positive).
    mode : the wave's mode number m >= 1 (wavelength L / m).

    Returns
    -------
    Positions in [0, L], as float64, in the order of ``u``.
    """
    if not abs(amplitude) < 1.0:
        raise ParticleParameterError(
            f"amplitude = {amplitude!r} is out of range; valid |A| < 1 (positive density)")
    if not (isinstance(mode, (int, np.integer)) and mode >= 1):
        raise ParticleParameterError(f"mode = {mode!r} is invalid; valid: integer >= 1")
    k = 2.0 * np.pi * mode / length
    target = np.asarray(u, dtype=np.float64) * length
    x = target.copy()
    # safeguarded: each root stays bracketed in [lo, hi] (F is increasing), and a Newton step
    # that leaves its bracket is replaced by the bracket's midpoint (near A = +-1 the slope
    # 1 + A sin k x nearly vanishes and plain Newton can jump far off the ring)
    lo = np.zeros_like(x)
    hi = np.full_like(x, float(length))
    for _ in range(NEWTON_ITERATIONS):
        residual = x + amplitude / k * (1 - np.cos(k * x)) - target
        lo = np.where(residual < 0.0, x, lo)
        hi = np.where(residual > 0.0, x, hi)
        x = x - residual / (1 + amplitude * np.sin(k * x))
        outside = ~((x >= lo) & (x <= hi))
        x = np.where(outside, 0.5 * (lo + hi), x)
    return x
