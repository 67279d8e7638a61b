"""Report group ``kinetic_cooling``: free cooling and the homogeneous cooling state against
exact results and DSMC."""

from __future__ import annotations

import math

import numpy as np

from .base import Group, _save, plt, row, seeded


# ------------------------------------------------------------ free cooling and the HCS
def _mass_beyond_cells(c: np.ndarray, f: np.ndarray, a: float) -> float:
    """Mass of cell averages f (uniform cells centred on c) beyond |c| = a: the cumulative is
    exact at the cell edges and linear inside a cell."""
    dc = c[1] - c[0]
    edges = np.concatenate([c - dc / 2, [c[-1] + dc / 2]])
    cum = np.concatenate([[0.0], np.cumsum(f * dc)])
    total = cum[-1]
    return float((np.interp(-a, edges, cum) + total - np.interp(a, edges, cum)) / total)


def _mass_beyond_points(c: np.ndarray, f: np.ndarray, a: float) -> float:
    """Mass of point values f(c) beyond |c| = a, by the trapezoid rule (normalised by the
    total over the grid)."""
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(c))])
    total = cum[-1]
    return float((np.interp(-a, c, cum) + total - np.interp(a, c, cum)) / total)


class Cooling(Group):
    name = "kinetic_cooling"
    title = "Free cooling and the homogeneous cooling state (exact Maxwell results, DSMC)"

    # specs ---------------------------------------------------------------
    def maxwell_specs(self) -> tuple[dict, dict]:
        m = self.case["maxwell"]
        run = {"kind": "kinetic_cooling_run", "r": m["r"], "kernel": "maxwell",
               "t_end": m["t_end"], "interval": m["interval"],
               "profile_times": m["profile_times"], "cost": 40.0}
        ref = {"kind": "maxwell_fourier", "r": m["r"], "times": m["profile_times"],
               "cmax": m["fourier"]["cmax"], "dc": m["fourier"]["dc"], "cost": 20.0}
        return run, ref

    def rod_specs(self, r: float) -> dict:
        c = self.case["hard_rods"]
        q = self.size(c)
        base = {"kind": "dsmc", "mode": "homogeneous", "n": q["n"], "length": float(q["n"]),
                "r": r, "tau": math.inf, "rescale": True, "t_end": q["t_end"],
                "t_equil": q["t_equil"], "snapshot": 1.0}
        cost = q["n"] * q["t_end"] / c["dt"] / 1e8
        return {"hcs": {"kind": "kinetic_hcs", "r": r, "cost": 3.0},
                "run": {"kind": "kinetic_cooling_run", "r": r, "t_end": c["run_t_end"],
                        "interval": c["run_t_end"] / 10, "cost": 10.0},
                "d1": seeded(dict(base, dt=c["dt"], cost=cost)),
                "d2": seeded(dict(base, dt=c["dt"] / 2, cost=2 * cost))}

    def extrapolation_specs(self) -> tuple[list[dict], dict]:
        c = self.case["extrapolation"]
        accuracy = [{"kind": "hcs_extrapolation", "r": r, "nv": c["nv"],
                     "reference_nv": c["reference_nv"], "cost": 8.0} for r in c["r"]]
        bench = {"kind": "hcs_extrapolation_benchmark", "r": list(c["r"]), "nv": c["nv"],
                 "repeats": c["repeats"], "target": c["target"], "nv_max": c["nv_max"],
                 "order4_target": self.case["fourth_order"]["target"], "exclusive": True}
        return accuracy, bench

    def specs(self):
        out = list(self.maxwell_specs())
        for r in self.case["hard_rods"]["r"]:
            out += list(self.rod_specs(r).values())
        accuracy, bench = self.extrapolation_specs()
        return out + accuracy + [bench]

    # rows ----------------------------------------------------------------
    def rows(self, res, figdir):
        rows, figs = self._maxwell_rows(res, figdir)
        r2, f2 = self._rod_rows(res, figdir)
        return (rows + r2 + self._extrapolation_rows(res) + self._fourth_order_rows(res),
                figs + f2)

    def _extrapolation_rows(self, res):
        c = self.case["extrapolation"]
        g = self.name
        accuracy, bench_spec = self.extrapolation_specs()
        rows = []
        for spec in accuracy:
            r, out = spec["r"], self.get(res, spec)
            name = f"hard rods r={r:g}: extrapolated HCS (nv = {c['nv']})"
            if out is None:
                rows.append(self.failed_row(name, "", spec, res))
                continue
            ex = out["extrapolated"]
            for key, label in (("kurtosis", "kurtosis"), ("cooling_rate", "cooling rate")):
                ref, spread = out[f"reference_{key}"], out[f"reference_{key}_spread"]
                rows.append(row(g, f"{name}: {label}", f"{label}, extrapolated in dc", ref,
                                "the same fit of independent solves on nv = " + ", ".join(
                                    str(n) for n in out["reference_nv"][:3]),
                                ex[key], ex[f"{key}_error"], ex[f"{key}_error"] + spread,
                                "within", f"reported error {ex[f'{key}_error']:.2g}, "
                                f"reference spread {spread:.2g}; the finest grid's own value "
                                + (f"{ex['kurtosis_grid']:.7g}" if key == "kurtosis" else
                                   f"{out[f'reference_{key}_plain'][0]:.7g} (nv = "
                                   f"{out['reference_nv'][0]})"),
                                tolerance_parts={"reported_error": ex[f"{key}_error"],
                                                 "reference_spread": spread}))
            rel = ex["kurtosis_error"] / ex["kurtosis"]
            rows.append(row(g, f"{name}: reported kurtosis error", "reported relative error of "
                            "the kurtosis", c["target"], "the issue's target", rel, None, 0.0,
                            "below", f"{ex['kurtosis_error']:.2g} on {ex['kurtosis']:.7g}"))
        b = self.get(res, bench_spec)
        if b is None:
            return rows + [self.failed_row("extrapolated HCS wall time", "s", bench_spec, res)]
        for r in c["r"]:
            t = b[f"{r:g}"]
            name = f"hard rods r={r:g}: extrapolated HCS (nv = {c['nv']})"
            rows.append(self._wall_time_row(f"{name}: wall time", "median wall time of the "
                                            "extrapolated cooling state (s)", t["walls"],
                                            t["median"], c["target_s"]))
            pr = t["present"]
            rows.append(row(g, f"hard rods r={r:g}: present rule to the same target, over "
                            "the extrapolation", "wall-time ratio, same run", None, "",
                            t["present_wall_s"] / t["median"], None, None, "info",
                            f"the present rule (--tol {c['target']:g}): nv = {pr['nv']}, "
                            f"{t['present_wall_s']:.2f} s, kurtosis {pr['kurtosis']:.7g} +- "
                            f"{pr['kurtosis_error']:.2g} (converged: {pr['converged']}); "
                            f"extrapolated {t['median']:.2f} s, "
                            f"{t['extrapolated']['kurtosis']:.7g} +- "
                            f"{t['extrapolated']['kurtosis_error']:.2g}"))
        return rows

    def _wall_time_row(self, name: str, quantity: str, walls: list, median: float,
                       target_s: float):
        """A wall-time row below ``target_s`` with [extrapolation]'s benchmark margin: sigmas x
        sigma x target_s, sigma the larger of the spread within the run and run to run."""
        e = self.case["extrapolation"]
        within = (max(walls) - min(walls)) / (2.0 * median) if len(walls) > 1 else 0.0
        sigma = max(within, e["run_to_run"])
        margin = e["sigmas"] * sigma * target_s
        return row(self.name, name, quantity, target_s, "the issue's target", median,
                   sigma * median, -margin, "below",
                   f"{len(walls)} repeats, timed alone: " + ", ".join(f"{w:.2f}" for w in walls)
                   + f"; spread within the run {100 * within:.1f} %, run to run "
                   f"{100 * e['run_to_run']:.0f} %; margin {e['sigmas']:g} sigma = "
                   f"{margin:.3g} s",
                   tolerance_parts={"spread_sigmas": e["sigmas"], "relative_spread": sigma,
                                    "within_run_spread": within,
                                    "run_to_run_spread": e["run_to_run"]})

    def _fourth_order_rows(self, res):
        """The order-4 cooling state against [extrapolation]'s reference, its reported error,
        negative mass and wall time (cases/cooling.toml [fourth_order])."""
        c = self.case["fourth_order"]
        g = self.name
        accuracy, bench_spec = self.extrapolation_specs()
        b = self.get(res, bench_spec)
        rows = []
        for spec in accuracy:
            r = spec["r"]
            name = f"hard rods r={r:g}: order-4 HCS to {c['target']:g}"
            ref = self.get(res, spec)
            if b is None or ref is None or "order4" not in b[f"{r:g}"]:
                rows.append(self.failed_row(name, "", bench_spec if b is None else spec, res))
                continue
            t = b[f"{r:g}"]
            o = t["order4"]
            for key, label in (("kurtosis", "kurtosis"), ("cooling_rate", "cooling rate")):
                x_ref, spread = ref[f"reference_{key}"], ref[f"reference_{key}_spread"]
                rows.append(row(g, f"{name}: {label}", f"{label}, order-4 grid", x_ref,
                                "the order-2 fit of independent solves on nv = " + ", ".join(
                                    str(n) for n in ref["reference_nv"][:3]),
                                o[key], o[f"{key}_error"], o[f"{key}_error"] + spread,
                                "within", f"nv = {o['nv']}; reported error "
                                f"{o[f'{key}_error']:.2g}, reference spread {spread:.2g}",
                                tolerance_parts={"reported_error": o[f"{key}_error"],
                                                 "reference_spread": spread}))
            rows.append(row(g, f"{name}: reported kurtosis error", "reported relative error of "
                            "the kurtosis", c["target"], "the issue's target",
                            o["kurtosis_error"] / o["kurtosis"], None, 0.0, "below",
                            f"{o['kurtosis_error']:.2g} on {o['kurtosis']:.7g} (nv = "
                            f"{o['nv']})"))
            rows.append(row(g, f"{name}: negative mass", "share of the mass in negative values",
                            c["negative_mass"], "what the solvers accept (NEGATIVE_MASS_TOL)",
                            o["negative_mass"], None, 0.0, "below",
                            "the cubic rule's negative weights; nothing is clipped"))
            rows.append(self._wall_time_row(f"{name}: wall time", "median wall time of the "
                                            "order-4 cooling state to the target (s)",
                                            o["walls"], o["median"], c["target_s"]))
            pr = t["present"]
            rows.append(row(g, f"hard rods r={r:g}: present rule to the same target, over "
                            "order 4", "wall-time ratio, same run", None, "",
                            t["present_wall_s"] / o["median"], None, None, "info",
                            f"the present rule (order 2, --tol {c['target']:g}): nv = "
                            f"{pr['nv']}, {t['present_wall_s']:.2f} s, kurtosis "
                            f"{pr['kurtosis']:.7g} +- {pr['kurtosis_error']:.2g}; order 4: nv = "
                            f"{o['nv']}, {o['median']:.2f} s, {o['kurtosis']:.7g} +- "
                            f"{o['kurtosis_error']:.2g}"))
        return rows

    def _maxwell_rows(self, res, figdir):
        m = self.case["maxwell"]
        run_spec, ref_spec = self.maxwell_specs()
        run, ref = self.get(res, run_spec), self.get(res, ref_spec)
        if run is None:
            return [self.failed_row("Maxwell free cooling", "", run_spec, res)], []
        r = m["r"]
        p, q = (1 - r) / 2, (1 + r) / 2
        t = np.array(run["t"])
        T_x = np.exp(-2 * p * q * t)
        K_x = 6 * np.exp(2 * p * p * q * q * t) - 3
        dT = float(np.max(np.abs(np.array(run["temperature"]) / T_x - 1)))
        sel = K_x < m["kurtosis_limit"]
        dK = float(np.max(np.abs(np.array(run["kurtosis"])[sel] / K_x[sel] - 1)))
        dn = float(np.max(np.abs(np.array(run["density"]) - run["density"][0])))
        g = self.name
        src = "exact moment equations"
        rows = [
            row(g, f"Maxwell r={r}: T(t), defaults", "max |T/T_exact - 1| over the records",
                0.0, src, dT, None, m["temperature_tolerance"], "within",
                "kinetic free cooling vs exact (for Maxwell molecules W = (1-r^2)/2 T for any "
                "shape: T is exact by construction)"),
            row(g, f"Maxwell r={r}: kurtosis, defaults", "max |K/K_exact - 1| while K_exact < "
                f"{m['kurtosis_limit']:g}", 0.0, src, dK, None, m["kurtosis_tolerance"],
                "within", f"kinetic free cooling vs exact, t <= {t[sel][-1]:g}, nv "
                f"{run['nv'][0]:.0f} -> {run['nv'][-1]:.0f} as the range followed the tail"),
            row(g, f"Maxwell r={r}: mass", "max |n(t) - n(0)| / n(0)", 0.0, "conservation",
                dn, None, m["mass_tolerance"], "within", "kinetic free cooling"),
        ]
        # no silent loss: the outer band held less than the tolerance, or a warning says so
        frac = float(np.max(run["tail_fraction"]))
        tol = run["summary"]["tail_tol"]
        warned = len(run["warnings"])
        rows.append(row(g, f"Maxwell r={r}: no silent tail loss", "max share of the mass, "
                        "energy or fourth moment in the outer tenth of the range", tol,
                        "tail_tol (or a warning)", frac, None, tol, "within_or_warned",
                        f"{warned} warnings: " + (run["warnings"][0][:160] if warned else
                                                  "none needed"), inputs={"warnings": warned}))
        figs = []
        if ref is None:
            rows.append(self.failed_row("Maxwell P(c, t) vs Fourier", "", ref_spec, res))
            return rows, figs
        from ..references import maxwell_scaling_solution

        c_ref = np.array(ref["c"])
        fig, ax = plt.subplots(figsize=(6, 4.5))
        cc = np.geomspace(0.05, c_ref[-1], 200)
        ax.loglog(cc, maxwell_scaling_solution(cc), "k-", lw=2,
                  label="scaling solution 2/(pi (1+c^2)^2)")
        for prof, f_ref in zip(run["profiles"], ref["f"], strict=True):
            c, f = np.array(prof["c"]), np.array(prof["f"])
            f_ref = np.array(f_ref)
            ref_at = np.interp(c, c_ref, f_ref)
            core = np.abs(c) <= m["profile_range"]
            dev = float(np.max(np.abs(f[core] / ref_at[core] - 1)))
            rows.append(row(g, f"Maxwell P(c, t={prof['t']:g})", f"max |f/f_ref - 1| on |c| <= "
                            f"{m['profile_range']:g}", 0.0, "Fourier-space solution", dev,
                            None, m["profile_tolerance"], "within",
                            "kinetic vs exact finite-time solution"))
            for a in (3.0, 4.0):
                kin = _mass_beyond_cells(c, f, a)
                exact = _mass_beyond_points(c_ref, f_ref, a)
                d = kin / exact - 1
                rows.append(row(g, f"Maxwell tail mass beyond {a:g} sigma, t={prof['t']:g}",
                                "relative deviation", 0.0, "Fourier-space solution", d, None,
                                m["tail_tolerance"], "within",
                                f"kinetic {kin:.5g} vs exact {exact:.5g}",
                                inputs={"kinetic": kin, "exact": exact}))
            pos = c > 0
            line, = ax.loglog(c[pos], f[pos], "-", lw=1, label=f"kinetic, t = {prof['t']:g}")
            ax.loglog(c_ref[c_ref > 0], f_ref[c_ref > 0], ":", color=line.get_color(), lw=2,
                      label=f"exact (Fourier), t = {prof['t']:g}")
        ax.set_ylim(1e-9, 1)
        ax.set_xlim(0.05, c_ref[-1])
        ax.set_xlabel("c = v / sqrt(T)")
        ax.set_ylabel("f(c)")
        ax.set_title(f"1D inelastic Maxwell model, free cooling, r = {r}")
        ax.legend(frameon=False, fontsize=7)
        figs.append(_save(fig, figdir, "maxwell_cooling.png"))
        return rows, figs

    def _rod_rows(self, res, figdir):
        c = self.case["hard_rods"]
        q = self.size(c)
        k = c["sigmas"]
        g = self.name
        rows = []
        table = []
        for r in c["r"]:
            sp = self.rod_specs(r)
            hcs, run = self.get(res, sp["hcs"]), self.get(res, sp["run"])
            d1, d2 = self.get(res, sp["d1"]), self.get(res, sp["d2"])
            if hcs is None or d1 is None or d2 is None:
                bad = next(s for s, o in ((sp["hcs"], hcs), (sp["d1"], d1), (sp["d2"], d2))
                           if o is None)
                rows.append(self.failed_row(f"hard rods r={r}", "", bad, res))
                continue
            s1, s2 = d1["summary"], d2["summary"]

            def extrapolated(key: str, err: str, s1=s1, s2=s2) -> tuple[float, ...]:
                """Richardson from dt and dt/2 (DSMC's bias is linear in dt)."""
                a, b = s1[key], s2[key]
                return 2 * b - a, math.hypot(2 * s2[err], s1[err]), a, b

            quantities = (("kurtosis", "kurtosis_err", "kurtosis", "kurtosis_error",
                           "kurtosis"),
                          ("tail_mass_3", "tail_mass_3_err", "tail_mass_3",
                           "tail_mass_3_error", "mass beyond 3 sigma"),
                          ("tail_mass_4", "tail_mass_4_err", "tail_mass_4",
                           "tail_mass_4_error", "mass beyond 4 sigma"),
                          ("cooling_rate", "cooling_rate_err", "cooling_rate",
                           "cooling_rate_error", "cooling rate zeta*"))
            # a probability estimated from n samples cannot be resolved below one event
            resolution = 1.0 / (q["n"] * s2["snapshots_used"])
            for dkey, derr, kkey, kerr, label in quantities:
                X, dX, a, b = extrapolated(dkey, derr)
                if dkey.startswith("tail_mass"):
                    dX = max(dX, resolution)
                tol = k * dX + hcs[kerr]
                rows.append(row(g, f"hard rods r={r}: HCS {label}", f"DSMC {label}, "
                                f"Richardson from dt = {c['dt']:g}, {c['dt'] / 2:g}",
                                hcs[kkey], "kinetic cooling state (Newton)", X, dX, tol,
                                "within",
                                f"kinetic vs DSMC (DSMC at dt: {a:.5g}, dt/2: {b:.5g}; "
                                f"kinetic error estimate {hcs[kerr]:.2g})",
                                tolerance_parts={"sigmas": k, "uncertainty": dX,
                                                 "kinetic_error": hcs[kerr]},
                                inputs={"dsmc_dt": a, "dsmc_dt_half": b,
                                        "resolution": resolution}))
            if run is not None:
                X, dX, _, _ = extrapolated("kurtosis", "kurtosis_err")
                K_run = run["kurtosis"][-1]
                tol = k * dX + hcs["kurtosis_error"]
                rows.append(row(g, f"hard rods r={r}: kurtosis at t = {run['t'][-1]:.0e}",
                                "DSMC kurtosis (as above)", K_run,
                                "kinetic free-cooling run, defaults", X, dX, tol, "within",
                                f"kinetic run vs DSMC; the run ends "
                                f"{abs(K_run - hcs['kurtosis']):.1e} from the Newton state",
                                tolerance_parts={"sigmas": k, "uncertainty": dX,
                                                 "kinetic_error": hcs["kurtosis_error"]}))
            conv = hcs["convergence"]
            K = np.array([x["kurtosis"] for x in conv])
            dKs = np.diff(K)
            monotone = bool(np.all(dKs > 0) or np.all(dKs < 0))
            order = float(np.log2(abs(dKs[0] / dKs[1]))) if dKs[1] != 0 else float("inf")
            rows.append(row(g, f"hard rods r={r}: HCS kurtosis converges in dc",
                            "observed order (0 if not monotone) from dc = " + ", ".join(
                                f"{x['dc']:.3g}" for x in conv),
                            c["min_order"], "second-order scheme", order if monotone else 0.0,
                            None, 0.0, "above",
                            f"kurtosis {', '.join(f'{x:.6f}' for x in K)} "
                            f"({'monotone' if monotone else 'NOT monotone'})",
                            inputs={"kurtosis": K.tolist(), "monotone": monotone}))
            table.append((r, hcs, 2 * s2["kurtosis"] - s1["kurtosis"],
                          math.hypot(2 * s2["kurtosis_err"], s1["kurtosis_err"])))
        figs = []
        if table:
            fig, ax = plt.subplots(figsize=(5.5, 4))
            rr = [t[0] for t in table]
            ax.errorbar(rr, [t[1]["kurtosis"] for t in table],
                        yerr=[t[1]["kurtosis_error"] for t in table], fmt="o-",
                        label="kinetic cooling state")
            ax.errorbar(rr, [t[2] for t in table], yerr=[t[3] for t in table], fmt="s",
                        mfc="none", label="DSMC (dt -> 0)")
            ax.axhline(3.0, ls=":", color="gray")
            ax.set_xlabel("r")
            ax.set_ylabel("kurtosis of the HCS")
            ax.set_title("hard rods, homogeneous cooling state")
            ax.legend(frameon=False)
            figs.append(_save(fig, figdir, "hcs_kurtosis.png"))
        return rows, figs
