"""Stabiliser of the explicit collisions in the exponential (ETD-RK2) step, for large steps.

The local step integrates the bath exactly and the collisions explicitly. Its explicit part is
stable only while h nu_k <= 2 in every cell, nu_k = Lambda int P(v') |v_k - v'| dv' the loss
frequency; nu grows like n |v|, so the bound is set by the outermost cells, which hold next to
no mass (nu_max ~ n vmax). The stabilised step divides each cell's increment by

    W_k = 1 + h nu_k s(h nu_k / Z0),      s(z) = z^8 / (1 + z^8),

a diagonal, linearly implicit treatment of the loss term that acts only where h nu_k is of
order Z0 or more. Where h nu_k << Z0 it changes the increment by (h nu_k)^9 / Z0^8, far below
the step's own second-order error, so the step keeps its order; in the stiff cells the increment
becomes F_k / (nu_k h) ~ the relaxation towards the local quasi-equilibrium gain / loss, whatever h.

Every fixed point of the undamped step is one of the damped step (the increments vanish
there). The damping would break the exact conservation of the collision integral; the conserved
part of the increment is restored by adding (c0 + c1 v) P with c0, c1 chosen so that the mass
and momentum of the damped increment equal those of the undamped one, a correction of the
order of the damping itself and proportional to P, so it keeps P's support and sign pattern.

fastmath is off: conservation is tested at round-off.
"""

from __future__ import annotations

from numba import njit

#: the step h nu below which the damping is negligible; explicit ETD-RK2 (Heun on the
#: collisions) is stable up to h nu = 2
Z0 = 1.5


@njit(cache=True, fastmath=False)
def damping_weights(nu, h, W):
    """W = 1 + h nu s(h nu / Z0) (module docstring), elementwise on rows of loss frequencies."""
    nrows, nv = nu.shape
    for row in range(nrows):
        for k in range(nv):
            z = h * nu[row, k]
            q = (z / Z0) ** 8
            W[row, k] = 1.0 + z * q / (1.0 + q)


@njit(cache=True, fastmath=False)
def damp_conservative_rows(increment, W, P, v, out):
    """out = increment / W + (c0 + c1 v) P per row, with c0, c1 such that out has the mass
    (sum) and momentum (sum v) of ``increment``. Rows with no spread in P (mass at one
    velocity or none) get no correction."""
    nrows, nv = increment.shape
    for row in range(nrows):
        target0 = 0.0
        target1 = 0.0
        got0 = 0.0
        got1 = 0.0
        m0 = 0.0
        m1 = 0.0
        m2 = 0.0
        for k in range(nv):
            damped = increment[row, k] / W[row, k]
            out[row, k] = damped
            target0 += increment[row, k]
            target1 += v[k] * increment[row, k]
            got0 += damped
            got1 += v[k] * damped
            p = P[row, k]
            m0 += p
            m1 += v[k] * p
            m2 += v[k] * v[k] * p
        det = m0 * m2 - m1 * m1
        if det > 1e-300 * m0 * m2 and det > 0.0:
            e0 = target0 - got0
            e1 = target1 - got1
            c0 = (e0 * m2 - e1 * m1) / det
            c1 = (m0 * e1 - m1 * e0) / det
            for k in range(nv):
                out[row, k] += (c0 + c1 * v[k]) * P[row, k]
