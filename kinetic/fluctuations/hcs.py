"""Fluctuations in the cooling state: the time-dependent linear noise approximation around the
HCS, and the structure factor S(k, s) as it grows from the homogeneous ideal gas.

Variables are those of :mod:`kinetic.linear.hcs`: c = v / v0 (the global thermal speed),
the scaled time s (ds = Lambda n v0 dt for hard rods), k in units of 1/l (l = 1 / (Lambda n),
the mean free path) and densities in units of n, so the HCS f* has unit mass. The particle
process whose mean is the scaled kinetic equation has the collisions of
:mod:`kinetic.fluctuations.lna` (the pair rule's jumps, at the rates of Q1 at unit density) and the
dilation, a deterministic drift of every particle's c that adds no noise. For the Fourier mode k
of the cell counts per unit length,

    dC/ds = L_k C + C L_k^H + B_k,      C(0) = diag(f* dc)     (the ideal gas: S(k, 0) = 1),
    L_k = -i k c + J_self + w(k) J_cross + zeta* A',      B_k = B_self + w(k) B_cross,

with the Jacobian's and the noise's self and cross parts of :mod:`kinetic.kernels.noise` at f*,
A' the dilation with its momentum identity (:func:`kinetic.kernels.dilation.
with_momentum_identity`), zeta* held at the HCS value (a k != 0 fluctuation leaves the global
temperature unchanged at first order) and w(k) = sin(k a) / (k a) DSMC's collision window of
half-width a (in units of l; a = 0: local collisions). Then

    S(k, s) = 1^T C(s) 1,

the structure factor per particle. Below k_c the HCS is unstable and S grows as
exp(2 lambda(k) s); the approximation holds while the fluctuations stay small against the mean,
i.e. S(k, s) much below the particles per mean free path (the size parameter).

Solution: the exact flow map of one step h, C -> E C E^H + Q with E = e^{L h} and
Q = int_0^h e^{Lu} B e^{L^H u} du (Van Loan's block exponential), doubled up a ladder to reach
every requested time in O(log s) products. (The eigenbasis of L_k is no way: the dilation makes
it strongly non-normal, with eigenvector condition numbers near 1e8 at r = 0.7.)
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ..grid import VelocityGrid
from ..homogeneous.cooling import CoolingStateResult, scaled_grid
from ..kernels.noise import collision_jacobian_parts_row, collision_noise_row, require_order_2
from ..linear.hcs import HCSOperator, hcs_operator
from ..operators import CollisionOperator
from ..params import ParameterError, Parameters
from .lna import checked_window, window_factor

#: the base step of the flow maps keeps (bound on the spectral radius) x step below this: the
#: block exponential holds e^{-L^H h}, whose growth would cost digits
STEP_RATE = 4.0
#: the latest scaled time (S grows as exp(2 lambda s): past it the approximation has long
#: failed)
MAX_TIME = 1e4


class CoolingFluctuations:
    """S(k, s) in the cooling state (module docstring).

    Parameters
    ----------
    params : tau = inf.
    grid : scaled grid in c (default :func:`kinetic.homogeneous.cooling.scaled_grid`).
    window : DSMC's collision half-width, in mean free paths (0: local collisions).
    operator : the HCS operator already built on that grid.
    """

    def __init__(self, params: Parameters, grid: VelocityGrid | None = None,
                 window: float = 0.0, operator: HCSOperator | None = None,
                 state: CoolingStateResult | None = None):
        if not params.free_cooling:
            raise ParameterError("CoolingFluctuations is for tau = inf (the cooling state)")
        window = checked_window(window)
        if operator is None:
            operator = hcs_operator(params, grid if grid is not None else
                                    scaled_grid(params), state=state)
        self.params = params
        self.window = float(window)
        self.op = operator
        self.grid = g = operator.grid
        require_order_2(g)
        f = operator.f / (operator.f.sum() * g.dv)          # unit mass
        self.counts = f * g.dv
        unit = Parameters(r=params.r, tau=math.inf, T_F=1.0, density=1.0, Lambda=1.0,
                          kernel=params.kernel)
        coll = CollisionOperator(unit, g)
        nv = g.nv
        self.J_self, self.J_cross = np.empty((nv, nv)), np.empty((nv, nv))
        collision_jacobian_parts_row(f, *coll.tables, self.J_self, self.J_cross)
        self.B_self, self.B_cross = np.empty((nv, nv)), np.empty((nv, nv))
        collision_noise_row(f, *coll.tables, g.dv, self.B_self, self.B_cross)

    def window_factor(self, k: float) -> float:
        return window_factor(k, self.window)

    def operator(self, k: float) -> np.ndarray:
        """L_k: the HCS operator's J + zeta* A' - i k c, with the window on J's cross part."""
        return (self.op.base + (self.window_factor(k) - 1.0) * self.J_cross
                - 1j * k * np.diag(self.grid.v))

    def noise(self, k: float) -> np.ndarray:
        return self.B_self + self.window_factor(k) * self.B_cross

    def covariances(self, k: float, times) -> list[np.ndarray]:
        """C(s) at the given scaled times, from the ideal gas at s = 0 (module docstring)."""
        try:
            k = float(k)
        except (TypeError, ValueError):
            raise ParameterError(f"k = {k!r} is not a number") from None
        if not (k != 0 and math.isfinite(k)):
            raise ParameterError(f"k = {k!r} is invalid: the ring's k = 0 mode is the fixed "
                                 "total mass; valid: finite k != 0")
        times = np.asarray(times, dtype=float)
        if times.size == 0 or not (np.all(np.isfinite(times)) and np.all(times >= 0)) or \
                times.max() > MAX_TIME:
            raise ParameterError(f"times must lie in [0, {MAX_TIME:g}] (scaled time)")
        L = self.operator(k)
        B = self.noise(k).astype(complex)
        C0 = np.diag(self.counts).astype(complex)
        s_max = float(times.max())
        if s_max == 0:
            return [C0.copy() for _ in times]
        # the ladder reaches the longest increment between the sorted times, no further
        h_max = float(np.max(np.diff(np.concatenate(([0.0], np.sort(times))))))
        rate = float(np.abs(L).sum(axis=1).max())            # bounds the spectral radius
        levels = max(0, math.ceil(math.log2(h_max * rate / STEP_RATE)))
        base = h_max / 2 ** levels
        ladder = [_flow_map(L, B, base)]
        for _ in range(levels):
            E, Q = ladder[-1]
            ladder.append((E @ E, E @ Q @ E.conj().T + Q))
        maps: dict[float, tuple[np.ndarray, np.ndarray]] = {}

        def increment(h: float) -> tuple[np.ndarray, np.ndarray]:
            # the flow map over h: the ladder's maps for its bits in units of base, then the
            # rest; one per distinct increment (a uniform list of times needs one)
            key = round(h, 12)
            if key not in maps:
                m = min(int(math.floor(h / base * (1 + 1e-12))), 2 ** levels)
                E_h, Q_h = np.eye(L.shape[0], dtype=complex), np.zeros_like(C0)
                for j, (E, Q) in enumerate(ladder):
                    if (m >> j) & 1:
                        E_h, Q_h = E @ E_h, E @ Q_h @ E.conj().T + Q
                rest = float(h - m * base)
                if rest > 1e-14 * max(1.0, h):
                    E, Q = _flow_map(L, B, rest)
                    E_h, Q_h = E @ E_h, E @ Q_h @ E.conj().T + Q
                maps[key] = (E_h, Q_h)
            return maps[key]

        # in increasing s, each C from the one before (the maps compose exactly)
        out: list[np.ndarray] = [C0] * times.size
        C, s_prev = C0, 0.0
        for i in np.argsort(times, kind="stable"):
            h = float(times[i] - s_prev)
            if h > 1e-14 * max(1.0, float(times[i])):
                E, Q = increment(h)
                C = E @ C @ E.conj().T + Q
                C = 0.5 * (C + C.conj().T)
                s_prev = float(times[i])
            out[i] = C
        return out

    def structure_factor(self, k: float, times) -> np.ndarray:
        """S(k, s) = 1^T C(s) 1 (per particle; 1 at s = 0)."""
        return np.array([float(C.sum().real) for C in self.covariances(k, times)])


def _flow_map(L: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(E, Q) of one step h of dC/ds = L C + C L^H + B: C(h) = E C(0) E^H + Q with E = e^{Lh}
    and Q = int_0^h e^{Lu} B e^{L^H u} du, by Van Loan's block exponential
    exp([[L, B], [0, -L^H]] h) = [[E, F12], [0, e^{-L^H h}]]: Q = F12 E^H."""
    n = L.shape[0]
    H = np.zeros((2 * n, 2 * n), dtype=complex)
    H[:n, :n] = L
    H[:n, n:] = B
    H[n:, n:] = -L.conj().T
    F = scipy.linalg.expm(H * h)
    E = F[:n, :n]
    return E, F[:n, n:] @ E.conj().T
