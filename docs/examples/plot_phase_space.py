"""
P(x, v) of the driven gas: phase space in and out of a dense region
====================================================================

The phase-space solver evolves P(x, v, t) on a ring. This example runs it the way a user
does, from the command line, and reads the result back in Python:

1. ``kinetic run`` on a ring of 100 mean free paths at the paper's r = 0.7, tau = 100, from
   the homogeneous steady state with a strong density wave (mode 1 at 60 %), storing P(x, v)
   at every record (``[output] snapshots = 1``);
2. ``kinetic snapshots`` draws log10 P(x, v) at chosen snapshots (it writes its own figure,
   ``phase_space-snapshots.png``);
3. ``kinetic.load(file).phase_snapshot(i)`` gives (x, v, P, t): the velocity distribution in
   the densest cell and in the most dilute one, each against the Gaussian of its own local
   temperature.

In the dense region collisions are more frequent, so the gas there is colder and its P(v) is
narrower, with tails above the Gaussian of its temperature (the paper's non-Gaussian
behaviour); the dilute region keeps the bath's broader distribution. Lengths are in mean free
paths (Lambda n = 1), velocities in units of sqrt(T_F). About 15 s on 2 cores.

Run it from the checkout (the options shown are the defaults)::

    python docs/examples/plot_phase_space.py --nx 128 --nv 128 --t-end 20
"""

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import kinetic  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--nx", type=int, default=128)
ap.add_argument("--nv", type=int, default=128)
ap.add_argument("--t-end", type=float, default=20.0)
ap.add_argument("--out", default="phase_space.png")
a = ap.parse_args()

work = Path(tempfile.mkdtemp(prefix="phase-space-"))
config = work / "wave.toml"
config.write_text(f"""
[physics]
r = 0.7
tau = 100.0
[grid]
nv = {a.nv}
nx = {a.nx}
length = 100.0
[initial]
perturbation = {{mode = 1, amplitude = 0.6}}
[run]
t_end = {a.t_end}
[output]
file = "{work / 'wave.h5'}"
interval = {a.t_end / 10}
snapshots = 1
""")

# 1. the run, as from the command line (it prints its summary line)
kinetic_cli = [sys.executable, "-m", "kinetic"]
subprocess.run([*kinetic_cli, "run", str(config)], check=True)

# 2. the command line's own figure of P(x, v) at three snapshots
snapshots_png = Path(a.out).with_name(Path(a.out).stem + "-snapshots.png")
subprocess.run([*kinetic_cli, "snapshots", str(work / "wave.h5"), "--records", "0,5,10",
                "--png", str(snapshots_png)], check=True)

# 3. the last snapshot in Python: P(v) in the densest and the most dilute cell
run = kinetic.load(work / "wave.h5")
x, v, P, t = run.phase_snapshot(-1)
dv = v[1] - v[0]
n = P.sum(axis=1) * dv
dense, dilute = int(np.argmax(n)), int(np.argmin(n))

fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
image = left.pcolormesh(x, v, np.log10(np.maximum(P, P.max() * 1e-8)).T, shading="auto",
                        cmap="viridis")
fig.colorbar(image, ax=left, label="log10 P(x, v)")
for cell, colour in ((dense, "w"), (dilute, "r")):
    left.axvline(x[cell], color=colour, lw=1, ls="--")
left.set_xlabel("x (mean free paths)")
left.set_ylabel("v")
left.set_title(f"P(x, v) at t = {t:g}")
for cell, label, colour in ((dense, "densest cell", "k"), (dilute, "most dilute cell", "r")):
    f = P[cell] / n[cell]
    T = float(np.sum(f * v ** 2) * dv - (np.sum(f * v) * dv) ** 2)
    right.semilogy(v, f, color=colour, label=f"{label}: n = {n[cell]:.2f}, T = {T:.3f}")
    right.semilogy(v, np.exp(-v ** 2 / (2 * T)) / np.sqrt(2 * np.pi * T), color=colour,
                   ls=":", lw=1)
    print(f"{label} (x = {x[cell]:.1f}): n = {n[cell]:.3f}, T = {T:.4f}")
right.set_ylim(1e-8, None)
right.set_xlabel("v")
right.set_ylabel("P(x, v) / n(x)")
right.set_title("local P(v) (dotted: the Gaussian of the same T)")
right.legend(frameon=False, fontsize=7, loc="upper left")
fig.tight_layout()
fig.savefig(a.out, dpi=110)
print(f"wrote {a.out} and {snapshots_png}")
