"""Report group ``hcs_instability`` (case file validation/cases/hcs.toml): the clustering
instability of the homogeneous cooling state, from its linear modes to the clusters.

Rows, each with its rule (the case file says why each tolerance is what it is):

* the exact k -> 0 eigenvalues of the HCS operator (checks) and k_c(r) (info);
* the growth of the phase-space ring's modes against the eigenvalues, and T over Haff's law in
  the linear stage (checks); the clusters' run and its resolution warning (full mode);
* DSMC's S(k, s) in free cooling against the linear noise approximation (checks);
* ring MD in free cooling: T over Haff's law, the cooling exponent, S(k, s) and the onset of
  clustering against the LNA (info: one particle per mean free path, no molecular chaos).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from particles.free_cooling import haff_temperature

from .base import Group, _save, plt, row, seeded

#: the wavenumbers of the dispersion figure (1/l)
DISPERSION_K = np.linspace(0.0, 1.0, 21)
#: the LNA's c grid (the phase-space runs' dc; DSMC's table in the README used the same)
LNA_DC = 0.1
#: the LNA's scaled times for the MD comparison (its onset and S(k, s) are interpolated)
MD_LNA_TIMES = np.arange(0.0, 12.0 + 1e-9, 0.25)
#: the warning's threshold of the phase-space runs (kinetic.spatial.cooling.WARN_THERMAL_CELLS)
WARN_THERMAL_CELLS = 3.0


def _band(m: int) -> list[int]:
    return [m - 1, m, m + 1]


def onset_modes(n: int, band: list[float], count: int) -> list[int]:
    """``count`` ring modes evenly spaced over k l in ``band`` on a ring of n mean free paths
    (distinct, at least mode 1)."""
    lo, hi = (b * n / (2 * math.pi) for b in band)
    return sorted({max(1, round(m)) for m in np.linspace(lo, hi, count)})


def first_crossing(s: np.ndarray, y: np.ndarray, level: float) -> float:
    """The first s where y reaches ``level`` (linear interpolation; nan if never)."""
    s, y = np.asarray(s, dtype=float), np.asarray(y, dtype=float)
    hit = np.flatnonzero(y >= level)
    if hit.size == 0:
        return math.nan
    i = int(hit[0])
    if i == 0:
        return float(s[0])
    return float(s[i - 1] + (level - y[i - 1]) * (s[i] - s[i - 1]) / (y[i] - y[i - 1]))


def _mean_err(values) -> tuple[float, float]:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan


class HCSInstability(Group):
    name = "hcs_instability"
    title = "The clustering instability of the cooling state: modes, phase space, DSMC, MD"

    # ----------------------------------------------------------------- specs
    def _k0(self) -> list[dict]:
        c = self.case["k0"]
        out = [{"kind": "hcs_k0", "r": r, "cost": 3.0} for r in self.size(c)["r"]]
        out += [{"kind": "hcs_k0", "r": r, "kernel": "maxwell", "cost": 1.0}
                for r in c["maxwell_r"]]
        return out

    def _critical(self) -> list[dict]:
        return [{"kind": "hcs_critical", "r": r, "cost": 10.0}
                for r in self.size(self.case["critical"])["r"]]

    def _dispersion(self) -> dict:
        return {"kind": "hcs_dispersion", "r": self.case["critical"]["dispersion_r"],
                "k": DISPERSION_K.tolist(), "branches": 4, "cost": 12.0}

    def _growth(self) -> dict:
        c = self.case["growth"]
        q = self.size(c)
        return {"kind": "hcs_growth", **{k: c[k] for k in ("r", "dc", "rtol", "amplitude",
                                                             "settle")},
                "length": q["length"], "nx": q["nx"], "modes": q["modes"],
                "s_end": q["s_end"], "haff_s": q["haff_s"],
                "cost": q["nx"] * q["s_end"] / 200.0}

    def _clusters(self) -> dict | None:
        from ..hcs_growth import CRITICAL_K

        c = self.case["clusters"]
        q = self.size(c)
        if "s_end" not in q:
            return None
        return {"kind": "hcs_clusters", **{k: c[k] for k in ("r", "dc", "rtol", "length", "nx",
                                                               "amplitude")},
                "k_c": CRITICAL_K, "s_end": q["s_end"], "cost": 400.0}

    def _dsmc(self) -> list[tuple[dict, list[dict], dict, dict]]:
        c = self.case["dsmc"]
        q = self.size(c)
        times = q.get("times", c["times"])
        out = []
        for case in c["cases"]:
            if case["r"] not in q["r"]:
                continue
            modes = sorted({b for m in case["bands"] for b in _band(m)})
            per = c["runs_per_task"]
            runs = [{"kind": "hcs_dsmc", "r": case["r"], "modes": modes, "runs": per,
                     "seed0": 1 + j * per, "times": times, "n": c["n"], "Lambda": c["Lambda"],
                     "ds": c["ds"], "cost": per * max(times) * 0.15}
                    for j in range(q["runs"] // per)]
            lna = {"kind": "hcs_lna", "r": case["r"], "window": 2.0 * c["Lambda"],
                   "dc": LNA_DC, "length": c["n"] * c["Lambda"], "modes": modes,
                   "times": times, "cost": 1.3 * len(modes)}
            # the LNA's grid error: the same on the grid of twice the spacing
            coarse = dict(lna, dc=2 * LNA_DC, cost=0.3 * len(modes))
            out.append((case, runs, lna, coarse))
        return out

    def _md(self) -> tuple[list[int], list[dict], dict]:
        c = self.case["md"]
        q = self.size(c)
        modes = sorted({b for m in c["bands"] for b in _band(m)}
                       | set(onset_modes(c["n"], c["onset_band"], c["onset_modes"])))
        runs = [seeded({"kind": "hcs_md", "r": c["r"], "n": c["n"], "delta": c["delta"],
                        "step": 0.01, "ds": c["ds"], "modes": modes, "t": q["t"],
                        "t_end": q["t_end"], "replica": j, "map": j == 0,
                        "cost": 0.01 * q["t_end"]})
                for j in range(q["seeds"])]
        lna = {"kind": "hcs_lna", "r": c["r"], "window": 0.0, "dc": LNA_DC,
               "length": float(c["n"]), "modes": modes, "times": MD_LNA_TIMES.tolist(),
               "cost": 1.3 * len(modes)}
        return modes, runs, lna

    def specs(self) -> list[dict]:
        out = self._k0() + self._critical() + [self._dispersion(), self._growth()]
        clusters = self._clusters()
        if clusters is not None:
            out.append(clusters)
        for _case, runs, lna, coarse in self._dsmc():
            out += runs + [lna, coarse]
        _modes, runs, lna = self._md()
        return out + runs + [lna]

    # ------------------------------------------------------------------ rows
    def _row(self, name, quantity, reference, source, measured, uncertainty, tolerance, rule,
             comparison, **kw) -> dict:
        return row(self.name, name, quantity, reference, source, measured, uncertainty,
                   tolerance, rule, comparison, **kw)

    def _k0_rows(self, res: dict) -> list[dict]:
        rows = []
        exact = self.case["k0"]["exact"]
        for spec in self._k0():
            out = self.get(res, spec)
            kernel = spec.get("kernel", "hard-rods")
            label = f"HCS k -> 0, {kernel}, r = {spec['r']:g}"
            if out is None:
                rows.append(self.failed_row(label, "eigenvalues", spec, res))
                continue
            z, zc = out["zeta"], out["coarse_zeta"]
            for mode in ("density", "momentum"):
                rows.append(self._row(
                    f"{label}: {mode} eigenvalue", "lambda / zeta*", out["exact"][mode] / z,
                    "exact (conservation and the dilation's moment identity)",
                    out["values"][mode] / z, None, exact, "within",
                    f"nv = {out['nv']}, dc = {out['dc']:.4g}",
                    tolerance_parts={"exact": exact}))
            measured = out["values"]["temperature"] / z
            coarse = out["coarse_values"]["temperature"] / zc
            grid_error = abs(measured - coarse)
            if kernel == "hard-rods":
                # exact on the grid since the scaling identities are enforced
                # (kinetic.linear.hcs.with_hcs_identities): a round-off check like the
                # density's and the momentum's (the grid's own O(dc^2) value is a test's)
                rows.append(self._row(
                    f"{label}: temperature eigenvalue", "lambda / zeta*", -0.5,
                    "exact (the scaling of Q for hard rods, enforced on the grid by "
                    "with_hcs_identities)", measured, None, exact, "within",
                    f"nv = {out['nv']}, dc = {out['dc']:.4g}; against dc x 2: "
                    f"{grid_error:.2g}", tolerance_parts={"exact": exact}))
            else:
                rows.append(self._row(
                    f"{label}: temperature eigenvalue", "lambda / zeta*", 0.0,
                    "exact for Maxwell molecules (untruncated tail)", measured, grid_error,
                    None, "info", "set by the truncated c^-4 tail at cmax = "
                    f"{out['cmax']:.3g}, not by dc: no tolerance"))
        return rows

    def _critical_rows(self, res: dict) -> list[dict]:
        rows = []
        for spec in self._critical():
            out = self.get(res, spec)
            label = f"k_c at r = {spec['r']:g}"
            if out is None:
                rows.append(self.failed_row(label, "k_c l", spec, res))
                continue
            hydro = out["hydrodynamic_critical_wavenumber"]
            rows.append(self._row(
                label, "k_c l", hydro, "Navier-Stokes order from the same operator",
                out["critical_wavenumber"], out["critical_wavenumber_error"], None, "info",
                f"kinetic / Navier-Stokes = {out['critical_wavenumber'] / hydro:.4f}; "
                f"zeta* = {out['zeta']:.5g}; modes longer than "
                f"{2 * math.pi / out['critical_wavenumber']:.3g} l grow",
                inputs={"zeta": out["zeta"], "nv": out["nv"]}))
        return rows

    def _growth_rows(self, res: dict) -> tuple[list[dict], dict | None]:
        c = self.case["growth"]
        spec = self._growth()
        out = self.get(res, spec)
        if out is None:
            return [self.failed_row("phase-space growth", "rate", spec, res)], None
        rows = []
        window = out["fit_window"]
        for g in out["growth"]:
            lam = g["eigenvalue"]
            rows.append(self._row(
                f"phase-space ring L = {spec['length']:g} l, nx = {spec['nx']}: growth of mode "
                f"{g['mode']} (k l = {g['k']:.4f})", "rate per unit s", lam,
                "top eigenvalue of L_k, same c grid", g["measured"], None,
                c["growth"] * abs(lam), "within",
                f"relative error {g['relative_error']:+.2e}; fit over s = {window[0]:g} to "
                f"{window[1]:g}", tolerance_parts={"relative": c["growth"]}))
        h = out["haff_check"]
        rows.append(self._row(
            f"phase-space ring: T over Haff's law at s = {h['s']:g}", "T / T_Haff", 1.0,
            "Haff's law of the same start (linear stage)", h["T_over_haff"], None, c["haff"],
            "within", f"{out['s_reached']:g} units of s in {out['wall_s']:.0f} s",
            tolerance_parts={"haff": c["haff"]}))
        return rows, out

    @staticmethod
    def _warning_s(warnings: list[str], key: str) -> float | None:
        for w in warnings:
            if w.startswith(key):
                m = re.search(r"at s = ([0-9.eE+-]+)", w)
                return float(m.group(1)) if m else None
        return None

    def _cluster_rows(self, res: dict) -> tuple[list[dict], dict | None]:
        spec = self._clusters()
        if spec is None:
            return [], None
        out = self.get(res, spec)
        if out is None:
            return [self.failed_row("clusters run", "records", spec, res)], None
        s = np.asarray(out["s"])
        width = np.asarray(out["thermal_width_cells"])
        warned = self._warning_s(out["warnings"], "thermal width")
        before = int(np.sum((width < WARN_THERMAL_CELLS)
                            & (s < (warned if warned is not None else np.inf))))
        label = f"clusters (L = {spec['length']:g} l, nx = {spec['nx']})"
        rows = [self._row(
            f"{label}: records below {WARN_THERMAL_CELLS:g} cells of c before the warning",
            "records", 0, "the run's resolution warning", before, None, 0, "within",
            f"warned at s = {warned}; stopped: {out['stopped'] or 'no (reached s_end)'}")]
        T, haff = np.asarray(out["temperature"]), np.asarray(out["haff_temperature"])
        i_max = int(np.argmax(out["max_density"]))
        for name, quantity, value, note in (
                ("densest cell", "n_max / n", out["max_density"][i_max],
                 f"at s = {s[i_max]:g}"),
                ("T over Haff's law at the end", "T / T_Haff", T[-1] / haff[-1],
                 f"s = {s[-1]:g}"),
                ("thermal part of T at the end", "T_thermal / T",
                 out["thermal_temperature"][-1] / T[-1], f"s = {s[-1]:g}: the rest is flow"),
                ("narrowest thermal width", "cells of c", float(width.min()),
                 f"warning below {WARN_THERMAL_CELLS:g}"),
                ("narrowest cluster", "cells of x", float(np.min(out["cluster_width_cells"])),
                 "")):
            rows.append(self._row(f"{label}: {name}", quantity, None, "", value, None, None,
                                  "info", note))
        return rows, out

    def _dsmc_rows(self, res: dict) -> tuple[list[dict], list]:
        c = self.case["dsmc"]
        rows, curves = [], []
        for case, runs, lna_spec, coarse_spec in self._dsmc():
            outs = [self.get(res, s) for s in runs]
            lna = self.get(res, lna_spec)
            coarse = self.get(res, coarse_spec)
            label = f"DSMC free cooling r = {case['r']:g}"
            missing = next((s for s, o in zip(runs, outs, strict=True) if o is None), None)
            if missing is not None or lna is None or coarse is None:
                rows.append(self.failed_row(label, "S(k, s)", missing or (
                    lna_spec if lna is None else coarse_spec), res))
                continue
            modes = lna["modes"]
            times = np.asarray(lna["times"])
            total = np.sum([o["sum"] for o in outs], axis=0)        # (times, modes)
            total_sq = np.sum([o["sum_sq"] for o in outs], axis=0)
            n_runs = sum(o["runs"] for o in outs)
            S_lna = np.asarray(lna["S"]).T                          # (times, modes)
            grid_error = np.abs(S_lna - np.asarray(coarse["S"]).T)  # |S(dc) - S(2 dc)|
            centres = case["bands"]
            band_lna = {m: S_lna[:, [modes.index(b) for b in _band(m)]].mean(axis=1)
                        for m in centres}
            largest = np.max(np.array(list(band_lna.values())), axis=0)
            L_mfp = c["n"] * c["Lambda"]
            for m in centres:
                cols = [modes.index(b) for b in _band(m)]
                count = n_runs * len(cols)
                measured_curve = []
                for i, s in enumerate(times):
                    mean = float(total[i, cols].sum() / count)
                    var = (float(total_sq[i, cols].sum()) - count * mean * mean) / (count - 1)
                    err = math.sqrt(max(var, 0.0) / count)
                    measured_curve.append((mean, err))
                    if largest[i] > c["s_linear"]:
                        continue
                    ref = float(band_lna[m][i])
                    lna_error = float(grid_error[i, cols].mean())
                    tol = c["sigmas"] * err + c["expansion"] * ref
                    rows.append(self._row(
                        f"{label}: S, modes {m - 1}-{m + 1} (k l = "
                        f"{2 * math.pi * m / L_mfp:.3f}), s = {s:g}", "S(k, s)", ref,
                        "LNA around the HCS (kinetic.fluctuations.hcs)", mean, err, tol,
                        "within", f"{n_runs} runs x 3 modes; z = {(mean - ref) / err:+.2f}; "
                        f"LNA grid error <= {lna_error:.1g}",
                        tolerance_parts={"sigmas": c["sigmas"], "uncertainty": err,
                                         "expansion": c["expansion"] * ref},
                        inputs={"lna_grid_error": lna_error}))
                curves.append((case["r"], m, 2 * math.pi * m / L_mfp, times,
                               np.array(measured_curve), band_lna[m]))
        return rows, curves

    def _md_rows(self, res: dict) -> tuple[list[dict], dict | None]:
        c = self.case["md"]
        q = self.size(c)
        modes, runs, lna_spec = self._md()
        outs = [self.get(res, s) for s in runs]
        lna = self.get(res, lna_spec)
        label = f"ring MD free cooling N = {c['n']}, r = {c['r']:g}"
        missing = next((s for s, o in zip(runs, outs, strict=True) if o is None), None)
        if missing is not None or lna is None:
            return [self.failed_row(label, "T, S", missing or lna_spec, res)], None
        zeta = lna["zeta"]
        rows = []
        targets = outs[0]["t_targets"]
        ratios = {t: [] for t in targets}
        exponents = []
        for o in outs:
            T0 = o["temperature"][0]
            for t, T in zip(targets, o["temperature_at"], strict=True):
                if T is not None:
                    ratios[t].append(T / float(haff_temperature(T0, zeta, 1.0, t)))
            t_arr, T_arr = np.asarray(o["t"]), np.asarray(o["temperature"])
            if o.get("collapse") is None:      # the last decade of a whole run
                keep = t_arr >= t_arr[-1] / 10
                exponents.append(float(np.polyfit(np.log(t_arr[keep]), np.log(T_arr[keep]),
                                                  1)[0]))
        for t in targets:
            mean, err = _mean_err(ratios[t])
            rows.append(self._row(f"{label}: T over Haff's law at t = {t:g}", "T / T_Haff",
                                  1.0, "Haff's law with the HCS's zeta*", mean, err, None,
                                  "info", f"{len(ratios[t])} seeds"))
        mean, err = _mean_err(exponents)
        rows.append(self._row(
            f"{label}: cooling exponent over t = {q['t_end'] / 10:g} to {q['t_end']:g}",
            "d ln T / d ln t", -2.0 / 3.0, "Ben-Naim et al., PRL 83, 4069 (1999)", mean, err,
            None, "info", f"Haff's law: -2; the {len(exponents)} runs that did not collapse"))
        lna_times = np.asarray(lna["times"])
        S_lna = np.asarray(lna["S"])                                   # (modes, times)
        # S per seed on the LNA's s grid (MD's s from its own T(t))
        S_md = []
        for o in outs:
            s_o, S_o = np.asarray(o["s"]), np.asarray(o["S"])          # (steps, modes)
            inside = lna_times <= s_o[-1]
            S_md.append(np.array([np.where(inside, np.interp(lna_times, s_o, S_o[:, j]),
                                           np.nan) for j in range(len(modes))]))
        S_md = np.array(S_md)                                          # (seeds, modes, times)
        for m in c["bands"]:
            cols = [modes.index(b) for b in _band(m)]
            for s in c["s"]:
                i = int(np.argmin(np.abs(lna_times - s)))
                per_seed = np.nanmean(S_md[:, cols, i], axis=1)
                mean, err = _mean_err(per_seed)
                ref = float(S_lna[cols, i].mean())
                rows.append(self._row(
                    f"{label}: S, modes {m - 1}-{m + 1} (k l = {2 * math.pi * m / c['n']:.3f})"
                    f", s = {s:g}", "S(k, s)", ref, "LNA, local collisions", mean, err, None,
                    "info", f"MD / LNA = {mean / ref:.3g}"))
        onset = onset_modes(c["n"], c["onset_band"], c["onset_modes"])
        cols = [modes.index(b) for b in onset]
        lna_onset = first_crossing(lna_times, S_lna[cols].mean(axis=0), c["onset_S"])
        md_onsets, md_onset_t = [], []
        for o in outs:
            S_o = np.asarray(o["S"])[:, cols].mean(axis=1)
            s_on = first_crossing(np.asarray(o["s"]), S_o, c["onset_S"])
            md_onsets.append(s_on)
            md_onset_t.append(float(np.interp(s_on, o["s"], o["t"])) if math.isfinite(s_on)
                              else math.nan)
        mean, err = _mean_err(md_onsets)
        rows.append(self._row(
            f"{label}: onset of clustering (mean S of modes {onset[0]}-{onset[-1]} reaches "
            f"{c['onset_S']:g})", "s", lna_onset, "LNA, local collisions", mean, err, None,
            "info", f"MD at t = {_mean_err(md_onset_t)[0]:.3g}"))
        collapsed = [o["collapse"] for o in outs if o.get("collapse")]
        rows.append(self._row(
            f"{label}: runs that collapsed inelastically before t = {q['t_end']:g}", "runs",
            None, "", len(collapsed), None, None, "info",
            (f"earliest at t = {min(c['t'] for c in collapsed):.4g} (s = "
             f"{min(c['s'] for c in collapsed):.3g}); their histories end there"
             if collapsed else "none") + f"; {len(outs)} runs"))
        share = [o["regularised_collisions"] / max(o["collisions"], 1) for o in outs]
        mean, err = _mean_err(share)
        rows.append(self._row(f"{label}: collisions made elastic (|g| < {c['delta']:g})",
                              "share", None, "", mean, err, None, "info",
                              "the collapse guard"))
        return rows, {"outs": outs, "lna_times": lna_times, "S_lna": S_lna, "S_md": S_md,
                      "modes": modes, "zeta": zeta}

    # --------------------------------------------------------------- figures
    def _figure_modes(self, res: dict, growth: dict | None, figdir: Path) -> str:
        disp = self.get(res, self._dispersion())
        fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
        if disp is not None:
            rates = np.asarray(disp["growth_rates"])
            for j in range(rates.shape[1]):
                a.plot(disp["k"], rates[:, j], lw=1.2, color=f"C{j}")
            a.axhline(0.0, color="k", lw=0.5)
            a.set_title(f"HCS dispersion, r = {self.case['critical']['dispersion_r']:g}",
                        fontsize=9)
        if growth is not None:
            g = growth["growth"]
            a.plot([x["k"] for x in g], [x["measured"] for x in g], "ko", ms=4,
                   label="phase-space run")
            a.legend(frameon=False, fontsize=8)
        a.set_xlabel("k l")
        a.set_ylabel("Re lambda (per unit s)")
        crit = [(s["r"], self.get(res, s)) for s in self._critical()]
        crit = [(r, o) for r, o in crit if o is not None]
        if crit:
            b.errorbar([r for r, _ in crit], [o["critical_wavenumber"] for _, o in crit],
                       yerr=[o["critical_wavenumber_error"] for _, o in crit], fmt="o-",
                       ms=4, label="kinetic")
            b.plot([r for r, _ in crit],
                   [o["hydrodynamic_critical_wavenumber"] for _, o in crit], "s--", ms=4,
                   label="Navier-Stokes order")
            b.legend(frameon=False, fontsize=8)
        b.set_xlabel("r")
        b.set_ylabel("k_c l")
        b.set_title("modes with k < k_c grow", fontsize=9)
        fig.tight_layout()
        return _save(fig, figdir, "hcs_dispersion.png")

    def _figure_maps(self, growth: dict | None, clusters: dict | None, md: dict | None,
                     figdir: Path) -> str:
        fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
        kin = clusters if clusters is not None else growth
        if kin is not None:
            m = kin["map"]
            n = np.asarray(m["density"])
            im = a.pcolormesh(m["x"], m["s"], n, shading="nearest", cmap="viridis")
            fig.colorbar(im, ax=a, label="n(x, s) / n")
            a.set_title("kinetic phase space: " + ("the clusters run" if clusters is not None
                        else "the growth run (linear stage)"), fontsize=9)
        a.set_xlabel("x / l")
        a.set_ylabel("s")
        if md is not None and "map" in md["outs"][0]:
            m = md["outs"][0]["map"]
            occ = np.asarray(m["occupancy"], dtype=float)
            occ /= occ.mean(axis=1, keepdims=True)
            n_md = self.case["md"]["n"]
            x = (np.arange(occ.shape[1]) + 0.5) * n_md / occ.shape[1]
            im = b.pcolormesh(x, m["s"], occ, shading="nearest", cmap="viridis",
                              vmax=float(np.quantile(occ, 0.995)))
            fig.colorbar(im, ax=b, label="box occupancy / mean")
            b.set_title(f"ring MD, N = {n_md} (one particle per l)", fontsize=9)
        b.set_xlabel("x / l")
        b.set_ylabel("s")
        fig.tight_layout()
        return _save(fig, figdir, "hcs_clusters.png")

    def _figure_structure(self, curves: list, md: dict | None, clusters: dict | None,
                          figdir: Path) -> str:
        fig, (a, b, c) = plt.subplots(1, 3, figsize=(14, 4))
        for j, (r, _m, k, times, meas, lna) in enumerate(curves):
            color = f"C{j % 10}"
            a.errorbar(times, meas[:, 0], yerr=meas[:, 1], fmt="o", ms=3, color=color,
                       label=f"r = {r:g}, k l = {k:.3f}")
            a.plot(times, lna, "-", color=color, lw=1)
        a.set_yscale("log")
        a.set_xlabel("s")
        a.set_ylabel("S(k, s)")
        a.set_title("DSMC (points) and the LNA (lines)", fontsize=9)
        a.legend(frameon=False, fontsize=6)
        if md is not None:
            modes = md["modes"]
            for j, m in enumerate(self.case["md"]["bands"]):
                cols = [modes.index(x) for x in _band(m)]
                color = f"C{j}"
                b.plot(md["lna_times"], md["S_lna"][cols].mean(axis=0), "-", color=color,
                       lw=1, label=f"k l = {2 * math.pi * m / self.case['md']['n']:.3f}")
                b.plot(md["lna_times"], np.nanmean(md["S_md"][:, cols], axis=(0, 1)), "o",
                       ms=2, color=color)
            b.set_yscale("log")
            b.legend(frameon=False, fontsize=7)
            for o in md["outs"][:4]:
                t, T = np.asarray(o["t"][1:]), np.asarray(o["temperature"][1:])
                c.loglog(t, T, lw=0.8, color="C0", alpha=0.6)
            t = np.geomspace(0.01, max(o["t"][-1] for o in md["outs"]), 100)
            c.loglog(t, haff_temperature(1.0, md["zeta"], 1.0, t), "k--", lw=1,
                     label="Haff's law (zeta* of the HCS)")
        if clusters is not None:
            t, T = np.asarray(clusters["t"][1:]), np.asarray(clusters["temperature"][1:])
            c.loglog(t, T / clusters["temperature"][0], "C3-", lw=1.2,
                     label="kinetic phase-space ring")
        b.set_xlabel("s")
        b.set_ylabel("S(k, s)")
        b.set_title("ring MD (points) and the LNA at l = 0 (lines)", fontsize=9)
        c.set_xlabel("t")
        c.set_ylabel("T / T0")
        c.set_title("free cooling: MD (blue), Haff's law", fontsize=9)
        c.legend(frameon=False, fontsize=7)
        fig.tight_layout()
        return _save(fig, figdir, "hcs_structure.png")

    def rows(self, res: dict, figdir: Path) -> tuple[list[dict], list[str]]:
        rows = self._k0_rows(res) + self._critical_rows(res)
        growth_rows, growth = self._growth_rows(res)
        cluster_rows, clusters = self._cluster_rows(res)
        dsmc_rows, curves = self._dsmc_rows(res)
        md_rows, md = self._md_rows(res)
        rows += growth_rows + cluster_rows + dsmc_rows + md_rows
        figs = [self._figure_modes(res, growth, figdir),
                self._figure_maps(growth, clusters, md, figdir),
                self._figure_structure(curves, md, clusters, figdir)]
        return rows, figs
