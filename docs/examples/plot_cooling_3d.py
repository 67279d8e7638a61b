"""
The cooling state of hard spheres in three dimensions: f(c) and its tail, against DSMC
======================================================================================

The homogeneous cooling state of inelastic hard spheres at r = 0.9 and r = 0.7 (d = 3),
solved directly by ``kinetic steady --dim 3 --tau inf`` with its grid errors, against
homogeneous DSMC with velocity rescaling (the same rule, N particles, two steps for the
extrapolation of a2 to dt = 0). The Sonine coefficient a2 is negative at r = 0.9 and
positive at r = 0.7 (the sign change near r = 1/sqrt 2 of the first Sonine approximation);
the ratio to the Gaussian shows the overpopulated tail that grows beyond c of about 3.
About 40 s on 2 cores.

Run it from the checkout::

    python docs/examples/plot_cooling_3d.py [--n 40000] [--t-end 200]
"""

import argparse
import math

import matplotlib.pyplot as plt
import numpy as np

from kinetic import Parameters
from kinetic.isotropic.steady import isotropic_state
from particles.isotropic import IsotropicDSMCParameters, run_isotropic_dsmc

ap = argparse.ArgumentParser()
ap.add_argument("--n", type=int, default=40000, help="DSMC particles")
ap.add_argument("--t-end", type=float, default=200.0, help="DSMC run length")
args = ap.parse_args()

fig, (ax, bx) = plt.subplots(2, 1, figsize=(6.5, 6.5), sharex=True,
                             gridspec_kw={"height_ratios": [2, 1]})
for r, colour in ((0.9, "C0"), (0.7, "C1")):
    # %%
    # The kinetic cooling state with its grid errors
    s = isotropic_state(Parameters(r=r, tau=math.inf), dim=3, rule="hard-spheres")
    c = s.grid.v
    f = s.density()
    print(f"r = {r}: kinetic a2 = {s.a2:.5f} ± {s.errors['a2']:.1g}, "
          f"zeta* = {s.cooling_rate:.5f} ± {s.errors['cooling_rate']:.1g}")
    # %%
    # DSMC at dt and dt / 2, a2 extrapolated to dt = 0
    runs = [run_isotropic_dsmc(IsotropicDSMCParameters(dim=3, rule="hard-spheres", n=args.n,
                                                       r=r, tau=math.inf, rescale=True, dt=dt),
                               args.t_end, 0.2 * args.t_end, seed=k + 1, histogram_bins=32)
            for k, dt in enumerate((0.02, 0.01))]
    a2 = 2 * runs[1]["a2"] - runs[0]["a2"]
    err = math.hypot(2 * runs[1]["a2_error"], runs[0]["a2_error"])
    print(f"        DSMC a2 = {a2:.5f} ± {err:.1g} (N = {args.n}, extrapolated in dt)")
    h = runs[1]["speed_histogram"]
    hc, hf, he = (np.array(h[k]) for k in ("c", "f", "error"))
    ok = hf > 0
    gauss = np.exp(-c ** 2 / 2) / (2 * math.pi) ** 1.5
    ax.semilogy(c, f, color=colour, label=f"kinetic, r = {r} (a2 = {s.a2:+.4f})")
    ax.errorbar(hc[ok], hf[ok], he[ok], fmt=".", color=colour, ms=4,
                label=f"DSMC, r = {r} (a2 = {a2:+.4f} ± {err:.1g})")
    bx.plot(c, f / gauss, color=colour)
    g = np.exp(-hc ** 2 / 2) / (2 * math.pi) ** 1.5
    bx.errorbar(hc[ok], hf[ok] / g[ok], he[ok] / g[ok], fmt=".", color=colour, ms=4)
ax.semilogy(c, gauss, "k:", lw=0.8, label="Gaussian")
ax.set(ylim=(1e-9, 0.2), ylabel="f(c), c = |v| / sqrt(T)")
ax.legend(frameon=False, fontsize=7)
bx.axhline(1.0, color="0.5", lw=0.8)
bx.set(xlim=(0, 6.5), ylim=(0.5, 3), xlabel="c", ylabel="f / Gaussian")
fig.tight_layout()
plt.show()
