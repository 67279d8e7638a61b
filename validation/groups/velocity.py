"""Report group ``velocity_dimensions``: the isotropic kinetic states in d = 2, 3 against
exact results, homogeneous DSMC with the same rules, Sonine theory and the paper's 2D DSMC
(case file ``validation/cases/velocity.toml``)."""

from __future__ import annotations

import math

import numpy as np

from .base import Group, _save, plt, row, seeded


def sonine_a2(r: float, dim: int) -> float:
    """van Noije and Ernst's first Sonine approximation of the hard spheres' cooling state."""
    return 16 * (1 - r) * (1 - 2 * r * r) / (9 + 24 * dim - r * (41 - 8 * dim) +
                                            30 * r * r * (1 - r))


class VelocityDimensions(Group):
    name = "velocity_dimensions"
    title = "Homogeneous states in d = 2 and 3 velocity dimensions against DSMC"

    # ------------------------------------------------------------------ the runs
    def exact_specs(self):
        c = self.case["exact"]
        out = []
        for dim, rule in c["cases"]:
            out.append(("driven", dim, rule, {"kind": "iso_kinetic", "dim": dim, "rule": rule,
                                              "r": 1.0, "tau": c["tau"], "T_F": c["T_F"]}))
            out.append(("cooling", dim, rule, {"kind": "iso_kinetic", "dim": dim,
                                               "rule": rule, "r": 1.0, "tau": "inf"}))
        return out

    def pairs(self):
        """(label, kinetic spec, DSMC at dt, DSMC at dt / 2, the quantities) per case."""
        out = []
        for section, taus, keys in (("driven", None, ("temperature", "a2")),
                                    ("cooling", ["inf"], ("a2", "cooling_rate"))):
            c = self.case[section]
            q = self.size(c)
            for dim, rule in c["cases"]:
                for r in q["r"]:
                    for tau in (taus or q["tau"]):
                        kin = {"kind": "iso_kinetic", "dim": dim, "rule": rule, "r": r,
                               "tau": tau, **({"nv": q["nv"]} if "nv" in q else {})}
                        base = {"kind": "iso_dsmc", "dim": dim, "rule": rule, "r": r,
                                "tau": tau, "n": q["n"], "t_end": q["t_end"],
                                "t_equil": q["t_equil"], "histogram_bins": 40}
                        cost = q["n"] * q["t_end"] / q["dt"] / 2e7
                        d1 = seeded(dict(base, dt=q["dt"], cost=cost))
                        d2 = seeded(dict(base, dt=q["dt"] / 2, cost=2 * cost))
                        tau_text = "cooling" if tau == "inf" else f"tau={tau:g}"
                        out.append((f"d={dim} {rule} r={r} {tau_text}", section, kin, d1, d2,
                                    keys))
        return out

    def tail_specs(self):
        c = self.case["tails"]
        return [(label, {"kind": "iso_kinetic", "dim": 3, "rule": "hard-spheres", "r": c["r"],
                         "tau": tau, "tail_range": c["range"]}, expected)
                for label, tau, expected in (("cooling state", "inf", 1.0),
                                             (f"driven, tau={c['tau_weak']:g}",
                                              c["tau_weak"], 1.5))]

    def spatial_specs(self):
        c = self.case["spatial_2d"]
        q = self.size(c)
        dsmc = seeded({"kind": "dsmc", "mode": "2d", "n": q["n"], "length": q["length"],
                       "r": c["r"], "tau": c["tau"], "dt": q["dt"], "t_end": q["t_end"],
                       "t_equil": q["t_equil"], "cost": q["n"] * q["t_end"] / q["dt"] / 2e7})
        kin = {"kind": "iso_kinetic", "dim": 2, "rule": "random-direction", "r": c["r"],
               "tau": c["tau"], "density": q["n"] / q["length"] ** 2}
        return kin, dsmc

    def bench_spec(self):
        c = self.case["benchmark"]
        return {"kind": "iso_benchmark", "dim": 3, "rule": "hard-spheres", "r": 0.9,
                "tau": "inf", "repeats": c["repeats"], "exclusive": True}

    def run_specs(self):
        c = self.case["time_stepping"]
        drv = {"kind": "iso_run", **c["driven"]}
        cool = {"kind": "iso_run", "tau": "inf", "shape": "uniform", **c["cooling"]}
        return drv, cool

    def specs(self):
        out = [s for *_, s in self.exact_specs()] + list(self.run_specs())
        for _label, _section, kin, d1, d2, _keys in self.pairs():
            out += [kin, d1, d2]
        out += [s for _, s, _ in self.tail_specs()]
        out += list(self.spatial_specs())
        return out + [self.bench_spec()]

    # ------------------------------------------------------------------ the rows
    def rows(self, res, figdir):
        rows = self._exact_rows(res)
        pair_rows, by_case = self._pair_rows(res)
        rows += pair_rows
        rows += self._sonine_rows(by_case)
        rows += self._tail_rows(res)
        rows += self._spatial_rows(res)
        rows += self._benchmark_rows(res, by_case)
        rows += self._run_rows(res)
        return rows, self._figures(res, figdir)

    def _run_rows(self, res):
        c = self.case["time_stepping"]
        drv_s, cool_s = self.run_specs()
        drv, cool = self.get(res, drv_s), self.get(res, cool_s)
        rows = []
        name = "kinetic run d=2 hard-spheres driven"
        if drv is None:
            rows.append(self.failed_row(name, "a2", drv_s, res))
        else:
            tol = c["driven_tolerance"]
            rows.append(row(self.name, f"{name}: T", "T / T of the direct solve at t_end", 1.0,
                            "the direct steady state (the step's fixed point)",
                            drv["temperature"] / drv["direct_temperature"], None, tol, "within",
                            f"{drv['steps']} steps to t = {drv_s['t_end']:g} from T = "
                            f"{drv_s['temperature']:g}"))
            rows.append(row(self.name, f"{name}: a2", "a2 at t_end", drv["direct_a2"],
                            "the direct steady state (the step's fixed point)", drv["a2"], None,
                            tol, "within", "kinetic run against kinetic steady, the same grid"))
        name = "kinetic run d=3 hard-spheres cooling"
        if cool is None:
            return rows + [self.failed_row(name, "a2", cool_s, res)]
        tol = c["cooling_tolerance"]
        rows.append(row(self.name, f"{name}: a2", "a2 of the scaled state at t_end",
                        cool["direct_a2"], "the direct cooling state", cool["a2"], None, tol,
                        "within", f"from the uniform ball, {cool['steps']} steps; the far "
                        f"tail's negative mass at most {cool['negative_mass']:.1e}"))
        rows.append(row(self.name, f"{name}: zeta", "zeta* at t_end / zeta* direct", 1.0,
                        "the direct cooling state", cool["cooling_rate"] /
                        cool["direct_cooling_rate"], None, tol, "within",
                        "kinetic run against kinetic steady, the same grid"))
        haff = 0.5 * cool["direct_cooling_rate"]
        rows.append(row(self.name, f"{name}: Haff's law", "d(1/sqrt(T))/dt over the last "
                        "records / (zeta* Lambda n / 2)", 1.0, "Haff's law with the direct "
                        "zeta*", cool["haff_slope"] / haff, None, c["haff_tolerance"], "within",
                        "the run's T(t) in real time (Lambda = n = 1)"))
        return rows

    def _exact_rows(self, res):
        c = self.case["exact"]
        rows = []
        for kind, dim, rule, spec in self.exact_specs():
            k = self.get(res, spec)
            name = f"r=1 d={dim} {rule} {kind}"
            if k is None:
                rows.append(self.failed_row(name, "a2", spec, res))
                continue
            if kind == "driven":
                rows.append(row(self.name, f"{name}: T", "T / T_F at r = 1", 1.0,
                                "the bath's Maxwellian (exact)", k["temperature"] / c["T_F"],
                                None, c["roundoff"], "within", "kinetic isotropic state"))
            else:
                rows.append(row(self.name, f"{name}: zeta", "cooling rate at r = 1", 0.0,
                                "no dissipation (exact)", k["cooling_rate"], None,
                                c["roundoff"], "within", "kinetic isotropic state"))
            err = k["errors"].get("a2")
            rows.append(row(self.name, f"{name}: a2", "a2 at r = 1", 0.0,
                            "a Gaussian (exact)", k["a2"], err, err, "within",
                            "kinetic isotropic state, within its grid error",
                            tolerance_parts={"kinetic_grid_error": err}))
        return rows

    def _pair_rows(self, res):
        rows, by_case = [], {}
        for label, section, kin_s, d1_s, d2_s, keys in self.pairs():
            kin, a, b = (self.get(res, s) for s in (kin_s, d1_s, d2_s))
            if kin is None or a is None or b is None:
                bad = next(s for s in (kin_s, d1_s, d2_s) if self.get(res, s) is None)
                rows.append(self.failed_row(label, keys[0], bad, res))
                continue
            k = self.case[section]["sigmas"]
            by_case[label] = (section, kin_s, kin, a, b)
            for q in keys:
                extrap = 2 * b[q] - a[q]
                err = math.sqrt(4 * b[f"{q}_error"] ** 2 + a[f"{q}_error"] ** 2)
                grid = kin["errors"].get(q, float("nan"))
                rows.append(row(self.name, f"{q} {label}", f"{q} (DSMC extrapolated to "
                                "dt = 0)", kin[q], "kinetic isotropic state", extrap, err,
                                k * err + grid, "within", "kinetic vs DSMC, same rule",
                                tolerance_parts={"sigmas": k, "uncertainty": err,
                                                 "kinetic_grid_error": grid},
                                inputs={"dsmc_dt": a[q], "dsmc_dt_half": b[q],
                                        "dt": d1_s["dt"],
                                        "step_bias": 2 * (b[q] - a[q])}))
            if section == "cooling" and kin_s["dim"] == 3:
                err = kin["errors"].get("a2")
                bound = self.case["cooling"]["a2_error"]
                rows.append(row(self.name, f"a2 grid error {label}", "reported grid error of "
                                "a2 (default grid)", 0.0, "the issue's bound", err, None,
                                bound, "within", "kinetic isotropic state"))
        return rows, by_case

    def _sonine_rows(self, by_case):
        rows = []
        for label, (section, kin_s, kin, a, b) in by_case.items():
            if section != "cooling" or kin_s["rule"] != "hard-spheres":
                continue
            ne = sonine_a2(kin_s["r"], kin_s["dim"])
            dsmc = 2 * b["a2"] - a["a2"]
            rows.append(row(self.name, f"Sonine a2 {label}", "a2: first Sonine approximation",
                            ne, "van Noije and Ernst 1998", kin["a2"], kin["errors"].get("a2"),
                            None, "info", f"kinetic - Sonine = {kin['a2'] - ne:+.4f}, DSMC - "
                            f"Sonine = {dsmc - ne:+.4f}"))
        return rows

    def _tail_rows(self, res):
        rows = []
        for label, spec, expected in self.tail_specs():
            k = self.get(res, spec)
            if k is None:
                rows.append(self.failed_row(f"tail exponent {label}", "b", spec, res))
                continue
            lo, hi = spec["tail_range"]
            rows.append(row(self.name, f"tail exponent, hard spheres d=3 r={spec['r']} {label}",
                            f"b of f ~ exp(-A c^b) on c in [{lo:g}, {hi:g}]", expected,
                            "Esipov-Poeschel / van Noije-Ernst (asymptotic)",
                            k.get("tail_exponent"), None, None, "info",
                            "kinetic isotropic state: the local slope of ln(-ln f)"))
        return rows

    def _spatial_rows(self, res):
        kin_s, dsmc_s = self.spatial_specs()
        kin, d = self.get(res, kin_s), self.get(res, dsmc_s)
        if kin is None or d is None:
            bad = kin_s if kin is None else dsmc_s
            return [self.failed_row("paper's 2D DSMC, well mixed", "T", bad, res)]
        a2 = d["K"] / 3 - 1
        return [row(self.name, "paper's 2D DSMC well mixed: T", "T", kin["temperature"],
                    "kinetic d=2 random-direction", d["T"], d["T_err"], None, "info",
                    f"L = {dsmc_s['length']:g}, N = {dsmc_s['n']}, dt = {dsmc_s['dt']:g} (not "
                    "extrapolated)"),
                row(self.name, "paper's 2D DSMC well mixed: a2", "a2 = K_x / 3 - 1", kin["a2"],
                    "kinetic d=2 random-direction", a2, d["K_err"] / 3, None, "info",
                    "the component kurtosis of the spatial DSMC")]

    def _benchmark_rows(self, res, by_case):
        spec = self.bench_spec()
        b = self.get(res, spec)
        if b is None:
            return [self.failed_row("kinetic steady --dim 3 wall time", "s", spec, res)]
        c = self.case["benchmark"]
        target = c["target_s"]
        walls = b["walls"]
        within = (max(walls) - min(walls)) / (2.0 * b["median"]) if len(walls) > 1 else 0.0
        sigma = max(within, c["run_to_run"])
        margin = c["sigmas"] * sigma * target
        rows = [row(self.name, "kinetic steady --dim 3 wall time", "median wall time of the "
                    "cooling state with its error estimate (s)", target, "the issue's target",
                    b["median"], sigma * b["median"], -margin, "below",
                    f"{len(walls)} repeats: " + ", ".join(f"{w:.2f}" for w in walls) +
                    f"; spread within the run {100 * within:.1f} %, run to run "
                    f"{100 * c['run_to_run']:.0f} %; margin {c['sigmas']:g} sigma = "
                    f"{margin:.3g} s",
                    tolerance_parts={"spread_sigmas": c["sigmas"], "relative_spread": sigma,
                                     "within_run_spread": within,
                                     "run_to_run_spread": c["run_to_run"]})]
        case = next((v for k, v in by_case.items() if k.startswith("d=3 hard-spheres r=0.9 "
                                                                    "cooling")), None)
        if case and b.get("a2_error"):
            _section, _s, _kin, a, _b = case
            need = a["wall_s"] * (a["a2_error"] / b["a2_error"]) ** 2
            rows.append(row(self.name, "DSMC time for the kinetic a2 error, over kinetic",
                            "time ratio at equal error of a2", None, "", need / b["median"],
                            None, None, "info", f"DSMC {a['wall_s']:.1f} s gave a2 +- "
                            f"{a['a2_error']:.1e}; at the kinetic {b['a2_error']:.1e} it would "
                            f"take {need:.0f} s"))
        return rows

    def _figures(self, res, figdir):
        cases = [p for p in self.pairs() if p[2]["dim"] == 3][:2]
        fig, axes = plt.subplots(1, max(len(cases), 1), figsize=(5 * max(len(cases), 1), 4),
                                 squeeze=False)
        drew = False
        for ax, (label, _section, kin_s, _d1, d2_s, _keys) in zip(axes[0], cases,
                                                                   strict=False):
            kin, d = self.get(res, kin_s), self.get(res, d2_s)
            if kin is None or d is None or "speed_histogram" not in d:
                continue
            c, f = np.array(kin["c"]), np.array(kin["f"])
            ax.semilogy(c, np.where(f > 0, f, np.nan), "-", label="kinetic")
            h = d["speed_histogram"]
            hf, he = np.array(h["f"]), np.array(h["error"])
            ok = hf > 0
            ax.errorbar(np.array(h["c"])[ok], hf[ok], yerr=he[ok], fmt="o", ms=3,
                        label=f"DSMC (N = {d2_s['n']}, dt = {d2_s['dt']:g})")
            ax.semilogy(c, np.exp(-c ** 2 / 2) / (2 * math.pi) ** 1.5, ":", lw=0.8,
                        label="Gaussian")
            ax.set_ylim(f.max() * 1e-8, f.max() * 3)
            ax.set_xlim(0, 8)
            ax.set_xlabel("c = |v| / sqrt(T)")
            ax.set_ylabel("f(c)")
            ax.set_title(label, fontsize=9)
            ax.legend(frameon=False, fontsize=7)
            drew = True
        if not drew:
            plt.close(fig)
            return []
        return [_save(fig, figdir, "velocity_dimensions_f.png")]
