"""
The relaxation of a density wave: phase space, linear modes and DSMC
=====================================================================

A driven granular gas (r = 0.7, tau = 10, one collision per unit time at unit temperature:
Lambda n = 1) on a ring of length L = 40 starts from its homogeneous steady state P0(v) times a
density wave 1 + A sin(2 pi x / L), A = 0.1. The wave decays as the particles stream and the
bath's friction and noise act; collisions keep the velocities near P0. This example, about
half a minute on 2 cores, computes the wave's amplitude three ways:

1. the phase-space kinetic solver (`kinetic.spatial.phase_space`: P(x, v, t) on 64 x 64 cells, the
   full nonlinear equation);
2. the linearised operator L_k at k = 2 pi / L (`kinetic.linear.modes.LinearizedFPB`): the amplitude
   is A Re[1^T exp(L_k t) P0] / n, exact for a small wave;
3. an ensemble of 1D DSMC runs (`particles.models.DSMC`) of N = 40000 particles started from the
   same wave: the particle code the solver is checked against (report group
   `kinetic_vs_spatial_dsmc`).

Run it from the checkout (the options shown are the defaults)::

    python docs/examples/plot_density_wave.py --seeds 8 --n 40000 --t-end 40
"""

import argparse
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import kinetic  # noqa: E402
from kinetic.linear.modes import LinearizedFPB  # noqa: E402
from kinetic.spatial.phase_space import (  # noqa: E402
    MomentsTracker,
    homogeneous_initial_state,
    phase_space_grid,
    solve,
)
from particles.initial import density_wave_positions  # noqa: E402
from particles.models import DSMC, DSMCParameters  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--seeds", type=int, default=8)
ap.add_argument("--n", type=int, default=40000)
ap.add_argument("--t-end", type=float, default=40.0)
ap.add_argument("--out", default="density_wave.png")
a = ap.parse_args()

length, amplitude, r, tau = 40.0, 0.1, 0.7, 10.0
density = a.n / length
Lambda = 1.0 / density                 # Lambda n = 1 whatever N
k = 2 * math.pi / length
params = kinetic.Parameters(r=r, tau=tau, density=density, Lambda=Lambda)
times = np.arange(0.0, a.t_end + 1e-9, 2.0)

# 1. the phase-space solver: the wave's projection on sin(k x)
vgrid = kinetic.VelocityGrid(64, params.expected_vmax())
grid = phase_space_grid(length, 64, vgrid)
state = homogeneous_initial_state(params, grid, mode=1, amplitude=amplitude)
tracker = MomentsTracker(params, interrupts=2.0)
solve(params, state, a.t_end, trackers=[tracker])
series = tracker.series()
x = grid.axes_coords[0]
n_x = series["density"]
kinetic_amplitude = 2 * (n_x * np.sin(k * x)).sum(axis=1) / n_x.sum(axis=1)
T0 = kinetic.steady_state(params, vgrid).temperature
print(f"steady state T = {T0:.5f}; the phase-space run took {len(series['t'])} records")

# 2. the linear theory on the same velocity grid
linear = LinearizedFPB(params, k, vgrid)
linear_amplitude = amplitude * linear.density_response(times).real
slowest = linear.modes(1)[0]
print(f"slowest mode at k = {k:.4f}: {slowest.label}, eigenvalue {slowest.eigenvalue:.5f}")

# 3. DSMC: positions from the inverse CDF of 1 + A sin(k x), velocities Gaussian at T0
runs = []
for seed in range(a.seeds):
    sim = DSMC(DSMCParameters(n=a.n, length=length, r=r, tau=tau, Lambda=Lambda, mode="1d"),
               seed=seed)
    rng = np.random.default_rng(seed + 10 ** 6)
    xs = density_wave_positions(rng.uniform(0, 1, a.n), length, amplitude, mode=1)
    sim.x[:, 0] = np.mod(xs, length)
    sim.v[:, 0] = rng.normal(0.0, math.sqrt(T0), a.n)
    sim.v -= sim.v.mean(axis=0)
    amps = [2 * np.sin(k * sim.x[:, 0]).mean()]
    for t in times[1:]:
        sim.run(t, 2.0, progress=False)
        amps.append(2 * np.sin(k * sim.x[:, 0]).mean())
    runs.append(amps)
runs = np.array(runs)
dsmc_mean = runs.mean(axis=0)
# the error of the mean: the seeds' spread, floored by the exact variance 2/N of the
# estimator for N independent positions (a few seeds estimate their spread poorly)
dsmc_err = np.maximum(runs.std(axis=0, ddof=1) / math.sqrt(len(runs)),
                      math.sqrt(2.0 / (a.n * len(runs))))
kin_on_times = np.interp(times, series["t"], kinetic_amplitude)
z = np.abs(dsmc_mean - kin_on_times) / dsmc_err
print(f"DSMC - kinetic: largest |diff| = {np.max(np.abs(dsmc_mean - kin_on_times)):.4f} "
      f"({z.max():.1f} standard errors); kinetic - linear: "
      f"{np.max(np.abs(kin_on_times - linear_amplitude)):.2e}")

fig, ax = plt.subplots(figsize=(6, 4))
ax.plot(series["t"], kinetic_amplitude, "-", label="phase-space kinetic solver")
ax.plot(times, linear_amplitude, "k--", label="linear modes, exp(L_k t)")
ax.errorbar(times, dsmc_mean, yerr=2 * dsmc_err, fmt="o", ms=3,
            label=f"DSMC, N = {a.n}, {len(runs)} runs (2 sigma)")
ax.axhline(0.0, color="k", lw=0.5)
ax.set(xlabel="t", ylabel="amplitude of the density wave",
       title=f"r = {r}, tau = {tau:g}, L = {length:g}")
ax.legend(frameon=False)
fig.tight_layout()
fig.savefig(a.out, dpi=110)
print(f"wrote {a.out}")
