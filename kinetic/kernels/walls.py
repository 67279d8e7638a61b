"""Free streaming between walls at x = 0 and x = L: specular (elastic) and thermal (diffuse)
walls, for any step, conservative to round-off and positive.

The velocity grid is symmetric, so column k (v > 0) and its mirror k' = nv - 1 - k (-v) stream
by the same number of cells c = |v| dt / dx. The walls join the columns into *lines* that
follow the characteristics:

* two specular walls: the pair (k, k') is one periodic line of 2 nx cells, k from x = 0 to L,
  then k' from L back to 0 (a specular wall maps (x, v) to (x, -v) at the wall: the image
  method, exact at any c);
* a specular and a thermal wall: the pair is one open line of 2 nx cells that starts and ends
  at the thermal wall, with the specular wall as a seam in the middle;
* two thermal walls: each column is an open line of nx cells from the wall it leaves to the
  wall it reaches.

An open line is shifted by :func:`kinetic.kernels.transport.shift_open`: what passes its end
reached the wall within the step. A cell q beyond the end holds mass that reached the wall a
time s before the end of the step with s / dt in [q / c, min(q + 1, c) / c] (uniform within
it); those remaining times are binned per wall. A thermal wall at T_w re-emits exactly what
reached it, into the columns leaving it, with the flux-weighted half-Maxwellian weights
phi_w = |w| exp(-w^2 / 2 T_w) / sum_w' (...) (:func:`emission_weights`), and along the
outgoing characteristics: mass that arrived with remaining time s leaves at speed |w| and ends
at distance |w| s from the wall. So no mass crosses a wall, to round-off, and everything
added is non-negative.

A step whose fastest characteristic would cross the whole box (c > nx) is made of
ceil(c_max / nx) equal sub-flights, each of which meets at most one wall per characteristic;
the split step itself is not limited by the walls.

:func:`streaming_rate_walls` is the semi-discrete rate -v dP/dx with the same walls (limited
upwind faces along the lines; a thermal wall's outgoing face fluxes are J phi_w, J the flux
that arrives), for py-pde's own steppers and for the records' instantaneous wall fluxes.

Units: ``stats`` and ``fluxes`` hold sums of cell values of P (times v^2/2 for the energies):
multiply by dx dv (``stats``: amounts over the step) or dv (``fluxes``: rates) for the
physical amounts.
"""

import math

import numpy as np
from numba import njit

from .transport import mc_slope, shift_open, shift_periodic

SPECULAR = 0
THERMAL = 1


def emission_weights(v: np.ndarray, temperature: float, sign: int) -> np.ndarray:
    """phi_k = |v_k| exp(-v_k^2 / 2 T) over the columns with sign(v_k) = ``sign`` (the ones
    that leave the wall), normalised to sum 1; zero elsewhere. The flux-weighted
    half-Maxwellian: the discrete distribution of the velocities of re-emitted particles."""
    w = np.where(np.sign(v) == sign, np.abs(v) * np.exp(-0.5 * v * v / temperature), 0.0)
    total = w.sum()
    if not total > 0:
        raise FloatingPointError("the wall's emission distribution vanishes on this grid "
                                 f"(T_w = {temperature:g}): widen vmax or refine nv")
    return w / total


@njit(cache=True, fastmath=False)
def _arrive(ext, n, m, c, vk, bins, nb, stats_row):
    """Bin what passed the end of an open line (``ext[n + q]``, q = 0..m) by its remaining
    time s / dt in [q / c, min(q + 1, c) / c]."""
    for q in range(m + 1):
        mass = ext[n + q]
        if mass == 0.0:
            continue
        stats_row[0] += mass
        stats_row[1] += 0.5 * vk * vk * mass
        lo = q / c
        hi = min(q + 1.0, c) / c
        b0 = min(int(lo * nb), nb - 1)
        b1 = min(int(hi * nb), nb - 1)
        if b0 == b1 or not hi > lo:
            bins[b0] += mass
            continue
        width = hi - lo
        for b in range(b0, b1 + 1):
            low = max(lo, b / nb)
            high = min(hi, (b + 1) / nb)
            if high > low:
                bins[b] += mass * (high - low) / width


@njit(cache=True, fastmath=False)
def _emit(out, bins, nb, weights, shift, v, side, stats_row):
    """Re-emit the binned arrivals into the columns leaving the wall (``side`` 0: x = 0,
    cells out[j, k]; 1: x = L, cells out[nx - 1 - j, k]) along their characteristics."""
    nx, nv = out.shape
    total = 0.0
    for b in range(nb):
        total += bins[b]
    if total == 0.0:
        return
    for k in range(nv):
        w = weights[k]
        if w == 0.0:
            continue
        cw = abs(shift[k])
        stats_row[2] += total * w
        stats_row[3] += 0.5 * v[k] * v[k] * total * w
        for b in range(nb):
            mass = bins[b] * w
            if mass == 0.0:
                continue
            lo = cw * b / nb
            hi = cw * (b + 1) / nb
            j0 = min(int(lo), nx - 1)
            j1 = min(int(hi), nx - 1)
            if j0 == j1 or not hi > lo:
                cell = j0 if side == 0 else nx - 1 - j0
                out[cell, k] += mass
                continue
            width = hi - lo
            for j in range(j0, j1 + 1):
                low = max(lo, float(j))
                high = min(hi, j + 1.0) if j < nx - 1 else hi
                if high > low:
                    cell = j if side == 0 else nx - 1 - j
                    out[cell, k] += mass * (high - low) / width


@njit(cache=True, fastmath=False)
def _flight(P, v, shift, out, left, right, emit_left, emit_right, stats, line, ext, col,
            flux, res, bins):
    """One flight in which every characteristic meets at most one wall (|shift| <= nx)."""
    nx, nv = P.shape
    half = nv // 2
    cmax = 0.0
    for k in range(nv):
        cmax = max(cmax, abs(shift[k]))
    # remaining-time bins: half the finest cell beyond a wall (cmax <= nx unless both walls
    # are specular, which need none)
    nb = min(max(1, int(math.ceil(2.0 * cmax))), bins.shape[1])
    for b in range(nb):
        bins[0, b] = 0.0
        bins[1, b] = 0.0
    if nv % 2 == 1:                       # the v = 0 column does not move
        for i in range(nx):
            out[i, half] = P[i, half]
    n2 = 2 * nx
    for kn in range(half):                # kn: v < 0; kp: its mirror, v > 0
        kp = nv - 1 - kn
        c = abs(shift[kp])
        if left == SPECULAR and right == SPECULAR:
            for i in range(nx):
                line[i] = P[i, kp]
                line[nx + i] = P[nx - 1 - i, kn]
            shift_periodic(line, n2, c, col, flux, res)
            for i in range(nx):
                out[i, kp] = res[i]
                out[nx - 1 - i, kn] = res[nx + i]
        elif left == THERMAL and right == THERMAL:
            for i in range(nx):
                line[i] = P[i, kp]
            m = shift_open(line, nx, c, ext)
            for i in range(nx):
                out[i, kp] = ext[i]
            if c > 0.0:
                _arrive(ext, nx, m, c, v[kp], bins[1], nb, stats[1])
            cn = abs(shift[kn])
            for i in range(nx):
                line[i] = P[nx - 1 - i, kn]
            m = shift_open(line, nx, cn, ext)
            for i in range(nx):
                out[nx - 1 - i, kn] = ext[i]
            if cn > 0.0:
                _arrive(ext, nx, m, cn, v[kn], bins[0], nb, stats[0])
        elif left == SPECULAR:            # thermal at x = L: the line starts and ends there
            for i in range(nx):
                line[i] = P[nx - 1 - i, kn]
                line[nx + i] = P[i, kp]
            m = shift_open(line, n2, c, ext)
            for i in range(nx):
                out[nx - 1 - i, kn] = ext[i]
                out[i, kp] = ext[nx + i]
            if c > 0.0:
                _arrive(ext, n2, m, c, v[kp], bins[1], nb, stats[1])
        else:                             # thermal at x = 0, specular at x = L
            for i in range(nx):
                line[i] = P[i, kp]
                line[nx + i] = P[nx - 1 - i, kn]
            m = shift_open(line, n2, c, ext)
            for i in range(nx):
                out[i, kp] = ext[i]
                out[nx - 1 - i, kn] = ext[nx + i]
            if c > 0.0:
                _arrive(ext, n2, m, c, v[kn], bins[0], nb, stats[0])
    if left == THERMAL:
        _emit(out, bins[0], nb, emit_left, shift, v, 0, stats[0])
    if right == THERMAL:
        _emit(out, bins[1], nb, emit_right, shift, v, 1, stats[1])


@njit(cache=True, fastmath=False)
def stream_walls(P, v, shift, out, left, right, emit_left, emit_right, stats):
    """out = P streamed by ``shift[k]`` = v_k dt / dx cells in column k between the walls
    ``left`` and ``right`` (:data:`SPECULAR` or :data:`THERMAL`; module docstring).
    ``emit_left`` / ``emit_right``: :func:`emission_weights` of the thermal walls (unused for
    specular ones). ``stats[w]`` (w = 0: x = 0, 1: x = L) accumulates the mass and energy that
    reached wall w and that it emitted (module docstring for the units)."""
    nx, nv = P.shape
    cmax = 0.0
    for k in range(nv):
        cmax = max(cmax, abs(shift[k]))
    flights = 1
    if not (left == SPECULAR and right == SPECULAR) and cmax > nx:
        flights = int(math.ceil(cmax / nx))
    line = np.empty(2 * nx)
    ext = np.empty(3 * nx + 2)
    col = np.empty(2 * nx)
    flux = np.empty(2 * nx)
    res = np.empty(2 * nx)
    bins = np.empty((2, 2 * nx + 2))
    if flights == 1:
        _flight(P, v, shift, out, left, right, emit_left, emit_right, stats, line, ext, col,
                flux, res, bins)
        return
    part = shift / flights
    cur = P.copy()
    for _ in range(flights):
        _flight(cur, v, part, out, left, right, emit_left, emit_right, stats, line, ext, col,
                flux, res, bins)
        cur[:, :] = out


@njit(cache=True, fastmath=False)
def _line_rate(line, n, periodic, speed, dx, face, rate):
    """The semi-discrete rate -speed d(line)/ds along a line (s the direction of motion):
    limited upwind faces; periodic, or open (zero-gradient ghosts, no inflow). Returns the
    face value at the end (open lines: the flux that reaches the wall is speed times it)."""
    for i in range(n):
        if periodic:
            left = line[i - 1 if i > 0 else n - 1]
            right = line[i + 1 if i < n - 1 else 0]
        else:
            left = line[i - 1] if i > 0 else line[0]
            right = line[i + 1] if i < n - 1 else line[n - 1]
        face[i] = line[i] + 0.5 * mc_slope(left, line[i], right)
    for i in range(n):
        upstream = face[i - 1] if i > 0 else (face[n - 1] if periodic else 0.0)
        rate[i] = -speed * (face[i] - upstream) / dx
    return face[n - 1]


@njit(cache=True, fastmath=False)
def streaming_rate_walls(P, v, dx, left, right, emit_left, emit_right, out, fluxes):
    """out = -v dP/dx between walls (module docstring); ``fluxes[w]`` (set, not accumulated)
    = the number and energy fluxes that reach wall w and that it emits, in units of P v
    (times dv: per unit time)."""
    nx, nv = P.shape
    half = nv // 2
    line = np.empty(2 * nx)
    face = np.empty(2 * nx)
    rate = np.empty(2 * nx)
    for w in range(2):
        for q in range(4):
            fluxes[w, q] = 0.0
    if nv % 2 == 1:
        for i in range(nx):
            out[i, half] = 0.0
    n2 = 2 * nx
    for kn in range(half):
        kp = nv - 1 - kn
        speed = abs(v[kp])
        e = 0.5 * v[kp] * v[kp]
        if left == SPECULAR and right == SPECULAR:
            for i in range(nx):
                line[i] = P[i, kp]
                line[nx + i] = P[nx - 1 - i, kn]
            _line_rate(line, n2, True, speed, dx, face, rate)
            for i in range(nx):
                out[i, kp] = rate[i]
                out[nx - 1 - i, kn] = rate[nx + i]
        elif left == THERMAL and right == THERMAL:
            for i in range(nx):
                line[i] = P[i, kp]
            end = _line_rate(line, nx, False, speed, dx, face, rate)
            for i in range(nx):
                out[i, kp] = rate[i]
            fluxes[1, 0] += speed * end
            fluxes[1, 1] += speed * end * e
            sn = abs(v[kn])
            for i in range(nx):
                line[i] = P[nx - 1 - i, kn]
            end = _line_rate(line, nx, False, sn, dx, face, rate)
            for i in range(nx):
                out[nx - 1 - i, kn] = rate[i]
            fluxes[0, 0] += sn * end
            fluxes[0, 1] += sn * end * 0.5 * v[kn] * v[kn]
        elif left == SPECULAR:
            for i in range(nx):
                line[i] = P[nx - 1 - i, kn]
                line[nx + i] = P[i, kp]
            end = _line_rate(line, n2, False, speed, dx, face, rate)
            for i in range(nx):
                out[nx - 1 - i, kn] = rate[i]
                out[i, kp] = rate[nx + i]
            fluxes[1, 0] += speed * end
            fluxes[1, 1] += speed * end * e
        else:
            for i in range(nx):
                line[i] = P[i, kp]
                line[nx + i] = P[nx - 1 - i, kn]
            end = _line_rate(line, n2, False, speed, dx, face, rate)
            for i in range(nx):
                out[i, kp] = rate[i]
                out[nx - 1 - i, kn] = rate[nx + i]
            fluxes[0, 0] += speed * end
            fluxes[0, 1] += speed * end * e
    for w in range(2):
        kind = left if w == 0 else right
        if kind != THERMAL:
            continue
        weights = emit_left if w == 0 else emit_right
        arriving = fluxes[w, 0]
        for k in range(nv):
            if weights[k] == 0.0:
                continue
            f = arriving * weights[k]
            fluxes[w, 2] += f
            fluxes[w, 3] += f * 0.5 * v[k] * v[k]
            out[0 if w == 0 else nx - 1, k] += f / dx
