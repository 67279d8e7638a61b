"""
The clustering instability of a freely cooling granular gas
===========================================================

A 1D gas of inelastic hard rods (r = 0.7) without a bath cools by Haff's law, T ~ t^-2, as
long as it stays homogeneous; its homogeneous cooling state (HCS) is unstable to waves longer
than 2 pi / k_c. This example, about half a minute on 2 cores:

1. finds k_c and the growth rate of the top branch of the HCS's linear operator;
2. runs the phase-space kinetic equation on a ring of 200 mean free paths from the HCS with a
   tiny random perturbation, and fits the growth of its longest modes;
3. runs event-driven MD of the same ring in free cooling (`particles ring --tau inf`) and
   compares its temperature with Haff's law.

Lengths are in mean free paths l = 1 / (Lambda n), times in the scaled time
s = int Lambda n sqrt(T) dt (collisions per particle).

Run it from the checkout (the options shown are the defaults)::

    python docs/examples/plot_hcs_instability.py --length 200 --nx 128 --s-end 50
"""

import argparse
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from kinetic.homogeneous.cooling import scaled_grid  # noqa: E402
from kinetic.linear.hcs import critical_wavenumber, hcs_operator, largest_growth_rate  # noqa: E402
from kinetic.params import Parameters  # noqa: E402
from kinetic.spatial.cooling import PhaseCoolingSolver  # noqa: E402
from particles.free_cooling import haff_temperature  # noqa: E402
from particles.models import RingMD, RingParameters  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--length", type=float, default=200.0)
ap.add_argument("--nx", type=int, default=128)
ap.add_argument("--s-end", type=float, default=50.0)
ap.add_argument("--out", default="hcs_instability.png")
a = ap.parse_args()

# 1. the linear modes of the HCS (on the c grid of the phase-space run)
p = Parameters(r=0.7, tau=math.inf)
grid = scaled_grid(p, dc=0.1)
op = hcs_operator(p, grid)
kc = critical_wavenumber(p, grid, error_estimate=False)
print(f"zeta* = {op.zeta:.5f}, k_c = {kc.k_c:.4f} / l: modes longer than "
      f"{2 * math.pi / kc.k_c:.1f} l grow")

# 2. the phase-space ring, from the HCS with a random density and flow in its long modes
solver = PhaseCoolingSolver(p, a.length, a.nx, grid, rtol=1e-3)
state = solver.initial_state(random=1e-9, flow=1e-9, seed=1, band=5)
records = [solver.record(state)]
while state.s < a.s_end - 1e-9:
    solver.advance(state, 1.0)
    records.append(solver.record(state))
s = np.array([x["s"] for x in records])
n = np.array([x["density"] for x in records])
amplitude = np.abs(np.fft.rfft(n - 1.0, axis=1)) * 2 / a.nx
fit = s >= 25.0                       # the decaying branches are gone by then
ks, measured, predicted = [], [], []
for m in (1, 2, 3, 4):
    k = 2 * math.pi * m / a.length
    ks.append(k)
    measured.append(np.polyfit(s[fit], np.log(amplitude[fit, m]), 1)[0])
    predicted.append(largest_growth_rate(op, k))
    print(f"mode {m} (k l = {k:.4f}): grows at {measured[-1]:.5f}, eigenvalue "
          f"{predicted[-1]:.5f}")

# 3. ring MD in free cooling: 2000 particles on 2000 mean free paths
md = RingMD(RingParameters(n=2000, length=2000.0, r=0.7, tau=math.inf, dt_bath=0.05), seed=1)
md.run(100.0, 0.5, progress=False)
rec = md.records.arrays()
T_md = 2 * rec["energy"]

fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
k_line = np.linspace(0.0, 0.4, 17)
left.plot(k_line, [largest_growth_rate(op, k) for k in k_line], "k-", label="top eigenvalue")
left.plot(ks, measured, "o", label="phase-space run")
left.axhline(0.0, color="k", lw=0.5)
left.axvline(kc.k_c, color="C3", ls=":", label="k_c")
left.set(xlabel="k l", ylabel="growth rate per unit s", title="the HCS is unstable below k_c")
left.legend(frameon=False)
right.loglog(rec["t"], T_md, label="ring MD, N = 2000")
right.loglog(rec["t"], haff_temperature(1.0, op.zeta, 1.0, rec["t"]), "k--",
             label="Haff's law (zeta* of the HCS)")
right.set(xlabel="t", ylabel="T", title="1D MD clusters and cools more slowly")
right.legend(frameon=False)
fig.tight_layout()
fig.savefig(a.out, dpi=110)
print(f"wrote {a.out}")
