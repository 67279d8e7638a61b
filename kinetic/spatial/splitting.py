"""Adaptive Strang splitting of free streaming and the local step, at any transport CFL.

One split step of size h is

    P -> S(h/2) L(h) S(h/2) P,

with S the free streaming (:func:`kinetic.kernels.transport.stream_rows`: the integer part of
the shift v h / dx exact, the fraction by the limited MUSCL-Hancock flux, so any CFL is stable,
mass is conserved to round-off in every velocity column and positivity is kept) and L the local
bath + collision step (the homogeneous solver's stabilised ETD-RK2 step on every x cell,
error-controlled on its own; bath exact, collisions explicit and stabilised).

Each segment between two records is advanced in dyadic steps h = segment / 2^level, so every
record time is hit exactly. The local step is stable at any h (its explicit collisions are
stabilised where h nu > 1, :mod:`kinetic.kernels.stabiliser`) and controls its own error by
sub-steps, so the split step is bounded only by the splitting error, estimated by step
doubling: one step of h against two of h/2. For order 2 their difference is 3/4 of the error
of one step of h (the fine pair's is a quarter of it), and 4/3 of it is what the plain steps
of h that follow are charged. Its norm is taken on the hydrodynamic fields that a run reports
(the density, momentum and energy densities, per x cell), relative to their departure from
homogeneity (the splitting is exact on a homogeneous state; the local step's own controller
bounds the homogeneous error):

    err = max_f || d_f - mean(d_f) ||_2 / (s_f a),
    a = max(FLOOR, max_f || f - mean(f) ||_2 / s_f),

f in (n, j = n u, e = n <v^2>) with the scales s_n = mean(n), s_j = sqrt(mean(n) mean(e)),
s_e = mean(e): the error of every field against one inhomogeneity amplitude a. The pair is
accepted when err <= rtol, and the step is refined by the usual factor 0.9 (rtol / err)^(1/3)
when not. The estimate is made at the first step and then after every ``CHECK_EVERY`` steps;
between estimates the level holds, and it may coarsen by one at an estimate where the next
step's time is aligned to the coarser grid (level 0, h = segment, is the coarsest).

The split step never refines below the explicit transport's step dx / vmax: there the
difference of one and two steps is dominated by the transport's reconstruction error, which does
not fall with h; a pair above rtol at that step is accepted and counted
(``split_floor_hits``). Where the splitting is exact (r = 1 without a bath: the local step is
the identity) no estimate is made.

With ``fixed_step`` the controller makes no estimate: every segment is cut into the dyadic
steps segment / 2^level no longer than it (the steady states of
:mod:`kinetic.spatial.steady`, whose splitting error is measured by refining the step and
stepping again, not per step).

``split_error_sum`` adds up every step's estimate (the last one made, for the steps between
two estimates): a bound on the accumulated splitting error of the fields, in the same relative
norm, where errors add rather than grow.

Everything the controller carries between segments (the split level, the local sub-step) is in
:attr:`AdaptiveSplitting.state` and goes into the checkpoint, so a resumed run repeats the
uninterrupted one bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..kernels.transport import stream_rows

#: the estimate of the fewest split steps a run can take, for refusing runs beyond MAX_STEPS:
#: a split step of this many mean collision times (the longest measured at the paper's scale
#: are about 2)
LONG_STEP_COLLISIONS = 10.0
#: steps between two estimates of the splitting error within one segment
CHECK_EVERY = 16
#: the perturbation below which the splitting error is measured against FLOOR |mean|
FLOOR = 1e-10


def field_moments(P: np.ndarray, v: np.ndarray, dv: float) -> tuple[np.ndarray, ...]:
    """n, n u and n <v^2> per x cell (rows of P)."""
    return P.sum(axis=1) * dv, P @ v * dv, P @ (v * v) * dv


def splitting_error_norm(diff: np.ndarray, P: np.ndarray, v: np.ndarray, dv: float) -> float:
    """The relative norm of an error ``diff`` of the hydrodynamic fields (module docstring):
    each field's error (its x-mean removed: the homogeneous part is the local step's) in units
    of its scale (n: mean n; j: sqrt(mean n mean e); e: mean e), over the inhomogeneity
    amplitude, the largest relative spread of the three fields (at least FLOOR)."""
    fields = field_moments(P, v, dv)
    errors = field_moments(diff, v, dv)
    n_mean, e_mean = abs(float(fields[0].mean())), abs(float(fields[2].mean()))
    scales = (n_mean, math.sqrt(n_mean * e_mean), e_mean)
    if not min(scales) > 0:
        return 0.0
    amplitude = FLOOR
    for f, scale in zip(fields, scales, strict=True):
        amplitude = max(amplitude, float(np.sqrt(np.mean((f - f.mean()) ** 2))) / scale)
    worst = 0.0
    for d, scale in zip(errors, scales, strict=True):
        d = d - d.mean()
        worst = max(worst, float(np.sqrt(np.mean(d * d))) / (scale * amplitude))
    return worst


class AdaptiveSplitting:
    """The split-step controller (module docstring).

    Parameters
    ----------
    local_step : ``local_step(P, h, state) -> P`` advances the local part by h (error
        controlled inside; ``state`` is this object's :attr:`state`). It may return
        ``(P, token)`` instead: ``on_accept(token)`` is then called for every local step that
        the accepted solution is made of, in order (the scaled free-cooling run commits its
        change of the thermal scale and of real time this way; the coarse step of a doubling
        pair and rejected pairs are never committed).
    v, dx, dv : the velocity cell centres and the cell widths.
    max_frequency : ``nu_max(P)``, the largest collision loss frequency of a state (0 if
        there are no collisions).
    rtol : the splitting error accepted per step (norm above).
    stream : ``stream(P, shift, out)``, the free streaming by ``shift`` cells per column
        (default :func:`~kinetic.kernels.transport.stream_rows`, a ring; walls:
        :class:`kinetic.spatial.streaming.Streaming`).
    fixed_step : take steps of at most this length and make no error estimate (module
        docstring).
    """

    def __init__(self, local_step: Callable, v: np.ndarray, dx: float, dv: float, rtol: float,
                 state: dict | None = None, cfl_step: float = 0.0, exact: bool = False,
                 on_accept: Callable | None = None, stream: Callable = stream_rows,
                 fixed_step: float | None = None):
        self.local_step = local_step
        self.stream = stream
        self.fixed_step = fixed_step
        self.on_accept = on_accept
        self._token = None
        self.cfl_step = cfl_step
        self.exact = exact
        self.v = v
        self.dx = dx
        self.dv = dv
        self.rtol = rtol
        self.state = {"split_level": None, "local_h": None, "split_error_sum": 0.0,
                      "split_steps": 0, "split_rejected": 0, "split_estimates": 0,
                      "since_check": CHECK_EVERY,
                      "split_floor_hits": 0, "split_error_step": 0.0}
        if state:
            self.state.update(state)
        self._buf: np.ndarray | None = None

    def strang(self, P: np.ndarray, h: float) -> np.ndarray:
        """S(h/2) L(h) S(h/2) P (a new array)."""
        if self._buf is None or self._buf.shape != P.shape:
            self._buf = np.empty_like(P)
        half = 0.5 * h * self.v / self.dx
        buf = self._buf
        self.stream(P, half, buf)
        Q = self.local_step(buf, h, self.state)
        self._token = None
        if isinstance(Q, tuple):
            Q, self._token = Q
        out = np.empty_like(P)
        self.stream(np.ascontiguousarray(Q), half, out)
        return out

    def advance(self, P: np.ndarray, segment: float) -> np.ndarray:
        """Advance P over one segment (from a record to the next) in dyadic steps
        segment / 2^level."""
        piece = segment
        st = self.state
        # the finest split step is the explicit transport's CFL step: below it the estimate
        # is dominated by the transport's reconstruction error, which does not fall with h
        finest = max(0, math.floor(math.log2(piece / self.cfl_step))) if \
            0 < self.cfl_step < piece else 0
        level = min(st["split_level"] or 0, finest)
        fixed = self.fixed_step is not None
        if fixed:
            level = max(0, math.ceil(math.log2(piece / self.fixed_step) - 1e-12))
        depth = level                       # position counted in steps of piece / 2^depth
        pos = 0
        while pos < 2 ** depth:
            h = math.ldexp(piece, -level)
            if st["since_check"] >= CHECK_EVERY and not (self.exact or fixed):
                coarse = self.strang(P, h)
                half = self.strang(P, 0.5 * h)
                tokens = [self._token]
                fine = self.strang(half, 0.5 * h)
                tokens.append(self._token)
                # the error of one step of h (the plain steps that follow): for order 2 it
                # is C h^3, and fine - coarse = -(3/4) C h^3
                err = splitting_error_norm((fine - coarse) * (4.0 / 3.0), fine, self.v,
                                           self.dv)
                st["split_estimates"] += 1
                if not err <= self.rtol and level >= finest:
                    st["split_floor_hits"] += 1     # accepted at the CFL step (above)
                elif not err <= self.rtol:
                    st["split_rejected"] += 1
                    grow = 0.9 * (self.rtol / err) ** (1 / 3) if math.isfinite(err) else 0.5
                    level = min(level + max(1, math.ceil(-math.log2(grow))), finest)
                    if level > depth:
                        pos <<= level - depth
                        depth = level
                    continue
                P = fine
                self._commit(*tokens)
                st["split_error_sum"] += 0.25 * err         # the fine pair's error
                st["split_error_step"] = err
                st["since_check"] = 0
                step = 2 ** (depth - level)
                pos += step
                st["split_steps"] += 2
                if level > 0 and pos % (2 * step) == 0 and \
                        (err == 0.0 or 0.9 * (self.rtol / err) ** (1 / 3) >= 2.0):
                    level -= 1
                continue
            P = self.strang(P, h)
            self._commit(self._token)
            pos += 2 ** (depth - level)
            st["split_steps"] += 1
            st["since_check"] += 1
            st["split_error_sum"] += st["split_error_step"]
        st["split_level"] = level
        return P

    def _commit(self, *tokens) -> None:
        if self.on_accept is not None:
            for token in tokens:
                if token is not None:
                    self.on_accept(token)
