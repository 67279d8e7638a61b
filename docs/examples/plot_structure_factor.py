"""
Density fluctuations S(k): fluctuating kinetic theory against DSMC and MD
==========================================================================

The kinetic equation is the mean of a particle process; its Gaussian fluctuations (the linear
noise approximation, `kinetic.fluctuations.lna.FluctuatingFPB`) give the static structure factor
``S(k) = <|n_k|^2> / N`` of the driven gas. The bath's momentum noise and the inelastic collisions
make the long waves far more compressible than an ideal gas (S = 1): S(k -> 0) is
tau T_F / D, fluctuating hydrodynamics' limit. This example, about half a minute on 2 cores:

1. computes S(k) on the ring's modes k = 2 pi m / L for the DSMC's collision window l (partners
   within l) and for local collisions (l = 0, MD's limit);
2. measures S(k) in 1D DSMC at 20 particles per unit length (Lambda n = 1), where the
   expansion parameter, one over the particles per mean free path, is small: the theory holds;
3. measures it in event-driven MD of the paper's ring (N = 200, L = 200: one particle per mean
   free path), where it need not hold: 1D MD is not molecularly chaotic (neighbours meet
   again), and its S(k) lies above the theory at the shorter waves, where the recollisions
   cluster the particles (report group `fluctuations`, info rows).

Lengths in units where Lambda n = 1; r = 0.7, tau = 10, T_F = 1.

Run it from the checkout (the options shown are the defaults)::

    python docs/examples/plot_structure_factor.py --t-end 4000 --md-t-end 40000
"""

import argparse
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import kinetic  # noqa: E402
from kinetic.fluctuations.lna import FluctuatingFPB, structure_factor_k0  # noqa: E402
from particles.models import DSMC, DSMCParameters, RingMD, RingParameters  # noqa: E402
from particles.observables import structure_factor  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--t-end", type=float, default=4000.0, help="DSMC run length")
ap.add_argument("--md-t-end", type=float, default=40000.0, help="MD run length")
ap.add_argument("--out", default="structure_factor.png")
a = ap.parse_args()

r, tau, length = 0.7, 10.0, 200.0
# from mode 2: mode 1 relaxes over about 500 time units, too slow to sample in a short run
modes = np.array([2, 3, 4, 6, 8, 11, 16, 23, 32])
k = 2 * math.pi * modes / length
# the theory's curve passes through the modes, so their values are computed once
curve = np.unique(np.concatenate([np.geomspace(k[0], k[-1], 24), k]))
at_modes = np.searchsorted(curve, k)

# 1. the theory at 20 particles per unit length (Lambda = 1/20) with DSMC's default window
density = 20.0
dense = kinetic.Parameters(r=r, tau=tau, density=density, Lambda=1.0 / density)
window = 2.0 / density                          # DSMC's default l = 2 / n
lna_dsmc = FluctuatingFPB(dense, window=window)
S_dsmc_theory = np.array([lna_dsmc.structure_factor(q) for q in curve])
S0 = structure_factor_k0(dense, steady=lna_dsmc.steady)
# and at the paper's density with local collisions
paper = kinetic.Parameters(r=r, tau=tau)
lna_md = FluctuatingFPB(paper, window=0.0)
S_md_theory = np.array([lna_md.structure_factor(q) for q in curve])
print(f"S(k -> 0) = tau T_F / D = {S0:.3f}; LNA S at mode {modes[0]}: {S_dsmc_theory[0]:.3f} "
      f"(l = {window:g}), {S_md_theory[0]:.3f} (l = 0); its decay time "
      f"{lna_dsmc.decay_time(k[0]):.0f} against a DSMC run of {a.t_end:g}")

# 2. DSMC, N = 4000 on L = 200, snapshots every 2 time units after t = 200
sim = DSMC(DSMCParameters(n=int(density * length), length=length, r=r, tau=tau,
                          Lambda=1.0 / density, mode="1d"), seed=1)
sim.run(a.t_end, 1.0, snapshot_interval=2.0, progress=False)
xs = [x[:, 0] for t, x in zip(sim.records.snap_t, sim.records.snap_x, strict=True)
      if t >= 200.0]
S_dsmc, S_dsmc_err = structure_factor(xs, length, modes)

# 3. ring MD at the paper's density (its default bath), snapshots every 2 after t = 2000
md = RingMD(RingParameters(n=200, length=length, r=r, tau=tau), seed=1)
md.run(a.md_t_end, 1.0, snapshot_interval=2.0, progress=False)
xm = [x for t, x in zip(md.records.snap_t, md.records.snap_x, strict=True) if t >= 2000.0]
S_md, S_md_err = structure_factor(xm, length, modes)

for m, q, s, ds, th, s2, ds2, th2 in zip(modes, k, S_dsmc, S_dsmc_err,
                                         S_dsmc_theory[at_modes], S_md, S_md_err,
                                         S_md_theory[at_modes], strict=True):
    print(f"mode {m:2d} (k = {q:.4f}): DSMC {s:6.3f} ± {ds:.3f} against {th:6.3f};  "
          f"MD {s2:6.3f} ± {ds2:.3f} against {th2:6.3f}")

fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
left.semilogx(curve, S_dsmc_theory, "k-", label=f"linear noise approximation, l = {window:g}")
left.errorbar(k, S_dsmc, yerr=2 * S_dsmc_err, fmt="o", ms=4,
              label="DSMC, 20 particles per unit length")
left.plot([k[0]], [S0], "k<", label="fluctuating hydrodynamics, S(0)")
left.set(xlabel="k (units of Lambda n)", ylabel="S(k)",
         title="many particles per mean free path: the theory holds")
right.semilogx(curve, S_md_theory, "k-", label="linear noise approximation, l = 0")
right.errorbar(k, S_md, yerr=2 * S_md_err, fmt="s", ms=4, color="C3",
               label="ring MD, N = 200, L = 200")
right.set(xlabel="k (units of Lambda n)",
          title="one particle per mean free path: 1D MD departs")
for ax in (left, right):
    ax.axhline(1.0, color="k", lw=0.5, ls=":")
    ax.legend(frameon=False, fontsize=8)
fig.suptitle(f"r = {r}, tau = {tau:g} (error bars: 2 sigma)")
fig.tight_layout()
fig.savefig(a.out, dpi=110)
print(f"wrote {a.out}")
