"""Ring MD: exact collisions, ordering, the elastic Gaussian, the energy balance, seeds,
resume, and the collapse guard."""

import math

import numpy as np
import pytest

from particles import io
from particles.analysis import summarize
from particles.kernels.ring import collide
from particles.models import CollapseError, RingMD, RingParameters
from particles.observables import blocking_error, kurtosis, pooled_kurtosis, temperature


@pytest.mark.parametrize("r", [0.05, 0.5, 0.9, 1.0])
def test_collision_rule_exact(r):
    rng = np.random.default_rng(3)
    for _ in range(200):
        vi, vj = np.sort(rng.normal(size=2))[::-1]
        a, b, loss, reg = collide(vi, vj, r, 0.0)
        g = vi - vj
        assert not reg
        assert abs((a + b) - (vi + vj)) <= 4e-16 * (abs(vi) + abs(vj))
        assert abs((a - b) + r * g) <= 4e-16 * (abs(vi) + abs(vj))   # round-off of v, not g
        e_before, e_after = 0.5 * (vi * vi + vj * vj), 0.5 * (a * a + b * b)
        assert abs(e_before - e_after - loss) <= 1e-15 * e_before
        assert loss == pytest.approx(0.25 * (1 - r * r) * g * g, rel=1e-15, abs=0)


def test_regularised_collision_is_elastic_exchange():
    a, b, loss, reg = collide(0.3, 0.2995, 0.5, 1e-3)
    assert reg and (a, b, loss) == (0.2995, 0.3, 0.0)


def test_free_ring_conserves_momentum_and_books_energy():
    # a dense free ring near inelastic collapse: bursts of 1e4-1e5 collisions per interval,
    # many of them regularised (delta = 1e-6 collapses: the guard trips within t = 20)
    p = RingParameters(n=300, length=30.0, r=0.8, tau=math.inf, delta=1e-5, dt_bath=0.05)
    sim = RingMD(p, seed=11)
    P0, E0 = sim.v.sum(), 0.5 * (sim.v ** 2).sum()
    sim.run(20.0, 1.0, progress=False)
    rec = sim.records.arrays()
    assert sim.counters["collisions"] > 1e5
    assert abs(sim.v.sum() - P0) < 1e-11 * np.abs(sim.v).sum()
    dissipated = (rec["dissipation"] * p.n * np.diff(rec["t"], prepend=0.0)).sum()
    assert abs(E0 - 0.5 * (sim.v ** 2).sum() - dissipated) < 1e-10 * E0


def test_order_on_ring_never_changes():
    p = RingParameters(n=200, length=200.0, r=0.6, tau=100.0)
    sim = RingMD(p, seed=5)
    sim.run(300.0, 1.0, snapshot_interval=5.0, progress=False)
    for x in sim.records.snap_x:
        assert np.all(np.diff(x) >= 0) and x[-1] <= x[0] + p.length


def test_elastic_ring_is_gaussian_at_tf():
    """r = 1: collisions only exchange velocities; the bath makes them Gaussian at T_F."""
    p = RingParameters(n=200, length=200.0, r=1.0, tau=1.0, T_F=1.5)
    sim = RingMD(p, seed=2)
    sim.run(400.0, 1.0, snapshot_interval=1.0, progress=False)
    vs = sim.records.snap_v[20:]
    # about the known mean 0 (the bath): no 1/N bias in T, none of O(1/N) in the pooled K
    T, dT = blocking_error(np.array([temperature(v, 0.0) for v in vs]))
    dK = blocking_error(np.array([kurtosis(v, 0.0) for v in vs]))[1]
    assert abs(T - 1.5) < 4 * dT and dT < 0.02
    assert abs(pooled_kurtosis(vs, 0.0) - 3.0) < 4 * dK and dK < 0.03


def test_energy_balance_within_statistical_error():
    p = RingParameters(n=200, length=200.0, r=0.7, tau=10.0)
    sim = RingMD(p, seed=4)
    sim.run(1500.0, 1.0, progress=False)
    s = summarize(sim, t_equil=100.0)
    assert abs(s["energy_balance_residual"]) < 4 * s["energy_balance_residual_err"]
    assert s["energy_balance_residual_err"] < 0.03


def test_reproducible_by_seed_and_resume_bit_for_bit(tmp_path):
    p = RingParameters(n=100, length=100.0, r=0.7, tau=50.0)
    a = RingMD(p, seed=9).run(40.0, 1.0, snapshot_interval=10.0, progress=False)
    b = RingMD(p, seed=9).run(40.0, 1.0, snapshot_interval=10.0, progress=False)
    c = RingMD(p, seed=10).run(40.0, 1.0, snapshot_interval=10.0, progress=False)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v)
    assert not np.array_equal(a.v, c.v)
    half = RingMD(p, seed=9).run(20.0, 1.0, snapshot_interval=10.0, progress=False)
    io.save(half, tmp_path / "h.h5")
    resumed = io.restore(tmp_path / "h.h5").run(40.0, 1.0, snapshot_interval=10.0,
                                                 progress=False)
    assert np.array_equal(resumed.x, a.x) and np.array_equal(resumed.v, a.v)
    assert np.array_equal(np.asarray(resumed.records.t), np.asarray(a.records.t))
    assert np.array_equal(np.asarray(resumed.records.snap_t), np.asarray(a.records.snap_t))


@pytest.mark.parametrize("substeps", [1, 4])
def test_checkpoints_throttled_by_wall_time_leave_the_events(substeps):
    """Checkpoints every 2 of 40 time units: all 20 without a wall-time floor, none with a
    floor longer than the run, and the same run either way (a checkpoint draws nothing)."""
    p = RingParameters(n=100, length=100.0, r=0.7, tau=50.0, bath_substeps=substeps)
    runs = []
    for floor in (0.0, 1e9):
        calls = []
        sim = RingMD(p, seed=4).run(40.0, 1.0, progress=False, checkpoint_interval=2.0,
                                    on_checkpoint=lambda s, c=calls: c.append(s.t),
                                    checkpoint_min_wall_s=floor)
        runs.append((sim, calls))
    (a, calls_a), (b, calls_b) = runs
    assert calls_a == [2.0 * k for k in range(1, 21)] and calls_b == []
    assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v)
    assert np.array_equal(a.pending, b.pending)


def test_collapse_trips_the_guard():
    """Strong inelasticity, no regularisation, no bath: inelastic collapse. The run must stop
    with a clear error, not hang."""
    p = RingParameters(n=50, length=5.0, r=0.1, tau=math.inf, delta=0.0, dt_bath=0.1,
                       max_collisions=20000)
    with pytest.raises(CollapseError, match="inelastic collapse"):
        RingMD(p, seed=1).run(1e3, 1.0, progress=False)


@pytest.mark.parametrize("kw", [dict(n=1), dict(length=0.0), dict(r=1.2), dict(r=0.0),
                                dict(tau=-1.0), dict(tau=1.0, dt_bath=2.0), dict(delta=-1.0),
                                dict(bath_substeps=0), dict(bath_substeps=2.5),
                                dict(bath_substeps=10 ** 6)])
def test_bad_parameters(kw):
    from particles.models import ParticleParameterError
    with pytest.raises(ParticleParameterError):
        RingParameters(**kw)


@pytest.mark.parametrize("r, tau, n, length", [(0.6, 100.0, 200, 200.0), (0.9, 1.0, 200, 200.0),
                                               (0.3, 0.01, 10, 1.0), (0.7, 10.0, 2, 1e4),
                                               (1.0, 100.0, 200, 200.0)])
def test_mean_field_temperature_solves_the_energy_balance(r, tau, n, length):
    from particles.models import mean_field_temperature
    density = n / length
    T = mean_field_temperature(density, r, tau, 2.0)
    dissipation = density * (1 - r * r) * T ** 1.5 / math.sqrt(math.pi)
    assert 0 < T <= 2.0
    assert (2.0 - T) / tau == pytest.approx(dissipation, rel=1e-12, abs=1e-14)


@pytest.mark.parametrize("r, tau, n, length", [(0.6, 100.0, 200, 200.0), (0.9, 1.0, 200, 200.0),
                                               (0.3, 1e-3, 200, 200.0), (0.7, 10.0, 2, 1e4),
                                               (0.6, math.inf, 200, 200.0),
                                               (0.6, 100.0, 20000, 20.0)])
def test_default_bath_step_rule(r, tau, n, length):
    """The default is 0.08 min(tau, t_free(T_mf)) rounded down to 1/k (or a whole number), so
    it is within a factor 2 below the rule, below tau, and whole times hold whole steps."""
    from particles.models import BATH_STEP_FRACTION, mean_field_temperature, mean_free_time
    p = RingParameters(n=n, length=length, r=r, tau=tau)
    rule = BATH_STEP_FRACTION * min(tau, mean_free_time(
        n / length, mean_field_temperature(n / length, r, tau, p.T_F)))
    assert 0.5 * rule < p.dt_bath <= rule * (1 + 1e-12) and p.dt_bath < tau
    k = 1.0 / p.dt_bath if p.dt_bath < 1 else p.dt_bath
    assert abs(k - round(k)) <= 1e-9 * k


def test_default_bath_step_at_the_paper_parameters():
    # T_mf = 0.0862, t_free = 3.02: 0.08 x 3.02 = 0.24 -> 1/5; it was 0.02 before the study
    assert RingParameters(n=2000, length=2000.0, r=0.6, tau=100.0).dt_bath == 0.2


def test_symmetric_snapshots_keep_the_events_and_sample_the_half_kick():
    """The symmetric-point snapshots change no event (the state and the snapshot positions
    are those of the end-of-flight run, bit for bit), and their T and <v^4> are those of the
    half kick in expectation: per snapshot, the drawn moment minus its expectation over the
    kick has mean 0 (within 4 standard errors of the mean of the series)."""
    from particles.observables import after_ou_kick
    p = RingParameters(n=200, length=200.0, r=0.6, tau=1.0, dt_bath=0.2, bath_substeps=1)
    sym = RingMD(p, seed=5).run(400.0, 1.0, snapshot_interval=2.0, progress=False)
    end = RingMD(p, seed=5, snapshot_point="end_of_flight").run(400.0, 1.0,
                                                               snapshot_interval=2.0,
                                                               progress=False)
    assert (sym.x == end.x).all() and (sym.v == end.v).all()
    assert all((a == b).all() for a, b in zip(sym.records.snap_x, end.records.snap_x,
                                              strict=True))
    assert not (sym.records.snap_v[-1] == end.records.snap_v[-1]).any()
    half = math.exp(-0.5 * p.dt_bath / p.tau)
    expected = [after_ou_kick([v], half, p.T_F)[0] for v in end.records.snap_v]
    drawn = [float(np.mean(v * v)) for v in sym.records.snap_v]
    diff = np.array(drawn) - np.array(expected)
    assert abs(diff.mean()) <= 4 * diff.std(ddof=1) / math.sqrt(diff.size)
    # and the half kick is not the identity: the end-of-flight T is lower by about 1.6 %
    pre = np.array([float(np.mean(v * v)) for v in end.records.snap_v])
    assert (np.array(expected) - pre).mean() > 10 * diff.std(ddof=1) / math.sqrt(diff.size)


def test_bad_snapshot_point():
    from particles.models import ParticleParameterError
    with pytest.raises(ParticleParameterError, match="snapshot_point"):
        RingMD(RingParameters(), seed=0, snapshot_point="middle")


def test_speed_octave_bins_hold_their_speeds():
    """Bin b of the spectrum holds g / unit in [edge[b], edge[b + 1]): frexp's exponent."""
    from particles.kernels.ring import SPEED_OCTAVES, speed_octave
    from particles.models import speed_octave_edges
    edges = speed_octave_edges()
    for b in range(1, SPEED_OCTAVES - 1):
        for frac in (1.0, 1.5, np.nextafter(2.0, 0.0)):
            assert speed_octave(edges[b] * frac * 0.3, 0.3) == b
    assert speed_octave(1e-300, 1.0) == 0
    assert speed_octave(1e300, 1.0) == SPEED_OCTAVES - 1


def test_elastic_ring_collision_rate_and_speed_spectrum_are_exact():
    """r = 1 at the bath temperature: positions uniform and independent, velocities Gaussian
    at T_F at every dt_bath (the kick and the elastic flight each keep that law). Point
    particles then collide at n <|g|> = 2 n sqrt(T_F / pi) per particle and unit time, so the
    rate of collision events per particle (two particles each) is n sqrt(T_F / pi), with
    approach speeds distributed as g exp(-g^2 / 4 T_F) / (2 T_F): the fraction of collisions
    in [a, b) is exp(-a^2 / 4 T_F) - exp(-b^2 / 4 T_F), and the grazing fraction (below g_c =
    0.1 sqrt(T_F)) is 1 - exp(-g_c^2 / 4 T_F) = 0.25 %."""
    from particles.models import grazing_speed, speed_octave_edges
    T_F = 1.5
    # the global step: its kicks come at times that do not depend on the state
    p = RingParameters(n=400, length=400.0, r=1.0, tau=2.0, T_F=T_F, bath_substeps=1)
    sim = RingMD(p, seed=5)
    sim.run(300.0, 1.0, progress=False)
    s = summarize(sim, t_equil=20.0)
    exact = p.density * math.sqrt(T_F / math.pi)
    err = s["collision_rate_per_particle_err"]
    assert abs(s["collision_rate_per_particle"] - exact) < 4 * err and err < 0.01 * exact
    g_c = grazing_speed(p.density, p.r, p.tau, T_F)
    assert g_c == pytest.approx(0.1 * math.sqrt(T_F))
    below = 1.0 - math.exp(-g_c ** 2 / (4 * T_F))
    assert s["collision_rate_resolved"] == pytest.approx(exact * (1 - below), abs=4 * err)
    total = s["collisions"] * (1 - 20.0 / 300.0)         # about: the counted intervals
    assert abs(s["grazing_collision_fraction"] - below) < 5 * math.sqrt(below / total)
    spec = s["collision_speed_spectrum"]
    unit = spec["speed_unit"]
    lo = np.asarray(spec["lower_edges_in_speed_unit"]) * unit
    hi = np.append(lo[1:], np.inf)
    share = np.asarray(spec["rate_per_particle"]) / s["collision_rate_per_particle"]
    expect = np.exp(-lo ** 2 / (4 * T_F)) - np.exp(-hi ** 2 / (4 * T_F))
    big = expect > 0.02        # the octaves holding the bulk: each within 5 % (Poisson 1 %)
    assert big.sum() >= 4 and np.allclose(share[big], expect[big], rtol=0.05)
    assert np.allclose(share.sum(), 1.0) and lo[0] >= 0 and speed_octave_edges()[0] == 0.0


def test_collision_spectrum_adds_up_and_survives_resume(tmp_path):
    """Every collision is in one octave; the grazing count lies between the octaves wholly
    below g_c and those starting below it; records and spectrum resume bit for bit."""
    from particles.models import grazing_speed
    p = RingParameters(n=100, length=100.0, r=0.6, tau=50.0)
    a = RingMD(p, seed=3).run(40.0, 1.0, progress=False)
    rec = a.records.arrays()
    assert np.array_equal(rec["speed_spectrum"].sum(axis=1), rec["collisions"])
    unit = summarize(a)["collision_speed_spectrum"]["speed_unit"]
    from particles.models import speed_octave_edges
    edges = speed_octave_edges() * unit
    g_c = grazing_speed(p.density, p.r, p.tau, p.T_F)
    upper = np.append(edges[1:], np.inf)
    wholly = rec["speed_spectrum"][:, upper <= g_c].sum(axis=1)
    partly = rec["speed_spectrum"][:, edges < g_c].sum(axis=1)
    assert np.all(wholly <= rec["grazing"]) and np.all(rec["grazing"] <= partly)
    assert rec["grazing"].sum() > 0
    half = RingMD(p, seed=3).run(20.0, 1.0, progress=False)
    io.save(half, tmp_path / "h.h5")
    resumed = io.restore(tmp_path / "h.h5").run(40.0, 1.0, progress=False).records.arrays()
    for key in ("grazing", "speed_spectrum", "collisions"):
        assert np.array_equal(resumed[key], rec[key])


def test_multirate_bath_at_r1_keeps_the_gaussian_and_the_collision_rate():
    """r = 1 at T_F with sub-steps: every kick keeps N(0, T_F) and every elastic flight keeps
    uniform positions, so T, the kurtosis and the rate of collisions n sqrt(T_F / pi) per
    particle are exact. (Unlike the global step, the sub-step kicks go to the particles that
    collided, a choice that depends on the state; the slowest collisions, below 0.1
    sqrt(T_F), are then not exact: 0.4 % of the collisions instead of 0.25 %.)"""
    T_F = 1.5
    p = RingParameters(n=400, length=400.0, r=1.0, tau=2.0, T_F=T_F, bath_substeps=8)
    sim = RingMD(p, seed=6)
    sim.run(300.0, 1.0, snapshot_interval=1.0, progress=False)
    assert sim.counters["substep_kicks"] > 0.5 * p.n * 300.0
    s = summarize(sim, t_equil=20.0)
    exact = p.density * math.sqrt(T_F / math.pi)
    err = s["collision_rate_per_particle_err"]
    assert abs(s["collision_rate_per_particle"] - exact) < 4 * err and err < 0.01 * exact
    assert abs(s["temperature"] - T_F) < 4 * s["temperature_err"]
    assert abs(s["kurtosis"] - 3.0) < 4 * s["kurtosis_err"]


def test_one_substep_is_the_global_step_and_pending_resumes(tmp_path):
    """bath_substeps = 1 gives every particle the bath step (no sub-step kicks, each pending
    kick a whole step); with sub-steps a checkpoint keeps each particle's pending kick, so a
    resumed run is the same bit for bit."""
    p1 = RingParameters(n=100, length=100.0, r=0.6, tau=50.0, bath_substeps=1)
    a = RingMD(p1, seed=4).run(30.0, 1.0, progress=False)
    assert a.counters["substep_kicks"] == 0 and np.all(a.pending == 1)
    p = RingParameters(n=100, length=100.0, r=0.6, tau=50.0, bath_substeps=5)
    full = RingMD(p, seed=4).run(30.0, 1.0, progress=False)
    assert full.counters["substep_kicks"] > 0
    assert 1 <= full.pending.min() and full.pending.max() <= 5 and full.pending.min() < 5
    half = RingMD(p, seed=4).run(15.0, 1.0, progress=False)
    io.save(half, tmp_path / "h.h5")
    resumed = io.restore(tmp_path / "h.h5")
    assert np.array_equal(resumed.pending, half.pending)
    resumed.run(30.0, 1.0, progress=False)
    assert np.array_equal(resumed.x, full.x) and np.array_equal(resumed.v, full.v)
