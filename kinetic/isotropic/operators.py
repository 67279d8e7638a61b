"""Operators of the isotropic homogeneous equation in d = 2 or 3 velocity dimensions.

The state is the mass m_k at the speed nodes v_k = k h, k = 0..N (:class:`SpeedGrid`); sum_k
m_k = n. Three operators act on it, each exact on the grid in what the continuum conserves:

* :class:`IsotropicCollision`: the inelastic Boltzmann integral of the paper's pair rate
  Lambda |g| with the random-direction or the hard-sphere rule
  (:mod:`kinetic.kernels.isotropic`): mass exact, energy lost only to the dissipation,
  gain >= 0.
* :func:`bath_generator`: the Fokker-Planck bath (1/tau) div_v (v P + T_F grad_v P) acting on
  the speed, a birth-death generator between neighbouring nodes (an M-matrix: positive, mass
  exact) whose rates are fixed by two exact conditions: detailed balance with respect to the
  discrete Gaussian pi_k = c_k exp(-v_k^2 / 2 T') (c_k the node's shell measure, T' such that
  the discrete <v^2> of pi is d T_F exactly), and the energy rate of every node,

      u_k (v_{k+1}^2 - v_k^2) + w_k (v_{k-1}^2 - v_k^2) = (2 / tau) (d T_F - v_k^2),

  so that d<v^2>/dt = (2 / tau)(d T_F - <v^2>) holds exactly for every state. The up rates
  are u_k = sum_{j<=k} pi_j rhs_j / (pi_k (2k + 1) h^2) > 0 (the partial sums of a sequence
  that changes sign once and sums to zero), the down rates w_{k+1} = pi_k u_k / pi_{k+1}.
* :func:`dilation_matrix`: the free-cooling dilation A f = -(1/2) div_c (c f) of the scaled
  equation, in flux form, dm_k/ds = zeta (F_{k-1/2} - F_{k+1/2}), with the exact face fluxes
  of the hat representation (hats linear in v^2, :func:`energy_hat`),
  F_{k+1/2} = int_{v_k}^{v_k+1} S_d v^(d+1) f dv / (v_k+1^2 - v_k^2), of the density
  f = sum_j f_j hat_j whose node masses are m (f = M^-1 m, M the hats' mass matrix,
  :func:`hat_mass_matrix`; zero flux beyond v_N, and the last face's flux upwind, from f_N-1
  alone: the central one would make the closed edge node grow on its own density, a spurious
  mode of rate ~ zeta v_N / h that time stepping meets). Mass exact, second order, smooth at the
  origin, and its energy rate sum_k c_k^2 (A m)_k = sum_k c_k^2 m_k is exact but for that last
  face (both sides are int v^2 rho of the same f, as sum_k v_k^2 hat_k = v^2): 2e-12 of the
  rate at the default grid, where the density is 1e-12 of its peak.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.optimize import brentq
from scipy.special import gammaln

from ..kernels.isotropic import RULE_CODES, collision_tables
from ..params import ParameterError, Parameters

#: velocity dimensions of the isotropic solver (d = 1 is the 1D solver, :mod:`kinetic.homogeneous`)
DIMENSIONS = (2, 3)
#: collision rules in d = 2, 3
RULES = tuple(RULE_CODES)
#: Gauss-Legendre nodes of the angle between the colliding velocities, on each piece outside
#: the windows below (the tables' other angles are integrated exactly but for hard disks'
#: scattering angle; measured: a2 and zeta move by < 1e-7 from 10 to 16 nodes)
ANGLE_NODES = {"random-direction": 10, "hard-spheres": 10}
#: Gauss-Legendre nodes on each window of that angle where a particle can be left at rest, per
#: rule (measured at r = 0.9, nv = 128: a2, zeta and the tail masses do not move from 8 to 16
#: nodes, f at the lowest node does: 12 keep it within 0.3 % of its neighbour for hard
#: spheres, the random direction's one window needs 16)
WINDOW_NODES = {"random-direction": 16, "hard-spheres": 12}
#: Gauss-Legendre nodes of the hard disks' scattering angle
SCATTERING_NODES = 32


def check_dimension(dim: int, rule: str) -> None:
    """One-line errors for a dimension or a rule that the isotropic solver does not have."""
    if dim not in DIMENSIONS:
        raise ParameterError(f"dim = {dim!r} is invalid; valid values 1 (the 1D solver), 2, 3")
    if rule not in RULES:
        raise ParameterError(f"rule = {rule!r} is invalid; valid values {', '.join(RULES)}")


def sphere_area(dim: int) -> float:
    """Area of the unit sphere in ``dim`` dimensions, 2 pi^(d/2) / Gamma(d/2)."""
    return 2.0 * math.pi ** (dim / 2) / math.gamma(dim / 2)


@dataclass(frozen=True)
class SpeedGrid:
    """Speed nodes v_k = k h, k = 0..N, h = vmax / N, in ``dim`` velocity dimensions."""

    nodes: int
    vmax: float
    dim: int

    def __post_init__(self) -> None:
        if not (isinstance(self.nodes, (int, np.integer)) and 8 <= self.nodes <= 2048):
            raise ParameterError(f"nv = {self.nodes!r} is invalid; valid range 8..2048 "
                                 "(speed intervals of the isotropic grid)")
        if not (math.isfinite(self.vmax) and self.vmax > 0):
            raise ParameterError(f"vmax = {self.vmax!r} is invalid; valid range (0, inf)")
        if self.dim not in DIMENSIONS:
            raise ParameterError(f"dim = {self.dim!r} is invalid; valid values 2, 3")

    @property
    def h(self) -> float:
        return self.vmax / self.nodes

    @cached_property
    def v(self) -> np.ndarray:
        return np.arange(self.nodes + 1) * self.h

    @cached_property
    def shell(self) -> np.ndarray:
        """c_k = S_d int hat_k(v) v^(d-1) dv: the volume of velocity space node k stands for,
        hat_k the hat that is linear in v^2 between the nodes (:func:`energy_hat`: the basis of
        the linear-in-v^2 placement of the collisions; the last node's right half is cut)."""
        x, w = np.polynomial.legendre.leggauss(8)
        t = 0.5 * (x + 1.0)
        out = np.zeros(self.nodes + 1)
        for k in range(self.nodes + 1):
            for lo, hi in ((k - 1, k), (k, k + 1)):
                if lo < 0 or hi > self.nodes:
                    continue
                vv = (lo + t) * self.h
                out[k] += 0.5 * self.h * float((w * energy_hat(self, k, vv) *
                                                vv ** (self.dim - 1)).sum())
        return sphere_area(self.dim) * out

    def halved(self) -> SpeedGrid:
        """The companion grid of the error estimate: half the intervals, the same range."""
        return SpeedGrid(self.nodes // 2, self.vmax, self.dim)

    def density(self, m: np.ndarray) -> np.ndarray:
        """f(v_k) = m_k / c_k, the phase-space density at the nodes."""
        return m / self.shell


def energy_hat(grid: SpeedGrid, k: int, v: np.ndarray) -> np.ndarray:
    """The hat of node k, linear in v^2: 1 at v_k, 0 at v_k-1 and v_k+1 (and beyond)."""
    e = np.asarray(v, dtype=float) ** 2
    ek = (k * grid.h) ** 2
    lo = max(k - 1, 0) * grid.h
    hi = (k + 1) * grid.h
    rising = (e - lo ** 2) / (ek - lo ** 2) if k > 0 else np.zeros_like(e)
    falling = (hi ** 2 - e) / (hi ** 2 - ek)
    out = np.where(e <= ek, rising, falling)
    if k == 0:
        out = np.where(e <= ek, 1.0, falling)
    return np.clip(out, 0.0, 1.0)


def log_gaussian_nodes(grid: SpeedGrid, temperature: float) -> np.ndarray:
    """ln pi_k, pi_k = c_k exp(-v_k^2 / 2T) (node 0 of d >= 2 has c_0 > 0)."""
    return np.log(grid.shell) - grid.v ** 2 / (2.0 * temperature)


def discrete_gaussian(grid: SpeedGrid, temperature: float, density: float = 1.0) -> np.ndarray:
    """The nodes' Gaussian whose discrete <v^2> is d T exactly (T' solved for), mass ``density``."""
    target = grid.dim * temperature

    def excess(t: float) -> float:
        lp = log_gaussian_nodes(grid, t)
        p = np.exp(lp - lp.max())
        return float((p * grid.v ** 2).sum() / p.sum() - target)

    lo, hi = 0.5 * temperature, 2.0 * temperature
    if excess(lo) > 0 or excess(hi) < 0:
        raise ParameterError(f"the speed grid (vmax = {grid.vmax:g}, nv = {grid.nodes}) cannot "
                             f"hold a Gaussian at T = {temperature:g}: widen vmax")
    t = brentq(excess, lo, hi, xtol=1e-15 * temperature, rtol=1e-15, maxiter=200)
    lp = log_gaussian_nodes(grid, t)
    p = np.exp(lp - lp.max())
    return density * p / p.sum()


def bath_generator(grid: SpeedGrid, tau: float, T_F: float) -> np.ndarray:
    """The bath's (N+1) x (N+1) generator B (dm/dt = B m), exact as the module says."""
    n = grid.nodes
    v2 = grid.v ** 2
    pi = discrete_gaussian(grid, T_F)
    lp = np.log(np.maximum(pi, np.finfo(float).tiny))
    rhs = 2.0 / (tau * grid.h ** 2) * (grid.dim * T_F - v2)
    up = np.zeros(n + 1)
    # u_k pi_k (2k+1) = sum_{j<=k} pi_j rhs_j = -sum_{j>k} pi_j rhs_j: the head where rhs > 0,
    # the tail beyond (each written relative to pi_k, so that nothing under- or overflows)
    for k in range(n):
        if v2[k] <= grid.dim * T_F:
            s = np.sum(np.exp(lp[:k + 1] - lp[k]) * rhs[:k + 1])
        else:
            s = -np.sum(np.exp(lp[k + 1:] - lp[k]) * rhs[k + 1:])
        up[k] = max(s, 0.0) / (2 * k + 1)
    down = np.zeros(n + 1)
    down[1:] = up[:-1] * np.exp(lp[:-1] - lp[1:])
    B = np.diag(-(up + down))
    B[np.arange(1, n + 1), np.arange(n)] += up[:-1]
    B[np.arange(n), np.arange(1, n + 1)] += down[1:]
    return B


def hat_mass_matrix(grid: SpeedGrid) -> np.ndarray:
    """M_kj = S_d int hat_k hat_j v^(d-1) dv: the node masses of the density f = sum_j f_j
    hat_j (linear in v^2 between the nodes) are m = M f (the lumped diagonal is the shell)."""
    n, h, d = grid.nodes, grid.h, grid.dim
    x, w = np.polynomial.legendre.leggauss(8)
    M = np.zeros((n + 1, n + 1))
    for k in range(n):                      # interval [v_k, v_k+1]
        vv = (k + 0.5 * (x + 1.0)) * h
        wv = 0.5 * h * w * vv ** (d - 1) * sphere_area(d)
        lo, hi = energy_hat(grid, k, vv), energy_hat(grid, k + 1, vv)
        M[k, k] += wv @ (lo * lo)
        M[k, k + 1] += wv @ (lo * hi)
        M[k + 1, k] += wv @ (lo * hi)
        M[k + 1, k + 1] += wv @ (hi * hi)
    return M


def dilation_fluxes(grid: SpeedGrid) -> tuple[np.ndarray, np.ndarray]:
    """The face fluxes of the dilation per unit zeta, F_{k+1/2} (k = 0..N-1), as matrices on m:
    (central, upwind). ``central`` @ m are the exact fluxes of f = M^-1 m (the last face
    upwind, the module docstring says why); ``upwind`` @ m takes each face's flux from the
    lumped density m_k / c_k of the node inside it alone (first order, positive:
    :class:`kinetic.isotropic.run.IsotropicSolver` uses it where the state is below its
    floor)."""
    n, h, d = grid.nodes, grid.h, grid.dim
    x, w = np.polynomial.legendre.leggauss(8)
    t = 0.5 * (x + 1.0)
    k = np.arange(n)[:, None]
    vv = (k + t) * h
    e0, e1 = (k * h) ** 2, ((k + 1) * h) ** 2
    de = e1 - e0
    vd = vv ** (d + 1) * 0.5 * w * h * sphere_area(d) / de       # S v^(d+1) dv / de_k
    alpha = (vd * (e1 - vv ** 2) / de).sum(1)                     # weight of f_k on face k+1/2
    beta = (vd * (vv ** 2 - e0) / de).sum(1)                      # and of f_k+1
    f = np.arange(n)
    Minv = np.linalg.inv(hat_mass_matrix(grid))
    central = alpha[:, None] * Minv[:-1] + beta[:, None] * Minv[1:]
    # the last face upwind (all of its flux from f_N-1): a central flux into the closed edge
    # node would feed it with its own density, a spurious mode growing at ~ zeta vmax / h
    central[-1] = (alpha[-1] + beta[-1]) * Minv[-2]
    upwind = np.zeros((n, n + 1))
    upwind[f, f] = (alpha + beta) / grid.shell[:-1]
    return central, upwind


def flux_divergence(F: np.ndarray) -> np.ndarray:
    """dm_k = F_{k-1/2} - F_{k+1/2} (zero flux at the origin and beyond v_N), for face values
    F (N rows; a vector or the rows of a matrix)."""
    out = np.zeros((F.shape[0] + 1,) + F.shape[1:])
    out[:-1] -= F
    out[1:] += F
    return out


def dilation_matrix(grid: SpeedGrid) -> np.ndarray:
    """A of the module docstring (per unit cooling rate zeta): dm/ds = zeta A m."""
    return flux_divergence(dilation_fluxes(grid)[0])


def _angle_rule(nodes: int, lo: float, hi: float, density) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(nodes)
    t = lo + (hi - lo) * 0.5 * (x + 1.0)
    wt = w * 0.5 * (hi - lo) * density(t)
    return t, wt / wt.sum()


class IsotropicCollision:
    """The collision integral Q(m) on a :class:`SpeedGrid` (module docstring), with Lambda.

    :meth:`truncated` is the share of a state's collision rate left out because a particle
    would leave the grid.
    """

    def __init__(self, grid: SpeedGrid, r: float, rule: str, Lambda: float = 1.0,
                 angle_nodes: int | None = None, window_nodes: int | None = None) -> None:
        check_dimension(grid.dim, rule)
        angle_nodes = ANGLE_NODES[rule] if angle_nodes is None else int(angle_nodes)
        window_nodes = WINDOW_NODES[rule] if window_nodes is None else int(window_nodes)
        self.grid, self.r, self.rule, self.Lambda = grid, float(r), rule, float(Lambda)
        d = grid.dim
        if rule == "hard-spheres" and d == 2:
            chi, wc = _angle_rule(SCATTERING_NODES, 0.0, 2.0 * math.pi,
                                  lambda t: np.sin(0.5 * t))
        else:
            chi, wc = np.zeros(0), np.zeros(0)
        gain, rate, lost = collision_tables(grid.v, d, RULE_CODES[rule], self.r, angle_nodes,
                                            window_nodes, chi, wc)
        n = grid.nodes + 1
        self.gain = gain * self.Lambda
        self.rate = rate * self.Lambda
        self.lost = lost * self.Lambda
        self._gain_pairs = self.gain.reshape(n, n * n)

    def __call__(self, m: np.ndarray) -> np.ndarray:
        """Q(m): dm_k/dt of the collisions."""
        n = m.size
        return m @ (m @ self._gain_pairs).reshape(n, n) - m * (self.rate @ m)

    def jacobian(self, m: np.ndarray) -> np.ndarray:
        """dQ_k/dm_j, exact."""
        J = np.tensordot(m, self.gain, axes=(0, 1)).T + np.tensordot(m, self.gain,
                                                                        axes=(0, 0)).T
        J -= np.diag(self.rate @ m) + m[:, None] * self.rate
        return J

    def truncated(self, m: np.ndarray) -> float:
        """The share of the state's collisions left out (a particle would leave the grid)."""
        lost = float(m @ self.lost @ m)
        return lost / (lost + float(m @ self.rate @ m))

    def dissipation(self, m: np.ndarray) -> float:
        """W: the kinetic energy (v^2 / 2) lost per unit time and volume, -sum v^2 Q / 2."""
        return float(-0.5 * (self.grid.v ** 2) @ self(m))


def gaussian_dissipation(params: Parameters, dim: int, rule: str, temperature: float) -> float:
    """W per particle of a Gaussian at ``temperature`` (the pair rule, exact):
    Lambda n (1 - r^2) <|g|^3> <mu^2> / 8, g ~ N(0, 2T I_d), <|g|^3> = (2T)^(3/2) 2^(3/2)
    Gamma((d+3)/2) / Gamma(d/2), <mu^2> = 2/(d+1) (hard spheres) or 1 (random direction)."""
    g3 = (2.0 * temperature) ** 1.5 * 2 ** 1.5 * math.exp(gammaln((dim + 3) / 2) -
                                                          gammaln(dim / 2))
    mu2 = 1.0 if rule == "random-direction" else 2.0 / (dim + 1)
    return params.Lambda * params.density * (1.0 - params.r ** 2) * g3 * mu2 / 8.0
