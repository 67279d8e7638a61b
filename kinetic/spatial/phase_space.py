"""The full kinetic equation in phase space, P(x, v, t), on py-pde grids: a ring, or walls.

    dP/dt + v dP/dx = (1/tau) d(vP)/dv + (T_F/tau) d2P/dv2 + Q(P, P)

on ``CartesianGrid([[0, L], [-vmax, vmax]], [nx, nv], periodic=[True, False])`` (axis 0 is x,
axis 1 is v; a ring), or the same grid with ``periodic=[False, False]`` and walls at x = 0 and
L (:class:`kinetic.spatial.boundary.Boundary`: specular or thermal; given to the PDE, the
tracker and :func:`phase_space_grid`). P is normalised to the number density in phase space:
int P dv = n(x).

Pieces (one copy of every kernel, shared with the homogeneous solver):

* py-pde operators ``fpb_bath`` and ``free_streaming``, registered for ``CartesianGrid`` with
  py-pde's backend registry, so ``grid.make_operator("fpb_bath", bc, tau=.., T_F=..)`` and
  ``field.apply_operator(...)`` work like py-pde's own operators. Both impose their boundary
  conditions themselves (periodic x or the walls given as ``boundary=``, zero flux through the
  v edges), so the ghost cells that py-pde fills are not read; any ``bc`` (e.g.
  ``"auto_periodic_neumann"``) is accepted.
* :class:`FokkerPlanckBoltzmannPDE`, a ``pde.PDEBase`` with ``evolution_rate`` and
  ``make_evolution_rate``, so py-pde's own solvers can run it (the baseline).
* :class:`StrangSplittingSolver` (registered as ``"fpb-strang"``): Strang splitting of free
  streaming (explicit, exact-shift limited finite volumes) around the local bath + collision
  step, which is the homogeneous solver's ETD-RK2 step applied to every x cell (bath exact and
  implicit; collisions explicit). Second order; tau imposes no step limit; mass and momentum
  conserved to round-off; positivity kept by rejecting and halving steps.
* :class:`MomentsTracker`, a py-pde tracker of n(x,t), u(x,t), T(x,t), q(x,t), E(t), W(t),
  the heat each wall puts in and the energy-balance residual.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pde
from pde.backends.numpy.backend import NumpyBackend
from pde.solvers.base import SolverBase
from pde.trackers.base import TrackerBase
from threadpoolctl import threadpool_limits

from ..grid import VelocityGrid, checked_count
from ..homogeneous.solver import DEFAULT_RTOL, HomogeneousSolver
from ..homogeneous.steady import steady_state
from ..kernels.bath import bath_band_rows, bath_bands
from ..kernels.collision import collision_rows
from ..kernels.transport import streaming_rate_rows
from ..kernels.walls import streaming_rate_walls
from ..moments import row_heat_flux, row_moments
from ..operators import CollisionOperator
from ..params import SCALE_MAX, SCALE_MIN, ParameterError, Parameters
from .boundary import RING, Boundary
from .resolution import resolution
from .splitting import AdaptiveSplitting
from .streaming import Streaming

MIN_NX = 4
MAX_NX = 2 ** 24


def velocity_grid_of(grid: pde.CartesianGrid) -> VelocityGrid:
    """The :class:`VelocityGrid` of axis 1 of a phase-space grid (uniform, symmetric)."""
    if not isinstance(grid, pde.CartesianGrid) or grid.dim != 2:
        raise ParameterError("the phase-space grid must be a 2D CartesianGrid (x, v)")
    if grid.periodic[1]:
        raise ParameterError("the phase-space grid must not be periodic in v")
    lo, hi = grid.axes_bounds[1]
    if abs(lo + hi) > 1e-12 * max(abs(lo), abs(hi)):
        raise ParameterError(f"the velocity axis must be symmetric, got [{lo:g}, {hi:g}]")
    if grid.shape[0] < MIN_NX:
        raise ParameterError(f"nx = {grid.shape[0]} is invalid; valid range: integer >= {MIN_NX}")
    return VelocityGrid(grid.shape[1], hi, getattr(grid, "velocity_order", 2))


def phase_space_grid(length: float, nx: int, vgrid: VelocityGrid,
                     boundary: Boundary = RING) -> pde.CartesianGrid:
    """The (x, v) grid of ``length`` in ``nx`` cells (length in [1e-30, 1e30], nx an integer
    in [4, 2^24]) times ``vgrid``: periodic in x for a ring (the default ``boundary``), not
    periodic between walls. The grid carries ``vgrid.order`` as ``velocity_order``."""
    try:
        L = float(length)
    except (TypeError, ValueError):
        L = math.nan
    if not (SCALE_MIN <= L <= SCALE_MAX) or isinstance(length, bool):
        raise ParameterError(f"length = {length!r} is invalid; valid range [{SCALE_MIN:g}, "
                             f"{SCALE_MAX:g}]")
    n = checked_count("nx", nx, MIN_NX, MAX_NX)
    if not isinstance(vgrid, VelocityGrid):
        raise ParameterError(f"vgrid = {vgrid!r} is invalid; valid: a VelocityGrid")
    if not isinstance(boundary, Boundary):
        raise ParameterError(f"boundary = {boundary!r} is invalid; valid: a Boundary")
    grid = pde.CartesianGrid([[0.0, L], [-vgrid.vmax, vgrid.vmax]], [n, vgrid.nv],
                             periodic=[boundary.periodic, False])
    # the order of the velocity discretisation travels with the grid (velocity_grid_of)
    grid.velocity_order = vgrid.order
    return grid


def check_boundary(grid: pde.CartesianGrid, boundary: Boundary) -> None:
    """Refuse a boundary that the grid's x axis does not have (periodic for a ring only)."""
    if not isinstance(boundary, Boundary):
        raise ParameterError(f"boundary = {boundary!r} is invalid; valid: a Boundary")
    if bool(grid.periodic[0]) != boundary.periodic:
        raise ParameterError("the grid is " + ("periodic" if grid.periodic[0] else
                             "not periodic") + f" in x, the boundary is {boundary.describe()}: "
                             "make the grid with phase_space_grid(..., boundary)")


def streaming_of(grid: pde.CartesianGrid, boundary: Boundary = RING) -> Streaming:
    """The free streaming of ``grid`` with ``boundary`` (:class:`Streaming`)."""
    check_boundary(grid, boundary)
    vg = velocity_grid_of(grid)
    return Streaming(vg.v, float(grid.discretization[0]), vg.dv, boundary)


# ---------------------------------------------------------------- py-pde operator registry
def _make_bath_operator(grid: pde.CartesianGrid, *, tau: float, T_F: float, backend=None):
    """py-pde factory: the bath operator on every x row (zero flux through the v edges)."""
    vg = velocity_grid_of(grid)
    bands = bath_bands(vg.v, T_F, tau, vg.order)

    @numba.njit
    def apply(arr_full, out, args=None):
        bath_band_rows(np.ascontiguousarray(arr_full[1:-1, 1:-1]), bands, out)

    return apply


def _make_streaming_operator(grid: pde.CartesianGrid, *, boundary: Boundary = RING,
                             backend=None):
    """py-pde factory: -v dP/dx, limited upwind finite volumes, periodic in x or between the
    walls of ``boundary``."""
    st = streaming_of(grid, boundary)
    v, dx = st.v, st.dx
    if st.periodic:
        @numba.njit
        def apply(arr_full, out, args=None):
            streaming_rate_rows(np.ascontiguousarray(arr_full[1:-1, 1:-1]), v, dx, out)

        return apply
    (left, right), (eL, eR) = st.codes, st.emit

    @numba.njit
    def apply_walls(arr_full, out, args=None):
        streaming_rate_walls(np.ascontiguousarray(arr_full[1:-1, 1:-1]), v, dx, left, right,
                             eL, eR, out, np.zeros((2, 4)))

    return apply_walls


NumpyBackend.register_operator(pde.CartesianGrid, "fpb_bath", _make_bath_operator)
NumpyBackend.register_operator(pde.CartesianGrid, "free_streaming", _make_streaming_operator)


# ---------------------------------------------------------------------------- the PDE
class FokkerPlanckBoltzmannPDE(pde.PDEBase):
    """dP/dt = -v dP/dx + (1/tau) d(vP)/dv + (T_F/tau) d2P/dv2 + Q(P, P) on (x, v), on a ring
    or between the walls of ``boundary`` (:class:`kinetic.spatial.boundary.Boundary`; the
    grid must be made with the same boundary, :func:`phase_space_grid`)."""

    check_implementation = False

    def __init__(self, params: Parameters, bc="auto_periodic_neumann", parallel: bool = True,
                 boundary: Boundary = RING):
        super().__init__()
        if not isinstance(boundary, Boundary):
            raise ParameterError(f"boundary = {boundary!r} is invalid; valid: a Boundary")
        self.params = params
        self.bc = bc
        self.parallel = parallel
        self.boundary = boundary
        self._cache: dict = {}

    def _parts(self, grid: pde.CartesianGrid) -> dict:
        key = id(grid)
        if key not in self._cache:
            vg = velocity_grid_of(grid)
            self._cache[key] = {
                "vgrid": vg, "dx": grid.discretization[0],
                "streaming": streaming_of(grid, self.boundary),
                "collision": CollisionOperator(self.params, vg, parallel=self.parallel),
                "bath": bath_bands(vg.v, self.params.T_F, self.params.tau, vg.order)}
        return self._cache[key]

    def evolution_rate(self, state: pde.ScalarField, t: float = 0) -> pde.ScalarField:
        """The right-hand side, through py-pde's operator machinery."""
        grid = state.grid
        parts = self._parts(grid)
        rate = state.apply_operator("free_streaming", self.bc, boundary=self.boundary)
        if not self.params.free_cooling:
            rate += state.apply_operator("fpb_bath", self.bc, tau=self.params.tau,
                                         T_F=self.params.T_F)
        rate.data += parts["collision"](state.data)
        return rate

    def make_evolution_rate(self, state: pde.ScalarField, backend: str = "numba"):
        """A compiled right-hand side ``rhs(state_data, t) -> rate`` built from the same
        numba kernels (usable from python and from py-pde's compiled steppers)."""
        parts = self._parts(state.grid)
        v = parts["vgrid"].v
        dx = float(parts["dx"])
        bands = parts["bath"]
        rate, active, hi_off, hi_w, lo_off, lo_w = parts["collision"].tables
        with_bath = not self.params.free_cooling
        st = parts["streaming"]
        ring = st.periodic
        (left, right), (eL, eR) = ((0, 0), (v, v)) if ring else (st.codes, st.emit)

        @numba.njit
        def rhs(state_data, t=0.0):
            data = np.ascontiguousarray(state_data)
            out = np.empty_like(data)
            tmp = np.empty_like(data)
            if ring:
                streaming_rate_rows(data, v, dx, out)
            else:
                streaming_rate_walls(data, v, dx, left, right, eL, eR, out, np.zeros((2, 4)))
            if with_bath:
                bath_band_rows(data, bands, tmp)
                out += tmp
            collision_rows(data, rate, active, hi_off, hi_w, lo_off, lo_w, tmp)
            out += tmp
            return out

        return rhs

    def _make_pde_rhs_numba(self, state, **kwargs):  # pragma: no cover - py-pde < 0.45 path
        return self.make_evolution_rate(state)


# ------------------------------------------------------------------------- our solver
class StrangSplittingSolver(SolverBase):
    """Strang splitting: half free streaming, one local ETD-RK2 step (bath implicit and exact,
    collisions explicit; the homogeneous solver's step on every x cell), half free streaming.

    The step ``dt`` (given to ``solve``/``Controller``) must satisfy the transport CFL condition
    vmax dt / dx <= 1. The local step is error-controlled like the homogeneous solver's
    (:meth:`HomogeneousSolver._segment`: dyadic sub-steps dt / 2^k, the embedded error's norm,
    max over the x cells, below ``rtol``; steps that would make P negative are halved).
    ``info`` counts the local sub-steps and rejections and sums the local error estimates; a
    tail that reaches the outer tenth of the velocity range is reported in ``info["warnings"]``
    (the phase-space grid is fixed; it is not extended).

    ``transport="shift"`` (:meth:`_make_shift_stepper`) streams at any CFL and takes the
    steps of :class:`kinetic.spatial.splitting.AdaptiveSplitting` (or steps of at most
    ``shift_step`` with no estimate of their splitting error: the steady states of
    :mod:`kinetic.spatial.steady` measure it by refining the step); its local step is the
    stabilised ETD-RK2 (:func:`kinetic.homogeneous.solver.stabilised_etd_step`), stable at any
    step.
    """

    name = "fpb-strang"

    def __init__(self, pde: FokkerPlanckBoltzmannPDE, *, rtol: float = DEFAULT_RTOL,
                 backend: str = "numpy", local_level: int | None = None,
                 transport: str = "explicit", splitting_state: dict | None = None,
                 shift_step: float | None = None):
        super().__init__(pde, backend="numpy")
        if shift_step is not None and (transport != "shift" or not shift_step > 0):
            raise ParameterError(f"shift_step = {shift_step!r} is invalid; valid: a step > 0 "
                                 "with transport = \"shift\"")
        self.shift_step = shift_step
        if transport not in TRANSPORTS:
            raise ParameterError(f"transport = {transport!r} is invalid; valid: "
                                 f"{', '.join(TRANSPORTS)}")
        self.rtol = rtol
        self.transport = transport
        self.info["transport"] = transport
        self.info["local_level"] = local_level
        self.info["rejected_steps"] = 0
        self.info["local_substeps"] = 0
        self.info["step_error_estimate"] = 0.0
        self.info["warnings"] = []
        self.info["splitting"] = dict(splitting_state or {})

    def _make_inner_stepper(self, state: pde.ScalarField):
        if self.transport == "shift":
            return self._make_shift_stepper(state)
        grid = state.grid
        vg = velocity_grid_of(grid)
        dx = grid.discretization[0]
        dt = float(self.info["dt"])
        cfl_x = vg.vmax * dt / dx
        if cfl_x > 1.0 + 1e-12:
            raise ParameterError(f"dt = {dt:g} violates the transport CFL condition: "
                                 f"vmax dt/dx = {cfl_x:.3g} > 1 (need dt <= {dx / vg.vmax:.3g})")
        local = HomogeneousSolver(self.pde.params, vg, rtol=self.rtol,
                                  parallel=self.pde.parallel, scaled_cooling=False)
        local.extend = False
        half_shift = 0.5 * dt * vg.v / dx
        stream = self.pde._parts(grid)["streaming"]
        info = self.info
        counts = {"steps": 0, "rejected": 0, "extensions": 0}
        local_state = {"level": info["local_level"], "error_sum": 0.0, "warned": 0.0,
                       "t": 0.0}

        def warn(message: str) -> None:
            info["warnings"].append(message)

        def local_step(P: np.ndarray, t: float) -> np.ndarray:
            local_state["P"] = P
            local_state["t"] = t
            local._segment(local_state, dt, counts, warn)
            info["local_substeps"] = counts["steps"]
            info["rejected_steps"] = counts["rejected"]
            info["step_error_estimate"] = local_state["error_sum"]
            info["local_level"] = local_state["level"]
            return local_state["P"]

        def stepper(state_data: np.ndarray, t_start: float, t_end: float) -> float:
            steps = max(1, round((t_end - t_start) / dt))
            P = np.ascontiguousarray(state_data, dtype=np.float64)
            buf = np.empty_like(P)
            # the collision kernel uses numba's threads; a threaded BLAS for the small
            # exponential-matrix products competes with them (measured: 1.6x slower)
            with threadpool_limits(1, user_api="blas"):
                for k in range(steps):
                    stream(P, half_shift, buf)
                    P = local_step(buf, t_start + k * dt)
                    stream(P, half_shift, buf)
                    P, buf = buf, P
            state_data[...] = P
            info["steps"] += steps
            return t_start + steps * dt

        return stepper

    def _shift_controller(self, grid: pde.CartesianGrid) -> tuple[AdaptiveSplitting, dict]:
        """The split-step controller of ``transport="shift"`` on ``grid``
        (:class:`kinetic.spatial.splitting.AdaptiveSplitting` around the stabilised local step;
        it counts into :attr:`info`) and the local step's state. :meth:`_make_shift_stepper`
        advances with it; :func:`kinetic.spatial.transport_choice.choose_transport` probes
        its splitting error."""
        vg = velocity_grid_of(grid)
        dx = float(grid.discretization[0])
        local = HomogeneousSolver(self.pde.params, vg, rtol=self.rtol,
                                  parallel=self.pde.parallel, scaled_cooling=False,
                                  stabilised=True)
        local.extend = False
        info = self.info
        counts = {"steps": info["local_substeps"], "rejected": info["rejected_steps"],
                  "extensions": 0}
        local_state = {"error_sum": info["step_error_estimate"], "warned": 0.0, "t": 0.0}

        def warn(message: str) -> None:
            info["warnings"].append(message)

        def local_step(P: np.ndarray, h: float, st: dict) -> np.ndarray:
            lh = st["local_h"]
            local_state["P"] = P
            level = None if lh is None else max(0, math.ceil(math.log2(h / lh) - 1e-9))
            if level is not None and level > 0 and st.get("local_grow", 0.0) >= 2.0:
                level -= 1      # the last sub-step could have been twice as long
            local_state["level"] = level
            local._segment(local_state, h, counts, warn)
            st["local_h"] = math.ldexp(h, -local_state["level"])
            st["local_grow"] = float(local_state.get("grow", 0.0))
            info["local_substeps"] = counts["steps"]
            info["rejected_steps"] = counts["rejected"]
            info["step_error_estimate"] = local_state["error_sum"]
            return local_state["P"]

        params = self.pde.params
        controller = AdaptiveSplitting(
            local_step, vg.v, dx, vg.dv, self.rtol, state=info["splitting"],
            cfl_step=dx / vg.vmax,
            exact=params.r == 1.0 and params.free_cooling,
            stream=self.pde._parts(grid)["streaming"], fixed_step=self.shift_step)
        info["splitting"] = controller.state
        return controller, local_state

    def _make_shift_stepper(self, state: pde.ScalarField):
        """Transport at any CFL (:mod:`kinetic.spatial.splitting`): the steps are set by the
        splitting error and the local step's error (stabilised collisions, so no stability
        bound), not by dx / vmax; ``dt`` is not used."""
        controller, local_state = self._shift_controller(state.grid)
        info = self.info

        def stepper(state_data: np.ndarray, t_start: float, t_end: float) -> float:
            if not t_end > t_start:
                return t_start
            P = np.ascontiguousarray(state_data, dtype=np.float64)
            local_state["t"] = t_start
            before = controller.state["split_steps"]
            with threadpool_limits(1, user_api="blas"):
                P = controller.advance(P, t_end - t_start)
            state_data[...] = P
            info["steps"] += controller.state["split_steps"] - before
            return t_end

        return stepper


#: the transports of :class:`StrangSplittingSolver`: ``explicit`` (a fixed step within
#: vmax dt / dx <= 1) and ``shift`` (any CFL, adaptive splitting steps,
#: :mod:`kinetic.spatial.splitting`); runs from a configuration choose between them by
#: default (``transport = "auto"``, :mod:`kinetic.spatial.transport_choice`)
TRANSPORTS = ("shift", "explicit")


def default_dt(params: Parameters, grid: pde.CartesianGrid, P: np.ndarray | None = None,
               cfl: float = 0.5) -> float:
    """The transport CFL step dx / vmax, or less where the collision frequency requires it."""
    vg = velocity_grid_of(grid)
    dt = grid.discretization[0] / vg.vmax
    if P is not None and params.r < 1.0:
        nu = CollisionOperator(params, vg).max_frequency(P)
        if nu > 0:
            dt = min(dt, 4 * cfl / nu)
    return dt


# ------------------------------------------------------------------------- tracker
class MomentsTracker(TrackerBase):
    """Records n(x,t), u(x,t), T(x,t) and the heat flux q(x,t) per x cell, E(t) and W(t) per
    particle, the heat that each wall puts in per particle and unit time (``wall_heat_left``,
    ``wall_heat_right``; zero on a ring and at a specular wall), what the grid resolves
    (:func:`kinetic.spatial.resolution.resolution`; ``resolution`` keeps the per-cell measures
    of every record) and the global energy-balance residual

        dE/dt - [(T_F - 2E)/tau + wall heat - W]

    with dE/dt of the discrete right-hand side (free streaming conserves the energy of a ring
    exactly; between walls its energy rate is the walls' heat, from the same boundary fluxes).
    Pass the run's ``boundary`` (:class:`kinetic.spatial.boundary.Boundary`)."""

    def __init__(self, params: Parameters, interrupts=1, boundary: Boundary = RING):
        super().__init__(interrupts=interrupts)
        self.params = params
        self.boundary = boundary
        self.times: list[float] = []
        self.density: list[np.ndarray] = []
        self.velocity: list[np.ndarray] = []
        self.temperature: list[np.ndarray] = []
        self.heat_flux: list[np.ndarray] = []
        self.energy: list[float] = []
        self.dissipation: list[float] = []
        self.wall_heat_left: list[float] = []
        self.wall_heat_right: list[float] = []
        self.energy_balance_residual: list[float] = []
        self.resolution: list[dict] = []
        self._ops: dict = {}

    def handle(self, field: pde.ScalarField, t: float) -> None:
        if self.times and t <= self.times[-1]:
            return                      # once per time (a run continued from its last record)
        grid = field.grid
        vg = velocity_grid_of(grid)
        if "coll" not in self._ops:
            self._ops["coll"] = CollisionOperator(self.params, vg)
            self._ops["bath"] = bath_bands(vg.v, self.params.T_F, self.params.tau, vg.order)
            self._ops["streaming"] = streaming_of(grid, self.boundary)
        P = field.data
        m = row_moments(P, vg.v)
        dx = grid.discretization[0]
        N = float(m["density"].sum() * dx)
        E = float((0.5 * vg.v ** 2 * P).sum() * vg.dv * dx / N)
        W = float(self._ops["coll"].dissipation(P).sum() * dx / N)
        rate = self._ops["coll"](P)
        if not self.params.free_cooling:
            tmp = np.empty_like(rate)
            bath_band_rows(np.ascontiguousarray(P), self._ops["bath"], tmp)
            rate += tmp
        heat = {"heat_left": 0.0, "heat_right": 0.0}
        if not self.boundary.periodic:
            st = self._ops["streaming"]
            rate += st.rate(P)
            heat = st.wall_fluxes(P)
        dEdt = float((0.5 * vg.v ** 2 * rate).sum() * vg.dv * dx / N)
        bath = 0.0 if self.params.free_cooling else (self.params.T_F - 2 * E) / self.params.tau
        walls = (heat["heat_left"] + heat["heat_right"]) / N
        self.times.append(float(t))
        self.density.append(m["density"])
        self.velocity.append(m["velocity"])
        self.temperature.append(m["temperature"])
        self.heat_flux.append(row_heat_flux(P, vg.v, m["velocity"]))
        self.energy.append(E)
        self.dissipation.append(W)
        self.wall_heat_left.append(heat["heat_left"] / N)
        self.wall_heat_right.append(heat["heat_right"] / N)
        self.energy_balance_residual.append(dEdt - (bath + walls - W))
        self.resolution.append(resolution(P, vg.v))

    def series(self) -> dict[str, np.ndarray]:
        return {"t": np.asarray(self.times), "density": np.asarray(self.density),
                "velocity": np.asarray(self.velocity),
                "temperature": np.asarray(self.temperature),
                "heat_flux": np.asarray(self.heat_flux),
                "energy": np.asarray(self.energy), "dissipation": np.asarray(self.dissipation),
                "wall_heat_left": np.asarray(self.wall_heat_left),
                "wall_heat_right": np.asarray(self.wall_heat_right),
                "energy_balance_residual": np.asarray(self.energy_balance_residual),
                **{k: np.asarray([r[k] for r in self.resolution])
                   for k in ("thermal_width_cells", "peak_width_cells", "max_density")}}


# ------------------------------------------------------------------------- initial states
def converged_homogeneous_state(params: Parameters, vg: VelocityGrid) -> np.ndarray:
    """P of the homogeneous steady state on ``vg``; on an order-4 grid whose steady state is
    not a distribution (too much negative mass) a ParameterError that says what to change."""
    st = steady_state(params, vg)
    if vg.order == 4 and not st.converged:
        raise ParameterError(st.message)
    return st.P


def homogeneous_initial_state(params: Parameters, grid: pde.CartesianGrid, *,
                              mode: int | None = None, amplitude: float = 0.0,
                              random: float | None = None, seed: int = 0,
                              temperature: float | None = None) -> pde.ScalarField:
    """A uniform state times a density perturbation 1 + A sin(2 pi m x/L) (m an integer in
    [1, nx/2): a higher mode would alias on the grid) or 1 + eps xi(x) (xi uniform in [-1, 1],
    zero mean, from ``seed``). The uniform state is the Gaussian at ``temperature`` if it is
    given, else the homogeneous steady state (Newton; the Gaussian at T_F without a bath). The
    total number of particles is that of the unperturbed state."""
    vg = velocity_grid_of(grid)
    if temperature is not None:
        T0 = float(temperature)
        if not (T0 > 0 and math.isfinite(T0)):
            raise ParameterError(f"temperature = {temperature!r} is invalid; valid range "
                                 "(0, inf)")
        Pv = vg.gaussian(params.density, T0)
    elif params.free_cooling:
        Pv = vg.gaussian(params.density, params.T_F)
    else:
        Pv = converged_homogeneous_state(params, vg)
    x = grid.axes_coords[0]
    L = grid.axes_bounds[0][1] - grid.axes_bounds[0][0]
    profile = np.ones_like(x)
    if mode is not None:
        highest = (x.size + 1) // 2 - 1
        if isinstance(mode, bool) or int(mode) != mode or not 1 <= mode <= highest:
            raise ParameterError(f"perturbation mode = {mode!r} is invalid; valid: integer in "
                                 f"[1, {highest}] (below nx/2 = {x.size / 2:g}: a higher mode "
                                 "aliases on the x grid)")
        profile = profile + amplitude * np.sin(2 * np.pi * int(mode) * x / L)
    if random is not None:
        xi = np.random.default_rng(seed).uniform(-1.0, 1.0, x.size)
        profile = profile + random * (xi - xi.mean())
    if np.any(profile < 0):
        raise ParameterError("the perturbation makes P negative (1 + perturbation < 0 "
                             f"somewhere; min {profile.min():.3g}); reduce its amplitude")
    return pde.ScalarField(grid, profile[:, None] * Pv[None, :])


def solve(params: Parameters, state: pde.ScalarField, t_end: float, *, dt: float | None = None,
          trackers=None, cfl: float = 0.5, rtol: float = DEFAULT_RTOL,
          transport: str = "explicit", boundary: Boundary = RING) -> pde.ScalarField:
    """Run :class:`StrangSplittingSolver` with py-pde's Controller and the given trackers
    (``rtol`` bounds the splitting error and the local step's error; with
    ``transport="explicit"`` the fixed step is ``dt``, by default the CFL step bounded by
    ``cfl``). To let the cost decide between ``"explicit"`` and ``"shift"``, as the command
    line's ``transport = "auto"`` does, pass
    ``kinetic.spatial.transport_choice.choose_transport(...).transport``. ``boundary``: the
    walls (the grid must have them, :func:`phase_space_grid`)."""
    eq = FokkerPlanckBoltzmannPDE(params, boundary=boundary)
    if dt is None:
        dt = default_dt(params, state.grid, state.data, cfl)
    solver = StrangSplittingSolver(eq, rtol=rtol, transport=transport)
    controller = pde.Controller(solver, t_range=t_end, tracker=trackers)
    return controller.run(state, dt=dt)
