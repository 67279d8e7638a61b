"""The discrete collision process behind the collision integral, pair by pair: its Jacobian split
by who is perturbed, and its noise.

The discrete collision integral (:mod:`kinetic.kernels.collision`) is the mean of a jump process
on the velocity cells: a pair of particles in cells (i, j), i = j + d, collides at the rate
``rate_d P_i P_j`` per unit length and unit cell width, each particle then moving to one of two
target cells with the tabulated linear weights (independently). The velocities cross, as in a
1D collision (v_i' - v_j' = -r (v_i - v_j)): the particle from the upper cell i goes to the
lower targets, its partner to the upper ones. For the collision integral, and for local
collisions, which particle goes where does not matter (both sit at the same x: only the pair's
total jump enters); with a collision window it does, since the particles keep their positions
(at r = 1 a windowed collision swaps the two velocities between x and x'). These kernels give

* ``collision_jacobian_parts_row``: J = J_self + J_cross, where J_self holds the changes of the
  particle whose density is perturbed and J_cross those of its partner. With a collision window
  (DSMC picks partners within l) the partner sits elsewhere, and in a Fourier mode k the cross
  part carries the window's factor (see :mod:`kinetic.fluctuations.lna`);
* ``collision_noise_row``: the second moments of the jumps, B = B_self + B_cross with
  B = sum over events of rate x E[J J^T] (J the jump of the cell counts: -1 at each source
  cell, +1 at each particle's target), split the same way (the cross part is E[J_1 J_2^T + J_2
  J_1^T] of the two particles' jumps).

Units: P per unit length and unit velocity (sum P dv = n); the event rate per unit length is
``rate_d P_i P_j dv``; B is per unit length (multiply by the system's length for counts).
"""

from __future__ import annotations

from numba import njit

from ..params import ParameterError


def require_order_2(grid) -> None:
    """The jump process is that of the order-2 pair rule (each particle to one of two cells,
    with the weights as probabilities); the order-4 rule's negative weights are not
    probabilities, so its noise is refused in one line."""
    if getattr(grid, "order", 2) != 2:
        raise ParameterError("the fluctuations (the collision process's noise) need an "
                             "order-2 velocity grid: the order-4 rule's weights are not "
                             "probabilities")


@njit(cache=True, fastmath=False)
def collision_jacobian_parts_row(P, rate, active, hi_base, hi_w, lo_base, lo_w, J_self, J_cross):
    """J_self + J_cross = dQ/dP of one row (overwrites both). The order-2 tables of
    :func:`kinetic.kernels.collision.placement_tables` (two cells per particle)."""
    nv = P.shape[0]
    J_self[:, :] = 0.0
    J_cross[:, :] = 0.0
    for d in range(1, nv):
        if not active[d]:
            continue
        c = rate[d]
        a, wa, b, wb = hi_base[d], hi_w[d, 1], lo_base[d], lo_w[d, 1]
        for j in range(nv - d):
            i = j + d
            # the velocities cross (v_i' - v_j' = -r (v_i - v_j)): the upper particle, in
            # cell i, goes to the lower targets (j + b, j + b + 1), its partner to the upper
            # ones. Perturb the upper particle's density (column i): it is the one that moves
            # in J_self, its partner j moves in J_cross
            g = c * P[j]
            J_self[i, i] -= g
            J_self[j + b, i] += (1.0 - wb) * g
            J_self[j + b + 1, i] += wb * g
            J_cross[j, i] -= g
            J_cross[j + a, i] += (1.0 - wa) * g
            J_cross[j + a + 1, i] += wa * g
            # perturb the lower particle's density (column j)
            g = c * P[i]
            J_self[j, j] -= g
            J_self[j + a, j] += (1.0 - wa) * g
            J_self[j + a + 1, j] += wa * g
            J_cross[i, j] -= g
            J_cross[j + b, j] += (1.0 - wb) * g
            J_cross[j + b + 1, j] += wb * g


@njit(cache=True, fastmath=False)
def _add_self_jump(B, src, t0, w, R):
    """Add R E[J J^T] of one particle's jump J = -e_src + e_T, T = t0 (prob 1-w) or t0 + 1."""
    t1 = t0 + 1
    B[src, src] += R
    B[src, t0] -= R * (1.0 - w)
    B[t0, src] -= R * (1.0 - w)
    B[src, t1] -= R * w
    B[t1, src] -= R * w
    B[t0, t0] += R * (1.0 - w)
    B[t1, t1] += R * w


@njit(cache=True, fastmath=False)
def _add_cross_jumps(B, s1, a0, wa, s2, b0, wb, R):
    """Add R E[J1 J2^T + J2 J1^T] for two independent jumps J1 = -e_s1 + e_A, J2 = -e_s2 + e_B
    (A = a0 or a0 + 1 with weights 1 - wa, wa; likewise B): E[J1] E[J2]^T + transpose."""
    m1 = (s1, a0, a0 + 1)
    c1 = (-1.0, 1.0 - wa, wa)
    m2 = (s2, b0, b0 + 1)
    c2 = (-1.0, 1.0 - wb, wb)
    for x in range(3):
        for y in range(3):
            v = R * c1[x] * c2[y]
            B[m1[x], m2[y]] += v
            B[m2[y], m1[x]] += v


@njit(cache=True, fastmath=False)
def collision_noise_row(P, rate, active, hi_base, hi_w, lo_base, lo_w, dv, B_self, B_cross):
    """B_self + B_cross of the collision process at state P (overwrites both; per unit length
    in cell counts; see the module docstring)."""
    nv = P.shape[0]
    B_self[:, :] = 0.0
    B_cross[:, :] = 0.0
    for d in range(1, nv):
        if not active[d]:
            continue
        c = rate[d] * dv
        a, wa, b, wb = hi_base[d], hi_w[d, 1], lo_base[d], lo_w[d, 1]
        for j in range(nv - d):
            i = j + d
            R = c * P[i] * P[j]
            if R == 0.0:
                continue
            _add_self_jump(B_self, i, j + b, wb, R)      # the velocities cross
            _add_self_jump(B_self, j, j + a, wa, R)
            _add_cross_jumps(B_cross, i, j + b, wb, j, j + a, wa, R)
