"""
The walls model in kinetic theory and MD
========================================

The Du-Li-Kadanoff walls model: an elastic (specular) wall at x = 0, a thermal wall at
T_w = 1 at x = L, no bath, r = 0.9, and a gas L = 5 mean free paths thick (N = 5 particles
of the MD, Lambda n = 1). The kinetic steady state is solved directly (pseudo-transient
Newton on the phase-space grid, with the error of the grid of half the cells in v), beside
1D DSMC with the same walls (molecular chaos, 2000 particles) and event-driven MD of the 5
particles. The gas cools and densifies at the elastic wall, at nearly uniform pressure; the
kinetic P(v) there is a cold core crossed by the hot particles that the thermal wall emits
(the narrow peak is what sets the v grid a walls run needs). DSMC agrees with the kinetic
equation; the MD, whose 5 particles meet the same neighbours again and again, does not. About
40 s on 2 cores.

Run it from the checkout::

    python docs/examples/plot_walls.py
"""

import math

import matplotlib.pyplot as plt
import numpy as np

from kinetic import Parameters, VelocityGrid
from kinetic.spatial.boundary import Boundary
from kinetic.spatial.newton import solve_steady_newton
from kinetic.spatial.phase_space import homogeneous_initial_state, phase_space_grid
from kinetic.spatial.steady import observables
from particles.analysis import summarize
from particles.models import DSMC, DSMCParameters, WallsMD, WallsParameters
from particles.observables import segment_profiles

L, r = 5.0, 0.9
walls = Boundary("specular", "thermal", right_temperature=1.0)
params = Parameters(r=r, tau=math.inf)

# %%
# The kinetic steady state on (32, 256) and on (32, 128): the difference is the grid error
states = {}
for nv in (128, 256):
    grid = phase_space_grid(L, 32, VelocityGrid(nv, 5.0), walls)
    start = homogeneous_initial_state(params, grid, temperature=1.0)
    P, info = solve_steady_newton(params, start, walls, tol=1e-9)
    states[nv] = (grid, P.data, observables(P.data, grid, params))
grid, P, obs = states[256]
error = abs(obs["energy"] - states[128][2]["energy"])
print(f"kinetic: E = {obs['energy']:.5f} ± {error:.1g} (grid), W = {obs['dissipation']:.5f}, "
      f"{info['iterations']} iterations to a residual of {info['residual']:.1g}")

# %%
# DSMC with the same walls (Lambda = L / N: the same optical depth) and the MD of 5 particles
ds = DSMC(DSMCParameters(n=2000, length=L, r=r, tau=math.inf, T_F=1.0, Lambda=L / 2000,
                         mode="1d", left="specular", right="thermal", right_temperature=1.0,
                         dt=0.005, l=0.02), seed=1)
ds.run(400.0, 1.0, snapshot_interval=1.0, progress=False)
md = WallsMD(WallsParameters(n=5, length=L, r=r, T=1.0), seed=1)
md.run(40000.0, 1.0, snapshot_interval=1.0, progress=False)
profiles, energies = {}, {}
for name, sim, t_equil in (("DSMC, N = 2000", ds, 150.0), ("walls MD, N = 5", md, 4000.0)):
    keep = [k for k, t in enumerate(sim.records.snap_t) if t >= t_equil]
    xs = [sim.records.snap_x[k] for k in keep]
    vs = [sim.records.snap_v[k] for k in keep]
    profiles[name] = (segment_profiles(xs, vs, L, 8), np.concatenate([np.ravel(v) for v in vs]),
                      np.concatenate([np.ravel(x) for x in xs]), sim.params.n)
    s = summarize(sim, t_equil)
    energies[name] = s["energy"]
    print(f"{name}: E = {s['energy']:.5f} ± {s['energy_err']:.1g}")

# %%
# n(x), T(x), and P(v) at the elastic wall
x, v = grid.axes_coords
fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
axes[0].plot(x, obs["density"], "C0", label="kinetic")
axes[1].plot(x, obs["temperature"], "C0", label="kinetic")
edges = np.linspace(0, L, 9)
centres = 0.5 * (edges[1:] + edges[:-1])
for (name, (prof, vs, xs, n)), mark, colour in zip(profiles.items(), "os", ("C1", "C2"),
                                                   strict=True):
    axes[0].errorbar(centres, prof["n"] * L / n, 3 * prof["n_err"] * L / n, fmt=mark, ms=4,
                     color=colour, label=name)
    axes[1].errorbar(centres, prof["T"], 3 * prof["T_err"], fmt=mark, ms=4, color=colour,
                     label=name)
    h, e = np.histogram(vs[xs < L / 8], bins=np.linspace(-4, 4, 81), density=True)
    ok = h > 0
    axes[2].semilogy(0.5 * (e[1:] + e[:-1])[ok], h[ok], mark, ms=3, color=colour, label=name)
axes[2].semilogy(v, P[:4].sum(axis=0) / (P[:4].sum() * (v[1] - v[0])), "C0",
                 label="kinetic")
axes[0].set(xlabel="x", ylabel="n(x) / mean n")
axes[1].set(xlabel="x", ylabel="T(x)")
axes[2].set(xlabel="v", ylabel="P(v) / n, first eighth of the box", xlim=(-4, 4), ylim=(1e-5, 5))
axes[0].legend(frameon=False, fontsize=8)
fig.tight_layout()
plt.show()
