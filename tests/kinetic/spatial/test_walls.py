"""Walls in phase space: mass to round-off with every wall pair and both transports, the exact
collisionless steady states, the image method of specular walls, the thermal wall's emission
law and heat, the semi-discrete rate (py-pde) and the refusals."""

import math

import numpy as np
import pde
import pytest

from kinetic import ParameterError, Parameters, VelocityGrid
from kinetic.kernels.walls import emission_weights, stream_walls
from kinetic.spatial.boundary import Boundary
from kinetic.spatial.phase_space import (
    FokkerPlanckBoltzmannPDE,
    MomentsTracker,
    StrangSplittingSolver,
    homogeneous_initial_state,
    phase_space_grid,
    solve,
    streaming_of,
)

PAIRS = {"specular-specular": Boundary("specular", "specular"),
         "specular-thermal": Boundary("specular", "thermal", None, 1.0),
         "thermal-specular": Boundary("thermal", "specular", 2.0, None),
         "thermal-thermal": Boundary("thermal", "thermal", 1.0, 4.0)}


def lumpy_state(grid, seed=0):
    """A positive state far from any steady state: random in x, skewed in v."""
    x, v = grid.axes_coords
    rng = np.random.default_rng(seed)
    prof = 1.0 + 0.5 * rng.uniform(-1, 1, x.size)
    P = prof[:, None] * np.exp(-0.5 * (v[None, :] - 0.7) ** 2) * (1 + 0.5 * np.tanh(v))
    return pde.ScalarField(grid, P / (P.sum() * grid.discretization[1]) * x.size)


@pytest.mark.parametrize("name", list(PAIRS))
@pytest.mark.parametrize("transport", ["explicit", "shift"])
def test_mass_to_roundoff_positive_with_collisions_and_bath(name, transport):
    b = PAIRS[name]
    p = Parameters(r=0.7, tau=2.0)
    grid = phase_space_grid(3.0, 16, VelocityGrid(32, 6.0), b)
    state = lumpy_state(grid)
    m0 = state.data.sum()
    out = solve(p, state, 1.5, transport=transport, boundary=b, rtol=1e-3)
    assert abs(out.data.sum() - m0) <= 1e-12 * m0
    assert np.all(out.data >= 0)


@pytest.mark.parametrize("name", list(PAIRS))
def test_streaming_kernel_any_cfl(name):
    """The transport alone at CFL 0.3 to 200 (sub-flights beyond nx cells): mass to round-off,
    positive; what reached a thermal wall is what it emitted."""
    b = PAIRS[name]
    vg = VelocityGrid(32, 8.0)
    grid = phase_space_grid(5.0, 16, vg, b)
    st = streaming_of(grid, b)
    rng = np.random.default_rng(3)
    for cfl in (0.3, 1.0, 5.0, 37.3, 200.0):
        P = rng.random((16, 32))
        m0 = P.sum()
        out = np.empty_like(P)
        st._stats[:] = 0.0
        for _ in range(30):
            st(P, vg.v * cfl * grid.discretization[0] / vg.vmax / grid.discretization[0], out)
            P, out = out, P
        assert abs(P.sum() - m0) <= 1e-13 * m0 and np.all(P >= 0), cfl
        arrived, emitted = st._stats[:, 0], st._stats[:, 2]
        assert np.allclose(arrived, emitted, rtol=1e-12, atol=1e-12 * m0)
        for w, thermal in enumerate(b.thermal):
            assert (emitted[w] > 0) == thermal


def test_specular_walls_are_the_image_of_a_ring_of_twice_the_length():
    """Two specular walls on [0, L] against the ring of 2L started from the mirror-symmetric
    state P(2L - x, -v) = P(x, v): the same solution on [0, L], collisions and bath included."""
    p = Parameters(r=0.6, tau=3.0)
    vg = VelocityGrid(24, 5.0)
    b = PAIRS["specular-specular"]
    walls = phase_space_grid(4.0, 12, vg, b)
    ring = phase_space_grid(8.0, 24, vg)
    half = lumpy_state(walls, seed=5).data
    full = np.concatenate([half, half[::-1, ::-1]])
    a = solve(p, pde.ScalarField(walls, half), 2.0, dt=0.05, boundary=b).data
    c = solve(p, pde.ScalarField(ring, full), 2.0, dt=0.05).data
    assert np.max(np.abs(a - c[:12])) <= 1e-12 * c.max()


def discrete_collisionless(vg, T_L, T_R):
    """The exact steady state of free streaming between thermal walls on the grid: right
    movers ~ exp(-v^2/2 T_L), left movers ~ exp(-v^2/2 T_R), with equal number fluxes."""
    v = vg.v
    right = np.where(v > 0, np.exp(-0.5 * v * v / T_L), 0.0)
    left = np.where(v < 0, np.exp(-0.5 * v * v / T_R), 0.0)
    left *= (right * v).sum() / (left * -v).sum()
    P = right + left
    return P / (P.sum() * vg.dv)


def test_elastic_gas_between_thermal_walls_is_the_collisionless_solution():
    """r = 1, no bath, walls at T_L = 1 and T_R = 4 (shift transport at CFL 10): n uniform,
    P the discrete collisionless state to round-off; T -> sqrt(T_L T_R) = 2 and the heat flux
    -> the closed form -n sqrt(2/pi) sqrt(T_L T_R) (sqrt(T_R) - sqrt(T_L)) at O(dv^2)."""
    p = Parameters(r=1.0, tau=math.inf)
    b = PAIRS["thermal-thermal"]
    errors = []
    for nv in (64, 128):
        vg = VelocityGrid(nv, 16.0)
        grid = phase_space_grid(5.0, 16, vg, b)
        tracker = MomentsTracker(p, interrupts=500.0, boundary=b)
        state = homogeneous_initial_state(p, grid, temperature=2.0)
        out = solve(p, state, 4000.0, trackers=[tracker], transport="shift", boundary=b,
                    rtol=1e-3)
        s = tracker.series()
        exact = discrete_collisionless(vg, 1.0, 4.0)
        assert np.max(np.abs(out.data - exact[None, :])) <= 1e-9 * exact.max()
        n, T, q = s["density"][-1], s["temperature"][-1], s["heat_flux"][-1]
        assert np.ptp(n) <= 1e-9 and np.ptp(T) <= 1e-9 and np.ptp(q) <= 1e-9
        q_exact = -math.sqrt(2 / math.pi) * 2.0 * (2.0 - 1.0)
        errors.append((T.mean() - 2.0, q.mean() / q_exact - 1.0))
        # the hot wall puts in what the cold wall takes out
        assert abs(s["wall_heat_left"][-1] + s["wall_heat_right"][-1]) <= 1e-12
        assert s["wall_heat_right"][-1] > 0
    (dT1, dq1), (dT2, dq2) = errors
    assert 0 < dT2 < 2e-3 and 3.5 < dT1 / dT2 < 4.5, errors      # second order in dv
    assert 0 < dq2 < 3e-3 and 3.5 < dq1 / dq2 < 4.5, errors


def test_elastic_gas_with_one_thermal_wall_is_the_wall_maxwellian():
    """r = 1, no bath, specular at 0 and thermal at T_w = 2 at L: the uniform Maxwellian at
    T_w, cell by cell (the emission law is the grid's flux-weighted half-Maxwellian)."""
    p = Parameters(r=1.0, tau=math.inf)
    b = Boundary("specular", "thermal", None, 2.0)
    vg = VelocityGrid(64, 12.0)
    grid = phase_space_grid(3.0, 12, vg, b)
    out = solve(p, lumpy_state(grid), 3000.0, transport="shift", boundary=b, rtol=1e-3)
    n = out.data.sum(axis=1) * vg.dv
    gauss = np.exp(-0.5 * vg.v ** 2 / 2.0)
    expected = n.mean() * gauss / (gauss.sum() * vg.dv)
    assert np.ptp(n) <= 1e-9 * n.mean()
    assert np.max(np.abs(out.data - expected[None, :])) <= 1e-9 * expected.max()


def test_bath_between_specular_walls_relaxes_to_the_uniform_bath_state():
    """r = 1 with the bath between two specular walls: uniform, at the bath's discrete
    steady state (T_F to the bath's grid error), from a lumpy start."""
    p = Parameters(r=1.0, tau=0.5)
    b = PAIRS["specular-specular"]
    vg = VelocityGrid(48, 7.0)
    grid = phase_space_grid(2.0, 8, vg, b)
    out = solve(p, lumpy_state(grid), 60.0, transport="shift", boundary=b, rtol=1e-3)
    P = out.data
    n = P.sum(axis=1) * vg.dv
    ref = homogeneous_initial_state(p, grid).data[0]
    ref *= n.mean() / (ref.sum() * vg.dv)
    assert np.ptp(n) <= 1e-8 * n.mean()
    assert np.max(np.abs(P - ref[None, :])) <= 1e-8 * ref.max()
    T = (P[0] * vg.v ** 2).sum() / P[0].sum()
    assert abs(T - 1.0) < 1e-3


def test_emission_weights_are_the_flux_weighted_half_maxwellian():
    vg = VelocityGrid(400, 10.0)
    w = emission_weights(vg.v, 1.5, +1)
    assert np.all(w[vg.v < 0] == 0) and abs(w.sum() - 1) < 1e-15
    # a re-emitted particle carries on average the energy T_w, and <|v|> = sqrt(pi T_w / 2),
    # up to the midpoint rule's error at v = 0: the flux moment sum v exp(-v^2/2T) dv is
    # T + dv^2/24 (Euler-Maclaurin; the higher moments are exact to O(dv^4))
    shrink = 1.0 / (1.0 + vg.dv ** 2 / (24 * 1.5))
    assert abs((w * vg.v ** 2 / 2).sum() - 1.5 * shrink) < 1e-7
    assert abs((w * vg.v).sum() - math.sqrt(math.pi * 1.5 / 2) * shrink) < 1e-7
    with pytest.raises(FloatingPointError):
        emission_weights(vg.v[vg.v < 0], 1.0, +1)


def test_shift_transport_steps_beyond_cfl_5_with_walls():
    """A wall does not limit the step: r = 1 between thermal walls (the local step is exact)
    streams in one split step per record, at vmax h / dx = 40."""
    p = Parameters(r=1.0, tau=math.inf)
    b = PAIRS["thermal-thermal"]
    vg = VelocityGrid(32, 8.0)
    grid = phase_space_grid(4.0, 16, vg, b)
    h = 40 * grid.discretization[0] / vg.vmax
    eq = FokkerPlanckBoltzmannPDE(p, boundary=b)
    solver = StrangSplittingSolver(eq, transport="shift")
    state = homogeneous_initial_state(p, grid, temperature=2.0)
    m0 = state.data.sum()
    out = pde.Controller(solver, t_range=20 * h, tracker=[MomentsTracker(
        p, interrupts=h, boundary=b)]).run(state, dt=h)
    assert solver.info["steps"] == 20
    assert abs(out.data.sum() - m0) <= 1e-13 * m0


def test_shift_and_explicit_agree_on_a_transient():
    p = Parameters(r=0.8, tau=math.inf)
    b = PAIRS["specular-thermal"]
    grid = phase_space_grid(2.0, 32, VelocityGrid(32, 6.0), b)
    state = lumpy_state(grid)
    a = solve(p, state.copy(), 1.0, transport="explicit", boundary=b, rtol=1e-5).data
    c = solve(p, state.copy(), 1.0, transport="shift", boundary=b, rtol=1e-5).data
    assert np.abs(a - c).sum() / a.sum() < 2e-3


def test_semi_discrete_rate_and_py_pde_baseline():
    """The compiled right-hand side equals the python one; py-pde's adaptive Runge-Kutta on
    it agrees with the split solver to the O(dx^2) transport difference; the wall heat is the
    streaming's energy rate."""
    p = Parameters(r=0.6, tau=2.0)
    b = PAIRS["thermal-thermal"]
    grid = phase_space_grid(4.0, 16, VelocityGrid(24, 8.0), b)
    state = lumpy_state(grid)
    eq = FokkerPlanckBoltzmannPDE(p, boundary=b)
    eq.check_rhs_consistency(eq.make_evolution_rate(state), state, tol=1e-12)
    ref = eq.solve(state, t_range=0.5, dt=1e-3, solver="runge-kutta", adaptive=True,
                   tolerance=1e-9, backend="numba", tracker=None)
    ours = solve(p, state, 0.5, dt=0.0125, boundary=b).data
    assert np.abs(ours - ref.data).mean() / ref.data.mean() < 5e-3
    assert abs(ref.data.sum() - state.data.sum()) <= 1e-10 * state.data.sum()
    st = streaming_of(grid, b)
    v, dx, dv = st.v, st.dx, st.dv
    rate = st.rate(state.data)
    flux = st.wall_fluxes(state.data)
    energy_rate = (0.5 * v ** 2 * rate).sum() * dx * dv
    assert abs(energy_rate - flux["heat_left"] - flux["heat_right"]) <= 1e-12 * abs(energy_rate)
    assert abs(rate.sum()) <= 1e-12 * np.abs(rate).sum()


def test_boundary_refusals_are_one_line():
    for kw in ({"left": "sticky", "right": "thermal"}, {"left": "periodic", "right": "specular"},
               {"left": "thermal", "right": "specular"},
               {"left": "thermal", "right": "thermal", "left_temperature": 0.0,
                "right_temperature": 1.0},
               {"left": "thermal", "right": "thermal", "left_temperature": math.inf,
                "right_temperature": 1.0},
               {"left": "specular", "right": "specular", "left_temperature": 1.0},
               {"left": "thermal", "right": "specular", "left_temperature": True}):
        with pytest.raises(ParameterError) as exc:
            Boundary(**kw)
        assert "\n" not in str(exc.value) and "valid" in str(exc.value) or \
            "needs" in str(exc.value) or "is for" in str(exc.value)
    vg = VelocityGrid(16, 4.0)
    walls = PAIRS["specular-thermal"]
    ring = phase_space_grid(2.0, 8, vg)
    with pytest.raises(ParameterError, match="periodic"):
        FokkerPlanckBoltzmannPDE(Parameters(), boundary=walls).evolution_rate(
            lumpy_state(ring))
    with pytest.raises(ParameterError, match="mode"):
        homogeneous_initial_state(Parameters(), phase_space_grid(2.0, 8, vg, walls), mode=4,
                                  amplitude=0.1)


def test_stream_kernel_direct_call_matches_the_operator():
    vg = VelocityGrid(16, 4.0)
    b = PAIRS["thermal-thermal"]
    grid = phase_space_grid(2.0, 8, vg, b)
    P = lumpy_state(grid).data
    shift = vg.v * 0.3
    eL, eR = b.emission(vg.v)
    stats = np.zeros((2, 4))
    a = np.empty_like(P)
    stream_walls(P, vg.v, shift, a, 1, 1, eL, eR, stats)
    c = np.empty_like(P)
    streaming_of(grid, b)(P, shift, c)
    assert np.array_equal(a, c)
