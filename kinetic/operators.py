"""Operators: small classes that hold the parameters and tables and call the kernels.

Both act on a batch of independent velocity rows ``P[row, k]`` (shape (nrows, nv)) or on a single
row (shape (nv,)), and return dP/dt in the same shape.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from .grid import VelocityGrid
from .kernels import bath as bath_kernels
from .kernels import collision as coll
from .params import Parameters


def _rows(P: np.ndarray) -> tuple[np.ndarray, bool]:
    P = np.asarray(P, dtype=np.float64)
    if P.ndim == 1:
        return np.ascontiguousarray(P[None, :]), True
    return np.ascontiguousarray(P), False


class CollisionOperator:
    """The inelastic collision integral Q(P, P) of eq. (6) of the paper, energy-exact
    discretisation (see :mod:`kinetic.kernels.collision`) of the grid's order: the two-point
    pair rule (order 2) or the cubic one (order 4, :func:`~kinetic.kernels.collision.
    placement_tables`).

    Parameters
    ----------
    params : physical parameters (r, Lambda, kernel).
    grid : velocity grid.
    parallel : share rows between threads (useful for many rows).
    """

    def __init__(self, params: Parameters, grid: VelocityGrid, parallel: bool = False):
        self.params = params
        self.grid = grid
        self.kernel_code = coll.KERNEL_CODES[params.kernel]
        (self.active, self.hi_base, self.hi_weight,
         self.lo_base, self.lo_weight) = coll.placement_tables(grid.nv, params.r, grid.order)
        # order 4 resolves every pair's energy: nothing is left undissipated
        self.unresolved_excess = coll.unresolved_excess(grid.nv, params.r) if grid.order == 2 \
            else np.zeros(grid.nv)
        self.rate = coll.pair_rates(grid.nv, grid.dv, params.Lambda, params.kernel)
        self._tables = (self.rate, self.active, self.hi_base, self.hi_weight,
                        self.lo_base, self.lo_weight)
        self._apply = coll.collision_rows_parallel if parallel else coll.collision_rows

    @property
    def tables(self) -> tuple[np.ndarray, ...]:
        """(rate, active, hi_base, hi_weight, lo_base, lo_weight), for the kernels."""
        return self._tables

    def __call__(self, P: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """dP/dt from collisions."""
        rows, single = _rows(P)
        Q = np.empty_like(rows) if out is None else out.reshape(rows.shape)
        self._apply(rows, *self._tables, Q)
        return Q[0] if single else Q

    def jacobian(self, P: np.ndarray) -> np.ndarray:
        """Dense Jacobian dQ/dP of a single row."""
        P = np.ascontiguousarray(P, dtype=np.float64)
        J = np.empty((P.size, P.size))
        coll.collision_jacobian_row(P, *self._tables, J)
        return J

    def frequency(self, P: np.ndarray) -> np.ndarray:
        """Loss (collision) frequency nu(v) = Lambda int P(v') rate(|v - v'|) dv'."""
        rows, single = _rows(P)
        nu = np.empty_like(rows)
        coll.collision_frequency_rows(rows, self.grid.v, self.params.Lambda,
                                      self.kernel_code, nu)
        return nu[0] if single else nu

    def max_frequency(self, P: np.ndarray) -> float:
        """max over rows and cells of :meth:`frequency`, in O(nrows nv): nu(v) is convex in v,
        so its maximum is at an edge cell, nu = Lambda (v_top n + |j|) with j = sum v P dv
        (hard rods), and nu <= Lambda n (Maxwell)."""
        rows, _ = _rows(P)
        dv = self.grid.dv
        n = rows.sum(axis=1) * dv
        if self.kernel_code == coll.HARD_RODS:
            j = rows @ self.grid.v * dv
            return float(self.params.Lambda * np.max(self.grid.v[-1] * n + np.abs(j)))
        return float(self.params.Lambda * np.max(n))

    def support_frequency(self, P: np.ndarray, threshold: float = 1e-10) -> float:
        """max of :meth:`frequency` over the cells that carry mass (P_k > threshold max P of
        the row), in O(nrows nv): nu is convex in v, so the maximum sits at the two ends of
        the support. It sets the accuracy of a collision step; cells beyond carry no mass."""
        rows, _ = _rows(P)
        v, dv = self.grid.v, self.grid.dv
        mass = rows > threshold * rows.max(axis=1, keepdims=True)
        lo = np.argmax(mass, axis=1)
        hi = rows.shape[1] - 1 - np.argmax(mass[:, ::-1], axis=1)
        if self.kernel_code == coll.HARD_RODS:
            ends = np.stack([v[lo], v[hi]], axis=1)                     # (rows, 2)
            nu = (np.abs(ends[:, :, None] - v[None, None, :]) * rows[:, None, :]).sum(-1)
        else:
            n = rows.sum(axis=1, keepdims=True)
            nu = n - np.stack([rows[np.arange(len(rows)), lo],
                               rows[np.arange(len(rows)), hi]], axis=1)
        return float(self.params.Lambda * dv * nu.max())

    def dissipation(self, P: np.ndarray) -> np.ndarray | float:
        """Energy loss per unit length, from the pair rule (independent of the tables)."""
        rows, single = _rows(P)
        W = np.empty(rows.shape[0])
        coll.dissipation_rows(rows, self.grid.v, self.params.Lambda, self.params.r,
                              self.kernel_code, W)
        return float(W[0]) if single else W

    def missing_dissipation(self, P: np.ndarray) -> np.ndarray | float:
        """Part of :meth:`dissipation` that the unresolved pairs (odd d, r d < 1) cannot carry
        out on the grid (see :func:`kinetic.kernels.collision.unresolved_excess`)."""
        rows, single = _rows(P)
        W = np.empty(rows.shape[0])
        coll.missing_dissipation_rows(rows, self.grid.v, self.params.Lambda, self.kernel_code,
                                      self.unresolved_excess, W)
        return float(W[0]) if single else W


class BathOperator:
    """The Fokker-Planck bath (1/tau) d(vP)/dv + (T_F/tau) d2P/dv2 in flux form with zero flux
    at the grid edges, exponentially fitted (order 2) or fourth order (order 4), by the grid's
    order (see :mod:`kinetic.kernels.bath`).

    Linear: it is applied implicitly (exactly, via its matrix exponential) by the solvers.
    """

    def __init__(self, params: Parameters, grid: VelocityGrid):
        self.params = params
        self.grid = grid
        self.bands = bath_kernels.bath_bands(grid.v, params.T_F, params.tau, grid.order)

    @property
    def is_zero(self) -> bool:
        return self.params.free_cooling

    def __call__(self, P: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        rows, single = _rows(P)
        res = np.empty_like(rows) if out is None else out.reshape(rows.shape)
        bath_kernels.bath_band_rows(rows, self.bands, res)
        return res[0] if single else res

    @property
    def diag(self) -> np.ndarray:
        """The diagonal of the operator."""
        return self.bands[self.bands.shape[0] // 2]

    def matrix(self) -> sparse.csr_matrix:
        return bath_kernels.band_matrix(self.bands)

    def dense(self) -> np.ndarray:
        return self.matrix().toarray()

    def steady_state(self, density: float) -> np.ndarray:
        """The sampled Gaussian at T_F: the exact discrete null vector at order 2, to O(dv^4)
        at order 4."""
        return self.grid.gaussian(density, self.params.T_F)
