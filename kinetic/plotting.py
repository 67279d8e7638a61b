"""Figures (matplotlib, Agg), written atomically."""

from __future__ import annotations

import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .files import atomic_path  # noqa: E402
from .moments import moments  # noqa: E402


def _save(fig, path: str | os.PathLike) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def plot_distribution(P: np.ndarray, v: np.ndarray, path: str | os.PathLike,
                      title: str = "") -> Path:
    """P(v)/n on a log scale beside the Gaussian of the same mean and variance."""
    m = moments(P, v)
    f = P / m.density
    gauss = np.exp(-0.5 * (v - m.velocity) ** 2 / m.temperature) / np.sqrt(
        2 * np.pi * m.temperature)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.semilogy(v, np.where(f > 0, f, np.nan), "-", lw=2, label="kinetic P(v)/n")
    ax.semilogy(v, gauss, "--", lw=1.2, label=f"Gaussian, T = {m.temperature:.4g}")
    peak = f.max()
    ax.set_ylim(peak * 1e-14, peak * 3)
    ax.set_xlabel("v")
    ax.set_ylabel("P(v) / n")
    ax.set_title(title or f"T = {m.temperature:.4g}, kurtosis = {m.kurtosis:.4f}")
    ax.legend(frameon=False)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_series(series: dict[str, np.ndarray], path: str | os.PathLike, title: str = "") -> Path:
    """Temperature, kurtosis and, for driven runs, the energy-balance residual (free cooling:
    the share of the dissipation the unresolved pairs cannot carry out) against time."""
    t = series["t"]
    cooling = "log_temperature" in series
    fig, axes = plt.subplots(3, 1, figsize=(6, 7), sharex=True)
    if cooling:
        axes[0].plot(t, series["log_temperature"] / np.log(10.0))
        axes[0].set_ylabel("log10 T")
    else:
        axes[0].plot(t, series["temperature"])
        axes[0].set_ylabel("T")
    axes[1].plot(t, series["kurtosis"])
    axes[1].set_ylabel("kurtosis")
    third = "missing_dissipation" if cooling else "energy_balance_residual"
    axes[2].plot(t, np.abs(series[third]))
    axes[2].set_yscale("log")
    axes[2].set_ylabel("missing dissipation share" if cooling
                       else "|energy-balance residual|")
    axes[2].set_xlabel("t")
    if t.size > 2 and t[1] > 0 and t[-1] / max(t[1], 1e-300) > 1e3:
        for ax in axes:
            ax.set_xscale("log")
        if not cooling:
            axes[0].set_yscale("log")
    axes[0].set_title(title)
    for ax in axes:
        ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_dispersion(ks, eigenvalues, labels, path: str | os.PathLike, title: str = "",
                    branches: int = 6) -> Path:
    """Re and Im of the least damped eigenvalues of L_k against k, coloured by the mode each
    is labelled with (density, momentum, energy, kinetic)."""
    colours = {"density": "C0", "momentum": "C1", "energy": "C2", "kinetic": "0.5"}
    fig, (ax_re, ax_im) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    seen = set()
    for k, ws, ls in zip(ks, eigenvalues, labels, strict=True):
        for w, lab in list(zip(ws, ls, strict=True))[:branches]:
            kw = {"label": lab} if lab not in seen else {}
            seen.add(lab)
            ax_re.plot(k, w.real, "o", color=colours[lab], ms=4, **kw)
            ax_im.plot(k, w.imag, "o", color=colours[lab], ms=4)
    ax_re.set_ylabel("Re lambda")
    ax_im.set_ylabel("Im lambda")
    ax_im.set_xlabel("k")
    ax_re.axhline(0.0, color="k", lw=0.6)
    ax_re.legend(frameon=False, fontsize=8)
    ax_re.set_title(title)
    for ax in (ax_re, ax_im):
        ax.grid(alpha=0.3)
    return _save(fig, path)



def plot_isotropic(state, path: str | os.PathLike, title: str = "") -> Path:
    """f(|v|) of an isotropic state (d = 2, 3) on a log scale beside the Gaussian of the same T,
    with the ratio below."""
    g, d = state.grid, state.grid.dim
    v, f = g.v, state.density() / state.m.sum()
    T = state.temperature
    gauss = np.exp(-0.5 * v ** 2 / T) / (2 * np.pi * T) ** (d / 2)
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(6, 6), sharex=True,
                                 gridspec_kw={"height_ratios": [2.2, 1]})
    ax.semilogy(v, np.where(f > 0, f, np.nan), "-", lw=2, label=f"kinetic f(|v|), d = {d}")
    ax.semilogy(v, gauss, "--", lw=1.2, label=f"Gaussian, T = {T:.4g}")
    ax.set_ylim(f.max() * 1e-13, f.max() * 3)
    ax.set_ylabel("f(|v|) / n")
    ax.legend(frameon=False)
    ax.grid(alpha=0.3)
    ax.set_title(title or f"T = {T:.4g}, a2 = {state.a2:.4g}")
    bx.plot(v, f / gauss, "-")
    bx.axhline(1.0, color="0.5", lw=0.8)
    bx.set_yscale("log")
    bx.set_xlabel("|v|" if not state.cooling else "c = |v| / sqrt(T)")
    bx.set_ylabel("f / Gaussian")
    bx.grid(alpha=0.3)
    return _save(fig, path)


def plot_isotropic_series(run, path: str | os.PathLike) -> Path:
    """T (free cooling: log10 T with Haff's law of the last cooling rate), a2 and the cooling
    rate or the energy rate of an isotropic run (:class:`kinetic.isotropic.run.IsotropicRun`)
    against t."""
    s = {k: np.asarray(v) for k, v in run.series.items()}
    t = s["t"]
    fig, axes = plt.subplots(3, 1, figsize=(6, 7), sharex=True)
    if run.cooling:
        axes[0].plot(t, s["log_temperature"] / np.log(10.0), label="kinetic")
        p, z = run.params, s["cooling_rate"][-1]
        T0 = math.exp(s["log_temperature"][0])
        haff = T0 / (1 + 0.5 * z * p.Lambda * p.density * math.sqrt(T0) * t) ** 2
        axes[0].plot(t, np.log10(haff), "--", lw=1, label=f"Haff, zeta* = {z:.4g}")
        axes[0].set_ylabel("log10 T")
        axes[0].legend(frameon=False)
        axes[2].plot(t, s["cooling_rate"])
        axes[2].set_ylabel("zeta*")
    else:
        axes[0].plot(t, s["temperature"])
        axes[0].set_ylabel("T")
        axes[2].plot(t, s["energy_rate"])
        axes[2].axhline(0.0, color="0.5", lw=0.8)
        axes[2].set_ylabel("dE/dt per particle")
    axes[1].plot(t, s["a2"])
    axes[1].axhline(0.0, color="0.5", lw=0.8)
    axes[1].set_ylabel("a2")
    axes[2].set_xlabel("t")
    axes[0].set_title(f"d = {run.dim}, {run.rule}, r = {run.params.r:g}, tau = "
                      f"{run.params.tau:g}")
    return _save(fig, path)
