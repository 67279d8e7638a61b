"""Homogeneous (mean-field) DSMC in d = 2 or 3 velocity dimensions, with the random-direction
rule of the paper's 2D model or hard spheres (disks), driven by the Ornstein-Uhlenbeck bath or
cooling freely with rescaling: the molecular-chaos reference of :mod:`kinetic.isotropic`.

Every step of length dt: the exact OU update of every velocity component (the bath; none at
tau = inf); then every particle i attempts, with probability p = (N - 1) Lambda n dt g_max /
(2 N), a collision with a uniformly chosen other particle, accepted with probability
|g| / g_max. Each pair then collides at the rate Lambda n |g| / N: the loss term
Lambda f(v) int |v - w| f(w) dw of the Boltzmann equation with the pair rate Lambda |g|, for
any N, in the limit dt -> 0 (O(dt) from the splitting of bath and collisions).

Rules (V the centre of mass, g = v_i - v_j; both keep V):
* random-direction: v_i' - v_j' = r |g| e, e uniform on the unit sphere; energy loss
  (1 - r^2) g^2 / 4;
* hard-spheres: g' = g - (1 + r)(g . s) s with the impact direction s of density proportional
  to g . s >= 0. In d = 3 this is g' = (1 - r)/2 g + (1 + r)/2 |g| w with w uniform on the
  sphere (elastic hard spheres scatter isotropically); in d = 2, s at the angle
  asin(2u - 1) from g (u uniform). Energy loss (1 - r^2)(g . s)^2 / 4.

``rescale`` (tau = inf): after every step the velocities are dilated about their mean back to
<|v - u|^2> = d T_F. For these rules a dilation only changes the time unit, so the run samples
the scaled cooling state at a fixed ratio of the step to the collision time, and the energy it
restores is the dissipation.
"""

import math

import numpy as np
from numba import njit

from .dsmc import _bath_pass
from .rng import fill_uniform, seed_state, standard_normal, uniform

RANDOM_DIRECTION = 0
HARD_SPHERES = 1
RULE_CODES = {"random-direction": RANDOM_DIRECTION, "hard-spheres": HARD_SPHERES}


@njit(inline="always")
def _unit_vector(dim, state, e):
    """A uniform random unit vector of ``dim`` = 2 or 3 components into ``e``."""
    if dim == 2:
        phi = 2.0 * math.pi * uniform(state)
        e[0] = math.cos(phi)
        e[1] = math.sin(phi)
        return
    z = 2.0 * uniform(state) - 1.0
    phi = 2.0 * math.pi * uniform(state)
    s = math.sqrt(max(0.0, 1.0 - z * z))
    e[0] = s * math.cos(phi)
    e[1] = s * math.sin(phi)
    e[2] = z


@njit(inline="always")
def _collide(v, i, j, r, rule, state, e, g):
    """Collide the pair (i, j) by the rule; returns the kinetic energy lost."""
    dim = v.shape[1]
    g2 = 0.0
    for d in range(dim):
        g[d] = v[i, d] - v[j, d]
        g2 += g[d] * g[d]
    gn = math.sqrt(g2)
    if gn == 0.0:
        return 0.0
    before = 0.0
    for d in range(dim):
        before += v[i, d] ** 2 + v[j, d] ** 2
    if rule == RANDOM_DIRECTION:
        _unit_vector(dim, state, e)
        for d in range(dim):
            c = 0.5 * (v[i, d] + v[j, d])
            v[i, d] = c + 0.5 * r * gn * e[d]
            v[j, d] = c - 0.5 * r * gn * e[d]
    elif dim == 3:
        _unit_vector(dim, state, e)
        for d in range(dim):
            c = 0.5 * (v[i, d] + v[j, d])
            half = 0.25 * (1.0 - r) * g[d] + 0.25 * (1.0 + r) * gn * e[d]
            v[i, d] = c + half
            v[j, d] = c - half
    else:
        chi = math.asin(2.0 * uniform(state) - 1.0)
        cx, cy = g[0] / gn, g[1] / gn
        sx = cx * math.cos(chi) - cy * math.sin(chi)
        sy = cx * math.sin(chi) + cy * math.cos(chi)
        gs = g[0] * sx + g[1] * sy
        for d, sd in ((0, sx), (1, sy)):
            c = 0.5 * (v[i, d] + v[j, d])
            half = 0.5 * (g[d] - (1.0 + r) * gs * sd)
            v[i, d] = c + half
            v[j, d] = c - half
    after = 0.0
    for d in range(dim):
        after += v[i, d] ** 2 + v[j, d] ** 2
    return 0.5 * (before - after)


@njit(cache=True)
def rescale_isotropic(v, T_F):
    """Dilate the velocities about their mean back to <|v - u|^2> = d T_F."""
    n, dim = v.shape
    var = 0.0
    mean = np.zeros(dim)
    for d in range(dim):
        for k in range(n):
            mean[d] += v[k, d]
        mean[d] /= n
        for k in range(n):
            var += (v[k, d] - mean[d]) ** 2
    var /= n * dim
    if var > 0.0:
        lam = math.sqrt(T_F / var)
        for d in range(dim):
            for k in range(n):
                v[k, d] = mean[d] + lam * (v[k, d] - mean[d])


@njit(cache=True)
def dsmc_isotropic_chunk(v, density, r, Lambda, rule, tau, T_F, dt, n_steps, seed, stats,
                         records, rescale):
    """``n_steps`` steps of the module's process on ``v`` (shape (N, d)). stats: [0]
    collisions, [1] energy dissipated, [3] attempts whose probability exceeded 1 (the chunk
    stops at that step, [5] its index), [4] the largest probability, [6] accepted pairs faster
    than the step's g_max bound. records[s] after step s: sum |v - u|^2, sum |v - u|^4, and
    the numbers of particles beyond 3 and 4 thermal speeds sqrt(<|v - u|^2> / d); u is the
    sample mean in free cooling (it is conserved) and 0 with the bath (its ensemble mean)."""
    state = seed_state(seed)
    n, dim = v.shape
    dummy = np.zeros((1, dim))
    spread = np.zeros(dim)
    noise = np.empty(n)
    draws = np.empty(n)
    e = np.empty(3)
    g = np.empty(3)
    for step in range(n_steps):
        if tau < math.inf:
            _bath_pass(dummy, v, dt, tau, T_F, False, state, spread, noise)
        else:
            for d in range(dim):
                lo, hi = np.inf, -np.inf
                for k in range(n):
                    lo = min(lo, v[k, d])
                    hi = max(hi, v[k, d])
                spread[d] = hi - lo
        g_max = 0.0
        for d in range(dim):
            g_max += spread[d] ** 2
        g_max = math.sqrt(g_max)
        p = (n - 1) * Lambda * density * dt * g_max / (2.0 * n)
        if p > stats[4]:
            stats[4] = p
        if p > 1.0:
            stats[3] += 1.0
            stats[5] = step
            return
        fill_uniform(state, draws)
        for i in range(n):
            if draws[i] >= p:
                continue
            j = int(uniform(state) * (n - 1))
            j += j >= i
            gij = 0.0
            for d in range(dim):
                gij += (v[i, d] - v[j, d]) ** 2
            gij = math.sqrt(gij)
            if gij > g_max:
                stats[6] += 1.0
            if uniform(state) * g_max >= gij:
                continue
            stats[0] += 1.0
            stats[1] += _collide(v, i, j, r, rule, state, e, g)
        if rescale:
            rescale_isotropic(v, T_F)
        mean = np.zeros(dim)           # with a bath the mean is 0 (the sample mean of a
        if tau == math.inf:            # snapshot would bias T low by 1/N); without, conserved
            for d in range(dim):
                for k in range(n):
                    mean[d] += v[k, d]
                mean[d] /= n
        s2 = 0.0
        s4 = 0.0
        for k in range(n):
            c2 = 0.0
            for d in range(dim):
                c2 += (v[k, d] - mean[d]) ** 2
            s2 += c2
            s4 += c2 * c2
        T = s2 / (n * dim)
        beyond3 = 0.0
        beyond4 = 0.0
        for k in range(n):
            c2 = 0.0
            for d in range(dim):
                c2 += (v[k, d] - mean[d]) ** 2
            beyond3 += c2 > 9.0 * T
            beyond4 += c2 > 16.0 * T
        records[step, 0] = s2
        records[step, 1] = s4
        records[step, 2] = beyond3
        records[step, 3] = beyond4


@njit(cache=True)
def maxwellian_velocities(n, dim, T, seed):
    """n velocities of the Maxwellian at temperature T (the start of a run)."""
    state = seed_state(seed)
    v = np.empty((n, dim))
    for k in range(n):
        for d in range(dim):
            v[k, d] = math.sqrt(T) * standard_normal(state)
    return v


