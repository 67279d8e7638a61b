"""Phase-space solver: registered operators, exact solutions, homogeneous consistency,
conservation, py-pde baseline, convergence orders, trackers and storage."""

import math

import numpy as np
import pde
import pytest

from kinetic import HomogeneousSolver, ParameterError, Parameters, VelocityGrid
from kinetic.spatial.phase_space import (
    FokkerPlanckBoltzmannPDE,
    MomentsTracker,
    StrangSplittingSolver,
    homogeneous_initial_state,
    phase_space_grid,
    solve,
    velocity_grid_of,
)

FREE = Parameters(r=1.0, tau=math.inf)     # r = 1: Q vanishes identically in 1D


def smooth_state(grid, T0=1.0):
    x, v = grid.axes_coords
    L = grid.axes_bounds[0][1]
    f = (1 + 0.3 * np.sin(2 * np.pi * x / L))[:, None] * np.exp(-v[None, :] ** 2 / (2 * T0))
    return pde.ScalarField(grid, f / np.sqrt(2 * np.pi * T0))


def test_registered_operators_and_rhs_consistency():
    p = Parameters(r=0.6, tau=3.0)
    grid = phase_space_grid(10.0, 16, VelocityGrid(32, 4.0))
    state = smooth_state(grid, T0=0.5)       # not the bath's null vector
    bath = grid.make_operator("fpb_bath", bc="auto_periodic_neumann", tau=3.0, T_F=1.0)
    stream = grid.make_operator("free_streaming", bc="auto_periodic_neumann")
    assert abs(bath(state.data).sum()) < 1e-13 * np.abs(bath(state.data)).sum()
    assert abs(stream(state.data).sum()) < 1e-13 * np.abs(stream(state.data)).sum()
    applied = state.apply_operator("free_streaming", "auto_periodic_neumann")
    assert np.array_equal(applied.data, stream(state.data))
    eq = FokkerPlanckBoltzmannPDE(p)
    eq.check_rhs_consistency(eq.make_evolution_rate(state), state, tol=1e-12)


def test_free_streaming_exact_solution_and_order_in_dx():
    errors = []
    for nx in (32, 64, 128):
        grid = phase_space_grid(10.0, nx, VelocityGrid(16, 2.0))
        state = smooth_state(grid)
        out = solve(FREE, state, 2.5, dt=0.5 * grid.discretization[0] / 2.0)
        x, v = grid.axes_coords
        exact = smooth_state(grid).data * 0
        xs = (x[:, None] - v[None, :] * 2.5) % 10.0
        exact = (1 + 0.3 * np.sin(2 * np.pi * xs / 10.0)) * np.exp(-v[None, :] ** 2 / 2)
        exact /= np.sqrt(2 * np.pi)
        # L1 norm: the MC limiter clips smooth extrema, which costs order in max norm only
        errors.append(np.abs(out.data - exact).mean() / exact.mean())
        assert np.all(out.data >= 0)
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] < 1e-4 and np.all(orders > 1.9), (errors, orders)


def test_velocity_marginal_is_exact_ornstein_uhlenbeck():
    """r = 1 with the bath: int P dx evolves by the bath alone; its variance is
    T(t) = T_F + (T0 - T_F) exp(-2 t / tau)."""
    p = Parameters(r=1.0, tau=0.5, T_F=1.0)
    grid = phase_space_grid(10.0, 16, VelocityGrid(128, 8.0))
    state = smooth_state(grid, T0=0.3)
    out = solve(p, state, 1.0, dt=0.02)
    v = grid.axes_coords[1]
    marginal = out.data.sum(axis=0)
    T = (marginal * v ** 2).sum() / marginal.sum()
    assert abs(T - (1.0 + (0.3 - 1.0) * math.exp(-2 * 1.0 / 0.5))) < 1e-6


def test_homogeneous_state_equals_homogeneous_solver():
    p = Parameters(r=0.7, tau=5.0)
    vg = VelocityGrid(48, 5.0)
    grid = phase_space_grid(8.0, 8, vg)
    P0 = vg.gaussian(1.0, 0.6)
    state = pde.ScalarField(grid, np.tile(P0, (8, 1)))
    dt = 0.0625
    out = solve(p, state, 2.0, dt=dt)
    # the local step is the homogeneous solver's error-controlled segment of length dt
    P = HomogeneousSolver(p, vg, tail_tol=0.99).run(2.0, P0, interval=dt, progress=False).P
    assert np.max(np.abs(out.data - P[None, :])) < 1e-12 * P.max()
    assert np.max(np.abs(out.data - out.data[0])) < 1e-13 * P.max()


def test_mass_and_momentum_conserved_on_the_ring():
    p = Parameters(r=0.5, tau=math.inf)
    grid = phase_space_grid(10.0, 32, VelocityGrid(48, 4.0))
    state = smooth_state(grid)
    x, v = grid.axes_coords
    state.data *= (1 + 0.5 * np.tanh(v))[None, :]      # a net momentum
    m0 = state.data.sum()
    p0 = (state.data * v).sum()
    out = solve(p, state, 3.0)
    assert abs(out.data.sum() - m0) < 1e-13 * m0
    assert abs((out.data * v).sum() - p0) < 1e-12 * np.abs(state.data * v).sum()
    assert np.all(out.data >= 0)


def test_agrees_with_py_pde_runge_kutta():
    p = Parameters(r=0.6, tau=2.0)
    grid = phase_space_grid(10.0, 16, VelocityGrid(24, 4.0))
    state = smooth_state(grid, T0=0.8)
    eq = FokkerPlanckBoltzmannPDE(p)
    ref = eq.solve(state, t_range=1.0, dt=1e-3, solver="runge-kutta", adaptive=True,
                   tolerance=1e-10, backend="numba", tracker=None)
    ours = solve(p, state, 1.0, dt=0.0125).data
    # same equation, different transport discretisations (semi-discrete limited upwind vs
    # exact-shift MUSCL-Hancock): they agree to the O(dx^2) transport error, here ~1e-3
    diff = np.abs(ours - ref.data).mean() / ref.data.mean()
    assert diff < 2e-3, diff


def test_second_order_at_fixed_courant_number():
    """Splitting and transport together: dt and dx refined at a fixed Courant number (the
    transport error depends on the Courant number, so at fixed dx the difference between two
    dt mixes in O(dx^2) spatial error). Fine solutions are averaged onto the coarse cells."""
    p = Parameters(r=0.6, tau=2.0)
    sols = []
    for nx in (16, 32, 64, 128, 256):
        grid = phase_space_grid(10.0, nx, VelocityGrid(24, 4.0))
        sols.append(solve(p, smooth_state(grid, 0.8), 1.0,
                          dt=0.8 * grid.discretization[0] / 4.0).data)
    finest = sols[-1]
    errors = [np.abs(finest.reshape(s.shape[0], -1, s.shape[1]).mean(axis=1) - s).mean()
              for s in sols[:-1]]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.8), (errors, orders)


def test_convergence_in_dv():
    p = Parameters(r=0.6, tau=2.0)
    finals = []
    for nv in (16, 32, 64, 128):
        grid = phase_space_grid(10.0, 8, VelocityGrid(nv, 5.0))
        out = solve(p, smooth_state(grid, T0=0.8), 1.0, dt=0.02)
        v = grid.axes_coords[1]
        finals.append((out.data * v ** 2).sum() / out.data.sum())
    d = np.abs(np.diff(finals))
    orders = np.log2(d[:-1] / d[1:])
    assert np.all(orders > 1.7), (finals, orders)


def test_moments_tracker_and_file_storage(tmp_path):
    p = Parameters(r=0.7, tau=10.0)
    grid = phase_space_grid(20.0, 16, VelocityGrid(64, 3.0))
    state = homogeneous_initial_state(p, grid, mode=1, amplitude=0.05)
    tracker = MomentsTracker(p, interrupts=0.5)
    storage = pde.FileStorage(tmp_path / "s.h5")
    solve(p, state, 2.0, dt=0.25, trackers=[tracker, storage.tracker(0.5),
                                            "steady_state"])
    s = tracker.series()
    assert s["density"].shape == (5, 16)
    assert np.allclose(s["density"].sum(axis=1) * grid.discretization[0], 20.0, rtol=1e-13)
    assert np.all(np.abs(s["energy_balance_residual"]) < 1e-3 * s["dissipation"])
    back = pde.FileStorage(tmp_path / "s.h5", write_mode="read_only")
    assert len(back) == 5 and back[0].data.shape == (16, 64)


def test_density_wave_decays():
    p = Parameters(r=0.7, tau=10.0)
    grid = phase_space_grid(20.0, 32, VelocityGrid(48, 3.0))
    state = homogeneous_initial_state(p, grid, mode=1, amplitude=0.05)
    tr = MomentsTracker(p, interrupts=2.0)
    solve(p, state, 10.0, trackers=[tr])
    amp = np.abs(np.fft.rfft(tr.series()["density"], axis=1)[:, 1])
    assert amp[-1] < 0.7 * amp[0]


def test_bad_input():
    p = Parameters()
    grid = phase_space_grid(10.0, 16, VelocityGrid(32, 3.0))
    with pytest.raises(ParameterError, match="CFL"):
        solve(p, smooth_state(grid), 1.0, dt=10.0)
    with pytest.raises(ParameterError, match="negative"):
        homogeneous_initial_state(p, grid, mode=1, amplitude=1.5)
    with pytest.raises(ParameterError, match="nx"):
        phase_space_grid(10.0, 2, VelocityGrid(32, 3.0))
    with pytest.raises(ParameterError):
        StrangSplittingSolver(FokkerPlanckBoltzmannPDE(p)).make_stepper(
            pde.ScalarField(pde.CartesianGrid([[0, 1], [0, 2]], [8, 16], periodic=[True, False])),
            dt=0.01)


def test_collision_step_safe_at_high_local_density():
    """A 20x density contrast: the local step sub-steps where the collision frequency is high
    and P stays non-negative with the mass exact."""
    p = Parameters(r=0.5, tau=100.0, density=1.0)
    grid = phase_space_grid(20.0, 32, VelocityGrid(48, 3.0))
    state = homogeneous_initial_state(p, grid, mode=1, amplitude=0.9)
    eq = FokkerPlanckBoltzmannPDE(p)
    solver = StrangSplittingSolver(eq)
    out = pde.Controller(solver, t_range=5.0, tracker=None).run(state, dt=0.2)
    assert np.all(out.data >= 0)
    assert abs(out.data.sum() / state.data.sum() - 1) < 1e-13
    assert solver.info["local_substeps"] > solver.info["steps"]   # it did sub-step


# ---------------------------------------------------------------- transport at any CFL
def shift_run(p, state, t_end, rtol=1e-4, interval=1.0):
    solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(p), rtol=rtol, transport="shift")
    out = pde.Controller(solver, t_range=t_end,
                         tracker=[MomentsTracker(p, interrupts=interval)]).run(state, dt=0.1)
    return out.data, solver.info


def test_shift_transport_conserves_at_any_cfl():
    """A dilute ring (n = 0.1: collisions slow, nu_max ~ 0.4) on a coarse x grid: the split
    steps are many CFL steps long, and mass and momentum hold to round-off, P >= 0."""
    p = Parameters(r=0.5, tau=math.inf)
    grid = phase_space_grid(10.0, 8, VelocityGrid(48, 4.0))
    state = smooth_state(grid)
    state.data *= 0.1
    x, v = grid.axes_coords
    state.data *= (1 + 0.5 * np.tanh(v))[None, :]
    m0, p0 = state.data.sum(), (state.data * v).sum()
    P, info = shift_run(p, state, 6.0, rtol=0.1, interval=3.0)     # loose: long steps
    cfl_step = grid.discretization[0] / 4.0
    assert info["steps"] < 6.0 / cfl_step / 3         # steps of more than 3 CFL steps
    assert abs(P.sum() - m0) < 1e-13 * m0
    assert abs((P * v).sum() - p0) < 1e-12 * np.abs(state.data * v).sum()
    assert np.all(P >= 0)


def test_shift_transport_keeps_a_homogeneous_state_homogeneous():
    p = Parameters(r=0.7, tau=5.0)
    vg = VelocityGrid(48, 5.0)
    grid = phase_space_grid(8.0, 8, vg)
    P0 = vg.gaussian(1.0, 0.6)
    P, info = shift_run(p, pde.ScalarField(grid, np.tile(P0, (8, 1))), 2.0)
    assert np.max(np.abs(P - P[0])) < 1e-13 * P0.max()
    assert info["splitting"]["split_error_sum"] == 0.0     # the splitting is exact here
    ref = HomogeneousSolver(p, vg, tail_tol=0.99).run(2.0, P0, interval=0.5, progress=False)
    assert np.max(np.abs(P[0] - ref.P)) < 1e-6 * P0.max()  # both within rtol of the truth


@pytest.mark.parametrize("r, tau", [(0.6, 2.0), (0.3, 0.1), (0.9, 50.0)])
def test_shift_splitting_error_estimate_bounds_the_error(r, tau):
    """The accumulated estimate (``split_error_sum``) is not smaller than the error of the
    fields against a run at rtol = 1e-8, at every rtol; the error falls with rtol."""
    from kinetic.spatial.splitting import splitting_error_norm

    p = Parameters(r=r, tau=tau)
    grid = phase_space_grid(10.0, 32, VelocityGrid(24, 4.0))
    vg = velocity_grid_of(grid)
    ref, _ = shift_run(p, smooth_state(grid, 0.8), 4.0, rtol=1e-8)
    errors = []
    for rtol in (1e-2, 1e-4):
        P, info = shift_run(p, smooth_state(grid, 0.8), 4.0, rtol=rtol)
        actual = splitting_error_norm(P - ref, ref, vg.v, vg.dv)
        assert actual <= info["splitting"]["split_error_sum"], (rtol, actual)
        errors.append(actual)
    assert errors[1] < errors[0]


def test_shift_transport_free_streaming_is_one_shift():
    """r = 1 without a bath: the local step is the identity and the splitting is exact, so a
    record interval is one exact-plus-fraction shift (no estimate, no refinement)."""
    grid = phase_space_grid(10.0, 64, VelocityGrid(32, 4.0))
    P, info = shift_run(FREE, smooth_state(grid), 2.0, interval=2.0)
    assert info["steps"] == 1 and info["splitting"]["split_estimates"] == 0
    assert abs(P.sum() - smooth_state(grid).data.sum()) < 1e-12 * P.sum()
