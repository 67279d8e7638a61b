"""The inelastic collision integral of an isotropic state in d = 2 or 3 velocity dimensions, on
a grid of speeds, exactly conservative in mass and energy and positive.

Discretisation
--------------
The state is the mass m_k at the speed nodes v_k = k h, k = 0..N (sum_k m_k = n: P normalised
to the number density; a node's mass is the number of particles per unit volume whose speed
is near v_k, spread uniformly over the directions, with the hat of the node linear in v^2).
Two particles of speeds a = v_i and b = v_j meet at the angle theta between their velocities,
distributed as sin^(d-2) theta on [0, pi], and collide at the pair rate Lambda |g|,
g^2 = a^2 + b^2 - 2 a b cos theta. With V the centre of mass,
|V|^2 = (a^2 + b^2 + 2 a b cos theta) / 4, and V . g = (a^2 - b^2) / 2:

    random-direction (the paper's 2D rule, v_i' - v_j' = r |g| e, e uniform on the sphere):
        v_i,j' = V +- (r |g| / 2) e;
    hard-spheres (g' = g - (1 + r)(g . s) s, the impact direction s weighted by g . s >= 0
    within the total rate Lambda |g|), written as the elastic scattering plus a shift,
        v_i,j' = V +- (c g + rho |g| w),   c = (1 - r) / 4,  rho = (1 + r) / 4,
    with w the elastic post-collision direction: uniform on the sphere in d = 3 (elastic hard
    spheres scatter isotropically), at the angle chi from g with density sin(chi / 2) / 4 in
    d = 2.

So a particle's post-collision energy is x = M + R u, u the cosine between w (or e) and
V +- c g, with M = |V +- c g|^2 + rho^2 g^2 and R = 2 rho |g| |V +- c g| (random direction:
c = 0, rho = r / 2). u is uniform in d = 3 and arcsine-distributed for the random direction in
d = 2, and this innermost integral is done exactly (:func:`_place`); the hard disks' chi by a
Gauss rule (``chi``). theta by a Gauss rule per pair (:func:`_theta_rule`), refined on the
windows of theta where a particle can be left at rest: the low speeds are reached only there,
and a rule blind to the windows starves the nodes near v = 0.

Each particle's post-collision distribution goes to the nodes with weights linear in v^2, so
mass and energy are placed exactly and every weight is in [0, 1]. The linear placement spreads
an energy over two nodes, which adds to the v^4 moment; a share of each distribution is placed
at its mean to compensate, so that v^4 is placed exactly too (:func:`_beta`). So on the grid,
for every state m >= 0,

    sum_k Q_k = 0,    sum_k v_k^2 Q_k = -(energy dissipated at the quadrature nodes) <= 0,

exactly (to round-off), and the gain is non-negative. A collision at a quadrature node that
would send either particle beyond v_N is left out whole, from the gain and the loss (so the
conservation stays exact); its rate is returned in ``lost``.

Tables: ``gain[i, j, k]`` is the rate at which a particle at node i that meets one at node j is
sent to node k, ``rate[i, j]`` the accepted pair rate and ``lost[i, j]`` the rate left out
(per unit m_i m_j), so that

    Q_k = sum_ij m_i m_j gain[i, j, k] - m_k sum_j rate[k, j] m_j.

Conventions: Lambda = 1 in the tables (the operator multiplies); fastmath is off.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

RANDOM_DIRECTION = 0
HARD_SPHERES = 1
RULE_CODES = {"random-direction": RANDOM_DIRECTION, "hard-spheres": HARD_SPHERES}
#: a window of the theta rule extends while the particle's lowest speed is below this many cells
WINDOW_CELLS = 6.0


@njit(cache=True)
def _place(e, s2, weight, out, i, j):
    """Add ``weight`` at the energy s2 to out[i, j, :] on the nodes around it, linear in v^2."""
    n = e.shape[0]
    h = math.sqrt(e[1])
    k = int(math.sqrt(s2) / h)
    if k >= n - 1:
        k = n - 2
    while k > 0 and e[k] > s2:
        k -= 1
    while k < n - 2 and e[k + 1] < s2:
        k += 1
    t = (s2 - e[k]) / (e[k + 1] - e[k])
    if t < 0.0:
        t = 0.0
    elif t > 1.0:
        t = 1.0
    out[i, j, k] += weight * (1.0 - t)
    out[i, j, k + 1] += weight * t


UNIFORM = 0
ARCSINE = 1
TWO_POINT = 2        # u = -1 or +1, each with probability 1/2


@njit(cache=True)
def _cell(e, x):
    """The interval k of the node energies with e_k <= x < e_k+1 (clipped to the grid)."""
    n = e.shape[0]
    h = math.sqrt(e[1])
    k = int(math.sqrt(max(x, 0.0)) / h)
    if k >= n - 1:
        k = n - 2
    while k > 0 and e[k] > x:
        k -= 1
    while k < n - 2 and e[k + 1] < x:
        k += 1
    return k


@njit(cache=True)
def _moments(kind, u):
    """Antiderivatives of p(u), u p(u), u^2 p(u) for the uniform (1/2) and arcsine
    (1/(pi sqrt(1 - u^2))) densities on [-1, 1]."""
    if kind == UNIFORM:
        return 0.5 * u, 0.25 * u * u, u * u * u / 6.0
    a = math.asin(min(1.0, max(-1.0, u)))
    s = math.sqrt(max(0.0, 1.0 - u * u))
    return a / math.pi, -s / math.pi, (a - u * s) / (2.0 * math.pi)


@njit(cache=True)
def _spread(e, M, R, kind):
    """<(e_k+1 - x)(x - e_k)> of x = M + R u, u ~ kind (R = 0: the atom at M): the e^2 excess
    of the linear placement."""
    if R <= 1e-300 or kind == TWO_POINT:
        k = _cell(e, M - R)
        lo = max((e[k + 1] - M + R) * (M - R - e[k]), 0.0)
        k = _cell(e, M + R)
        return 0.5 * (lo + max((e[k + 1] - M - R) * (M + R - e[k]), 0.0))
    total = 0.0
    k0 = _cell(e, M - R)
    lo = max(-1.0, (e[k0] - M) / R)
    b0, b1, b2 = _moments(kind, lo)
    for k in range(k0, _cell(e, M + R) + 1):
        hi = min(1.0, (e[k + 1] - M) / R)
        if hi <= lo:
            continue
        a0, a1, a2 = _moments(kind, hi)     # each boundary's antiderivatives once
        c0 = (e[k + 1] - M) * (M - e[k])
        c1 = R * ((e[k + 1] - M) - (M - e[k]))
        total += c0 * (a0 - b0) + c1 * (a1 - b1) - R * R * (a2 - b2)
        lo, b0, b1, b2 = hi, a0, a1, a2
    return max(total, 0.0)


@njit(cache=True)
def _place(e, M, R, kind, weight, out, i, j):
    """Add ``weight`` times the distribution of x = M + R u (u ~ kind; R = 0 an atom) to
    out[i, j, :], each x on its two nodes with weights linear in v^2 (mass and energy exact)."""
    if R <= 1e-300 or kind == TWO_POINT:
        for x in (M - R, M + R):
            k = _cell(e, x)
            t = min(1.0, max(0.0, (x - e[k]) / (e[k + 1] - e[k])))
            out[i, j, k] += 0.5 * weight * (1.0 - t)
            out[i, j, k + 1] += 0.5 * weight * t
        return
    k0 = _cell(e, M - R)
    lo = max(-1.0, (e[k0] - M) / R)
    b0, b1, _ = _moments(kind, lo)
    for k in range(k0, _cell(e, M + R) + 1):
        hi = min(1.0, (e[k + 1] - M) / R)
        if hi <= lo:
            continue
        a0, a1, _ = _moments(kind, hi)
        p0 = a0 - b0
        up = ((M - e[k]) * p0 + R * (a1 - b1)) / (e[k + 1] - e[k])
        out[i, j, k] += weight * (p0 - up)
        out[i, j, k + 1] += weight * up
        lo, b0, b1 = hi, a0, a1


@njit(cache=True)
def _beta(e, M, R, kind):
    """The share of a particle's post-collision distribution x = M + R u (u ~ kind) to place
    at its mean so that the placed v^4 moment is exact: placing linearly spreads each energy
    over two nodes, which adds B = <(e_k+1 - x)(x - e_k)>; an atom at M adds B_M, so
    (1 - beta)(var + B) + beta B_M = var gives beta = B / (var + B - B_M) (1 when var < B_M:
    the excess is then the mean's own spread)."""
    u2 = 1.0 / 3.0 if kind == UNIFORM else (0.5 if kind == ARCSINE else 1.0)
    var = R * R * u2
    if var <= 0.0:
        return 1.0
    at_mean = _spread(e, M, 0.0, kind)
    if var < at_mean:
        return 1.0
    spread = _spread(e, M, R, kind)
    return spread / (var + spread - at_mean) if spread > 0.0 else 0.0


@njit(cache=True)
def _place_particle(e, M, R, kind, w, gain, i, j):
    """Place one particle's post-collision distribution, with the v^4 compensation of
    :func:`_beta`: mass, energy and v^4 exact, the support kept, every weight >= 0."""
    R = min(R, M)                          # x >= 0 (round-off)
    beta = _beta(e, M, R, kind)
    if beta < 1.0:
        _place(e, M, R, kind, (1.0 - beta) * w, gain, i, j)
    if beta > 0.0:
        _place(e, M, 0.0, kind, beta * w, gain, i, j)


@njit(cache=True)
def _place_atoms(e, x, w, count, weight, gain, i, j):
    """Place a particle's post-collision energies x[p] (weights w[p], summing to 1) times
    ``weight``, with the v^4 compensation of :func:`_beta` for the whole set."""
    M = 0.0
    for p in range(count):
        M += w[p] * x[p]
    var = 0.0
    spread = 0.0
    for p in range(count):
        var += w[p] * (x[p] - M) ** 2
        spread += w[p] * _spread(e, x[p], 0.0, UNIFORM)
    at_mean = _spread(e, M, 0.0, UNIFORM)
    beta = 1.0
    if var >= at_mean and var > 0.0:
        beta = spread / (var + spread - at_mean) if spread > 0.0 else 0.0
    for p in range(count):
        _place(e, max(x[p], 0.0), 0.0, UNIFORM, (1.0 - beta) * w[p] * weight, gain, i, j)
    _place(e, M, 0.0, UNIFORM, beta * weight, gain, i, j)


@njit(cache=True)
def _rest_cosine(a, b, r, c, rho, rule):
    """cos theta at which the particle of speed a, meeting one of speed b, can be left at rest
    (the bottom of its post-collision speeds, | |V + c g| - rho |g| |, is zero; random
    direction: c = 0, rho = r / 2); 2.0 when there is none."""
    if a <= 0.0 or b <= 0.0:
        return 2.0
    s2 = a * a + b * b
    if rule == RANDOM_DIRECTION:
        ct = -s2 * (1.0 - r * r) / (2.0 * a * b * (1.0 + r * r))
    else:
        k = c * c - rho * rho
        den = 0.5 * a * b - 2.0 * a * b * k
        if den == 0.0:
            return 2.0
        ct = -(0.25 * s2 + c * (a * a - b * b) + k * s2) / den
    return ct if -1.0 < ct < 1.0 else 2.0


@njit(cache=True)
def _bottom(a, b, ct, c, rho):
    """The lowest post-collision speed of the particle of speed a: | |V + c g| - rho |g| |."""
    g2 = max(a * a + b * b - 2.0 * a * b * ct, 0.0)
    V2 = 0.25 * (a * a + b * b + 2.0 * a * b * ct)
    U = max(V2 + c * (a * a - b * b) + c * c * g2, 0.0)
    return abs(math.sqrt(U) - rho * math.sqrt(g2))


@njit(cache=True)
def _theta_rule(a, b, r, rule, dim, h, xb, wb, xw, ww, nodes, weights):
    """Gauss nodes and weights in theta for the pair (a, b), with the density sin^(d-2) theta
    normalised: ``xb, wb`` on [-1, 1] spread over [0, pi] (by length), and ``xw, ww`` on a
    window around each angle at which a particle can be left at rest, wide enough that its
    lowest speed stays below WINDOW_CELLS cells there (the low speeds are reached only in that
    window, and a rule blind to it starves the nodes near v = 0). Returns the node count."""
    if rule == RANDOM_DIRECTION:
        cs = (0.0, 0.0)
        rhos = (0.5 * r, 0.5 * r)
    else:
        cs = (0.25 * (1.0 - r), -0.25 * (1.0 - r))
        rhos = (0.25 * (1.0 + r), 0.25 * (1.0 + r))
    lo = np.empty(2)
    hi = np.empty(2)
    nwin = 0
    for q in range(1 if rule == RANDOM_DIRECTION else 2):
        ct = _rest_cosine(a, b, r, cs[q], rhos[q], rule)
        if ct > 1.0:
            continue
        t0 = math.acos(ct)
        eps = 1e-6
        # the lowest speed is |.| of a smooth function through zero at t0: its slope there
        slope = 0.5 * (_bottom(a, b, math.cos(min(t0 + eps, math.pi)), cs[q], rhos[q]) +
                       _bottom(a, b, math.cos(max(t0 - eps, 0.0)), cs[q], rhos[q])) / eps
        half = min(0.3, WINDOW_CELLS * h / slope) if slope > 0.0 else 0.3
        lo[nwin] = max(0.0, t0 - half)
        hi[nwin] = min(math.pi, t0 + half)
        nwin += 1
    if nwin == 2 and lo[1] < lo[0]:
        lo[0], lo[1] = lo[1], lo[0]
        hi[0], hi[1] = hi[1], hi[0]
    if nwin == 2 and lo[1] <= hi[0]:                      # overlapping windows: one
        hi[0] = max(hi[0], hi[1])
        nwin = 1
    count = 0
    start = 0.0
    for q in range(nwin + 1):
        stop = lo[q] if q < nwin else math.pi
        if stop > start:                                   # the base rule on [start, stop]
            count = _gauss_into(start, stop, xb, wb, dim, nodes, weights, count)
        if q < nwin:
            count = _gauss_into(lo[q], hi[q], xw, ww, dim, nodes, weights, count)
            start = hi[q]
    total = 0.0
    for p in range(count):
        total += weights[p]
    for p in range(count):
        weights[p] /= total
    return count


@njit(cache=True)
def _gauss_into(lo, hi, x, w, dim, nodes, weights, count):
    """Append the Gauss-Legendre rule (x, w on [-1, 1]) mapped to [lo, hi], with the density
    sin^(d-2) theta."""
    for p in range(x.shape[0]):
        t = lo + (hi - lo) * 0.5 * (x[p] + 1.0)
        nodes[count] = t
        weights[count] = w[p] * 0.5 * (hi - lo) * (math.sin(t) if dim == 3 else 1.0)
        count += 1
    return count


@njit(cache=True)
def _legendre(n):
    """Gauss-Legendre nodes and weights on [-1, 1] (Newton on P_n from Chebyshev guesses)."""
    x = np.empty(n)
    w = np.empty(n)
    for i in range(n):
        z = math.cos(math.pi * (i + 0.75) / (n + 0.5))
        for _ in range(100):
            p1 = 1.0
            p2 = 0.0
            for k in range(1, n + 1):
                p3 = p2
                p2 = p1
                p1 = ((2.0 * k - 1.0) * z * p2 - (k - 1.0) * p3) / k
            dp = n * (z * p1 - p2) / (z * z - 1.0)
            dz = p1 / dp
            z -= dz
            if abs(dz) < 1e-15:
                break
        x[i] = z
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp)
    return x, w


@njit(cache=True)
def collision_tables(v, dim, rule, r, n_theta, n_window, chi, w_chi):
    """``(gain, rate, lost)`` of the module docstring on the speed nodes ``v``.

    The angle theta between the two velocities is integrated per pair by :func:`_theta_rule`
    (``n_theta`` Gauss nodes over [0, pi], ``n_window`` more on each window where a particle
    can be left at rest); ``chi, w_chi``: hard disks (d = 2) only, the nodes of the elastic
    scattering angle on (0, 2 pi) with its density sin(chi / 2) / 4.
    """
    n = v.shape[0]
    gain = np.zeros((n, n, n))
    rate = np.zeros((n, n))
    lost = np.zeros((n, n))
    e = v * v
    vmax2 = e[n - 1]
    h = v[1]
    kind = UNIFORM if dim == 3 else ARCSINE
    nchi = chi.shape[0]
    xi = np.empty(max(nchi, 1))
    xj = np.empty(max(nchi, 1))
    c = 0.25 * (1.0 - r)
    rho = 0.25 * (1.0 + r)
    xb, wb = _legendre(n_theta)
    xw, ww = _legendre(n_window)
    theta = np.empty(3 * n_theta + 2 * n_window)
    w_theta = np.empty(3 * n_theta + 2 * n_window)
    for i in range(n):
        a = v[i]
        for j in range(i + 1):
            b = v[j]
            Vg = 0.5 * (a * a - b * b)                    # V . g
            nt = _theta_rule(a, b, r, rule, dim, h, xb, wb, xw, ww, theta, w_theta)
            for it in range(nt):
                ct = math.cos(theta[it])
                g2 = a * a + b * b - 2.0 * a * b * ct
                if g2 <= 0.0:
                    continue
                g = math.sqrt(g2)
                V2 = max(0.25 * (a * a + b * b + 2.0 * a * b * ct), 0.0)
                w = w_theta[it] * g
                if rule == RANDOM_DIRECTION:              # v' = V +- (r g / 2) e
                    Mi = V2 + 0.25 * r * r * g2
                    Mj = Mi
                    Ri = r * g * math.sqrt(V2)
                    Rj = Ri
                else:                                     # v' = V +- (c g + rho |g| omega)
                    Ui = max(V2 + 2.0 * c * Vg + c * c * g2, 0.0)     # |V + c g|^2
                    Uj = max(V2 - 2.0 * c * Vg + c * c * g2, 0.0)     # |V - c g|^2
                    Mi = Ui + rho * rho * g2
                    Mj = Uj + rho * rho * g2
                    Ri = 2.0 * rho * g * math.sqrt(Ui)
                    Rj = 2.0 * rho * g * math.sqrt(Uj)
                if Mi + Ri > vmax2 or Mj + Rj > vmax2:
                    lost[i, j] += w
                    continue
                rate[i, j] += w
                if rule == RANDOM_DIRECTION or dim == 3:
                    _place_particle(e, Mi, Ri, kind, w, gain, i, j)
                    if j != i:
                        _place_particle(e, Mj, Rj, kind, w, gain, j, i)
                    continue
                # hard disks: omega at the scattering angle chi from g, density sin(chi/2)/4;
                # the angle of V +- c g from g by its projections
                si = math.sqrt(Ui)
                sj = math.sqrt(Uj)
                ci = (Vg + c * g2) / (si * g) if si > 0.0 else 0.0
                cj = (Vg - c * g2) / (sj * g) if sj > 0.0 else 0.0
                ci = min(1.0, max(-1.0, ci))
                cj = min(1.0, max(-1.0, cj))
                ni = math.sqrt(1.0 - ci * ci)
                nj = math.sqrt(1.0 - cj * cj)
                for p in range(nchi):
                    cc = math.cos(chi[p])
                    sc = math.sin(chi[p])
                    # omega . (V +- c g) / |V +- c g|: omega at chi, the vector at +-(its angle)
                    xi[p] = Mi + Ri * (cc * ci + sc * ni)
                    xj[p] = Mj - Rj * (cc * cj + sc * nj)
                _place_atoms(e, xi, w_chi, nchi, w, gain, i, j)
                if j != i:
                    _place_atoms(e, xj, w_chi, nchi, w, gain, j, i)
    for i in range(n):                  # the pair (j, i) is the same collision as (i, j)
        for j in range(i):
            rate[j, i] = rate[i, j]
            lost[j, i] = lost[i, j]
    return gain, rate, lost
