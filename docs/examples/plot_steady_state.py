"""
The driven steady state: P(v), its tails, and ring MD beside it
================================================================

The paper's model at r = 0.7, tau = 100, T_F = 1, n = 1 (Puglisi et al. 1998, fig. 1 and 2):
the kinetic steady state, solved by Newton with its own error estimate (the same solve on half
the cells), against the velocity distribution of event-driven MD of 2000 particles on a ring
of 2000 mean spacings with the same bath. The kinetic P(v) leaves the Gaussian of its own T
only in the far tails (kurtosis 3.003). The MD is hotter (T 0.116 against 0.099) and its
P(v) is far from its own Gaussian (kurtosis 3.7): the kinetic equation assumes molecular
chaos, and the MD's clusters, where particles meet the same neighbours again and again, break
it (the paper's point). About 15 s on 2 cores.

Run it from the checkout::

    python docs/examples/plot_steady_state.py
"""

import math

import matplotlib.pyplot as plt
import numpy as np

import kinetic
from particles.analysis import summarize
from particles.models import RingMD, RingParameters
from particles.observables import velocity_histogram

# %%
# The kinetic steady state, with the error of every number it prints
p = kinetic.Parameters(r=0.7, tau=100.0, T_F=1.0, density=1.0)
st = kinetic.steady_state(p)
print(f"kinetic: T = {st.temperature:.5f} ± {st.temperature_error:.1g}, "
      f"kurtosis = {st.kurtosis:.4f} ± {st.kurtosis_error:.1g}")

# %%
# Ring MD at the same parameters (the default multirate bath; snapshots every 2)
sim = RingMD(RingParameters(n=2000, length=2000.0, r=0.7, tau=100.0), seed=1)
sim.run(2500.0, 1.0, snapshot_interval=2.0, progress=False)
s = summarize(sim, t_equil=500.0)
print(f"MD:      T = {s['temperature']:.4f} ± {s['temperature_err']:.1g}, "
      f"kurtosis = {s['kurtosis']:.3f} ± {s['kurtosis_err']:.1g}")
snaps = [v for t, v in zip(sim.records.snap_t, sim.records.snap_v, strict=True) if t >= 500]
centres, density, error = velocity_histogram(snaps, bins=np.linspace(-2.5, 2.5, 51), mean=0.0)

# %%
# P(v) / n on a log scale, with the Gaussian of the kinetic T
fig, ax = plt.subplots(figsize=(6, 4))
ax.semilogy(st.v, st.P / p.density, label="kinetic steady state")
ok = density > 0
ax.errorbar(centres[ok], density[ok], error[ok], fmt=".", ms=3, label="ring MD, N = 2000")
for T, style, who in ((st.temperature, "k--", "kinetic"), (s["temperature"], "k:", "MD")):
    ax.semilogy(st.v, np.exp(-st.v ** 2 / (2 * T)) / math.sqrt(2 * math.pi * T), style,
                lw=0.8, label=f"Gaussian at the {who} T")
ax.set(xlim=(-2.5, 2.5), ylim=(1e-5, 5), xlabel="v", ylabel="P(v) / n")
ax.legend(frameon=False)
fig.tight_layout()
plt.show()
