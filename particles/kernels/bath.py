"""The Langevin bath of the particle codes: exact Ornstein-Uhlenbeck update over dt,

    v <- v e^{-dt/tau} + sqrt(T_F (1 - e^{-2 dt/tau})) xi,   xi ~ N(0, 1),

with no bath at all for tau = inf."""

import math

from numba import njit


@njit(cache=True)
def ou_coefficients(dt, tau, T_F):
    """(decay, kick) of the exact OU update over dt; (1, 0) for tau = inf."""
    if math.isinf(tau):
        return 1.0, 0.0
    decay = math.exp(-dt / tau)
    return decay, math.sqrt(T_F * (1.0 - decay * decay))
