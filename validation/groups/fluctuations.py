"""Report group ``fluctuations``: fluctuating kinetic theory (the LNA and the mean shift)
against DSMC and MD."""

from __future__ import annotations

import math

import numpy as np

from .base import Group, _save, plt, row, seeded


# ------------------------------------------------------------------- fluctuations
def first_decay(times: np.ndarray, ratio: np.ndarray, err: np.ndarray
                ) -> tuple[float, float] | None:
    """The first time at which F/S falls to 1/e, linear in ln F between the bracketing lags,
    and its error: the error of F there over the slope |dF/dt| of the segment (None if F has
    not fallen to 1/e by the last lag)."""
    e = math.exp(-1)
    below = np.nonzero(ratio < e)[0]
    if below.size == 0 or below[0] == 0:
        return None
    i = int(below[0])
    f0, f1 = ratio[i - 1], ratio[i]
    t0, t1 = times[i - 1], times[i]
    if f1 > 0:
        x = (math.log(f0) - math.log(e)) / (math.log(f0) - math.log(f1))
    else:
        x = (f0 - e) / (f0 - f1)
    td = t0 + x * (t1 - t0)
    slope = abs(f1 - f0) / (t1 - t0)
    return float(td), float(((1 - x) * err[i - 1] + x * err[i]) / slope)


class Fluctuations(Group):
    name = "fluctuations"
    title = ("Fluctuating kinetic theory: S(k) and F(k, t) of DSMC and MD, the mean shift and "
             "the Boltzmann-Grad limit")

    def _run(self, model, r, tau, n, L, Lambda, l, modes, lags, snapshot, q, replica=0,
             dt=None):
        spec = {"kind": "fluct_run", "model": model, "n": int(round(n * L)), "length": L,
                "r": r, "tau": tau, "Lambda": Lambda, "l": l, "modes": modes, "lags": lags,
                "snapshot": snapshot, "t_end": q["t_end"], "t_equil": q["t_equil"],
                "replica": replica, "cost": n * L * q["t_end"] / 0.05 / 3e8}
        if dt is not None:
            spec["dt"] = dt
            spec["cost"] *= 0.05 / dt
        return seeded(spec)

    def _theory(self, r, tau, n, L, Lambda, l, modes):
        c = self.case["dsmc"]
        times = [lag * c["snapshot"] for lag in c["lags"]]
        return {"kind": "fluct_theory", "r": r, "tau": tau, "density": n, "Lambda": Lambda,
                "l": l, "length": L, "modes": sorted(set(modes) | set(c["curve_modes"])),
                "F_modes": sorted(modes),
                "times": times, "cost": 10.0}

    def _shift(self, r, tau, l, L):
        q = {**self.case["shift"], **self.size(self.case["shift"])}
        return {"kind": "fluct_shift", "r": r, "tau": tau, "l": l, "length": L,
                "per_decade": q["per_decade"], "explicit_modes": q["explicit_modes"],
                "cost": 30.0}

    def _dsmc_cases(self):
        c = self.case["dsmc"]
        q = self.size(c)
        n, L = c["density"], c["length"]
        Lam = c["Lambda_n"] / n
        l0 = 2.0 / n                                  # DSMC's default window
        w = self.case["window"]
        cases = [(case["r"], case["tau"], l0) for case in q.get("cases", c["cases"])]
        cases += [(w["r"], w["tau"], l) for l in self.size(w).get("l", w["l"])]
        return [(f"r={r} tau={tau:g} l={l:g}",
                 [self._run("dsmc", r, tau, n, L, Lam, l, c["modes"], c["lags"], c["snapshot"],
                            q, s) for s in range(q["seeds"])],
                 self._theory(r, tau, n, L, Lam, l, c["modes"])) for r, tau, l in cases]

    def _md_cases(self):
        c, m = self.case["dsmc"], self.case["md"]
        q = self.size(m)
        out = []
        for tau in q.get("tau", m["tau"]):
            md = self._run("ring", m["r"], tau, 1.0, 200.0, 1.0, 0.0, m["modes"], c["lags"],
                           c["snapshot"], q)
            ds = [self._run("dsmc", m["r"], tau, 1.0, 200.0, 1.0, m["dsmc_window"], m["modes"],
                            c["lags"], c["snapshot"], q, s) for s in range(q["seeds"])]
            out.append((tau, md, ds,
                        self._theory(m["r"], tau, 1.0, 200.0, 1.0, 0.0, m["modes"]),
                        self._theory(m["r"], tau, 1.0, 200.0, 1.0, m["dsmc_window"], m["modes"]),
                        self._shift(m["r"], tau, 0.0, 200.0),
                        self._shift(m["r"], tau, m["dsmc_window"], 200.0)))
        return out

    def _grad(self):
        gr = self.case["grad"]
        q = self.size(gr)
        c = self.case["dsmc"]
        dens = q.get("density", gr["density"])
        runs = [(n, self._run("dsmc", gr["r"], gr["tau"], n, 200.0, 1.0 / n, gr["l"], [1], [0],
                              c["snapshot"], q)) for n in dens]
        half_dt = self._run("dsmc", gr["r"], gr["tau"], dens[-1], 200.0, 1.0 / dens[-1], gr["l"],
                            [1], [0], c["snapshot"], q, dt=0.025)
        kin = {"kind": "kinetic_steady", "r": gr["r"], "tau": gr["tau"], "kernel": "hard-rods"}
        return runs, half_dt, kin, self._shift(gr["r"], gr["tau"], gr["l"], 200.0)

    def specs(self):
        out = []
        for _name, runs, th in self._dsmc_cases():
            out += [*runs, th]
        for _tau, md, ds, *theory in self._md_cases():
            out += [md, *ds, *theory]
        runs, half_dt, kin, shift = self._grad()
        out += [r_ for _n, r_ in runs] + [half_dt, kin, shift]
        return out

    @staticmethod
    def _pooled(outs):
        """S, its error, F/S and its error pooled over independent runs."""
        m = len(outs)
        S = np.mean([o["S"] for o in outs], axis=0)
        dS = np.sqrt((np.array([o["S_err"] for o in outs]) ** 2).sum(axis=0)) / m
        F = np.mean([o["F"] for o in outs], axis=0)
        dF = np.sqrt((np.array([o["F_err"] for o in outs]) ** 2).sum(axis=0)) / m
        ratio = F / F[:, :1]
        ratio_err = np.hypot(dF, np.abs(ratio) * dF[:, :1]) / np.abs(F[:, :1])
        return S, dS, ratio, ratio_err

    @staticmethod
    def _at(th, modes):
        """The theory's entries at the given modes (it holds the curve's modes too)."""
        idx = [th["modes"].index(m) for m in modes]
        return {key: [th[key][i] for i in idx]
                for key in ("S", "S_grid", "F", "decay_time", "decay_time_grid")}

    def _dsmc_rows(self, res, g, rows, figs, figdir):
        c = self.case["dsmc"]
        k_sig, eps = c["sigmas"], c["expansion"]
        times = np.array([lag * c["snapshot"] for lag in c["lags"]])
        cases = self._dsmc_cases()
        fig, axes = plt.subplots(2, len(cases), figsize=(3.6 * len(cases), 6.4), squeeze=False)
        for col, (name, runs, th_spec) in enumerate(cases):
            outs = [self.get(res, r_) for r_ in runs]
            th_all = self.get(res, th_spec)
            bad = self.missing(res, [th_spec, *runs])
            if bad is not None:
                rows.append(self.failed_row(f"DSMC S(k) {name}", "", bad, res))
                continue
            th = self._at(th_all, c["modes"])
            S, dS, ratio, ratio_err = self._pooled(outs)
            for j, m in enumerate(c["modes"]):
                tol = k_sig * dS[j] + eps * th["S"][j] + th["S_grid"][j]
                rows.append(row(g, f"DSMC S(k) {name} mode {m}", "S(k) = <|n_k|^2>/N",
                                th["S"][j], "linear noise approximation (same window)", S[j],
                                dS[j], tol, "within",
                                f"{len(outs)} DSMC run(s) of N = {runs[0]['n']}; fluctuating "
                                f"hydrodynamics S(0) = {th_all['S0']:.3g}",
                                tolerance_parts={"sigmas": k_sig, "uncertainty": dS[j],
                                                 "expansion": eps * th["S"][j],
                                                 "theory_grid": th["S_grid"][j]}))
                rows.append(self._decay_row(g, name, m, times, ratio[j], ratio_err[j],
                                            np.asarray(th["F"][j]), th["decay_time"][j],
                                            th["decay_time_grid"][j], k_sig, eps))
            ks = 2 * np.pi * np.array(c["modes"]) / c["length"]
            kc = 2 * np.pi * np.array(th_all["modes"]) / c["length"]
            ax = axes[0][col]
            ax.errorbar(ks, S, yerr=k_sig * dS, fmt="o", ms=3, label="DSMC")
            ax.plot(kc, th_all["S"], "-", label="LNA")
            ax.set_xscale("log")
            ax.set_xlabel("k")
            ax.set_title(name, fontsize=8)
            ax.legend(frameon=False, fontsize=7)
            ax = axes[1][col]
            for j, m in enumerate(c["modes"]):
                line = ax.plot(times, th["F"][j], "-", lw=1)[0]
                ax.errorbar(times, ratio[j], yerr=k_sig * ratio_err[j], fmt="o", ms=2,
                            color=line.get_color(), label=f"m = {m}")
            ax.set_xscale("symlog", linthresh=2.0)
            ax.axhline(math.exp(-1), color="k", lw=0.5, ls=":")
            ax.set_xlabel("t")
            ax.legend(frameon=False, fontsize=6)
        axes[0][0].set_ylabel("S(k)")
        axes[1][0].set_ylabel("F(k, t) / S(k)")
        fig.tight_layout()
        figs.append(_save(fig, figdir, "structure_factor.png"))

    @staticmethod
    def _decay_row(g, name, m, times, ratio, ratio_err, F_theory, td, td_grid, k_sig, eps):
        """The decay-time row: the first time the measured F/S falls to 1/e against the theory's.
        Where the measured F/S has not crossed 1/e by the last lag (a short run's noise), the
        row judges the same claim at the predicted time instead: F(k, t_d)/S(k) = 1/e, with the
        theory's error on t_d carried by the slope of its F/S there (stated in the row)."""
        found = first_decay(times, ratio, ratio_err)
        title = f"DSMC decay time {name} mode {m}"
        if found is not None:
            meas, err = found
            tol = k_sig * err + eps * td + td_grid
            return row(g, title, "first time F(k, t)/S(k) = 1/e", td,
                       "linear noise approximation", meas, err, tol, "within",
                       f"F/S at the last lag t = {times[-1]:g}: {ratio[-1]:.3f}",
                       tolerance_parts={"sigmas": k_sig, "uncertainty": err,
                                        "expansion": eps * td, "theory_grid": td_grid})
        if td > times[-1]:
            return row(g, title, "first time F(k, t)/S(k) = 1/e", td,
                       "linear noise approximation", None, None, None, "within",
                       f"the predicted decay time is beyond the last lag, t = {times[-1]:g}")
        meas = float(np.interp(td, times, ratio))
        err = float(np.interp(td, times, ratio_err))
        i = int(np.clip(np.searchsorted(times, td), 1, len(times) - 1))
        slope = abs(F_theory[i] - F_theory[i - 1]) / (times[i] - times[i - 1])
        t_err = eps * td + td_grid
        tol = k_sig * err + slope * t_err
        return row(g, title, "F(k, t_d)/S(k) at the predicted decay time t_d", math.exp(-1),
                   f"linear noise approximation (t_d = {td:.4g})", meas, err, tol, "within",
                   f"F/S has not fallen to 1/e by the last lag t = {times[-1]:g} "
                   f"({ratio[-1]:.3f}); judged at t_d instead",
                   tolerance_parts={"sigmas": k_sig, "uncertainty": err,
                                    "theory_decay_time": slope * t_err},
                   inputs={"decay_time": td, "decay_time_error": t_err,
                           "theory_slope": slope})

    def _md_rows(self, res, g, rows):
        m = self.case["md"]
        for tau, md_spec, ds_specs, th0_s, thl_s, sh0_s, shl_s in self._md_cases():
            md = self.get(res, md_spec)
            ds = [self.get(res, s_) for s_ in ds_specs]
            th0, thl = self.get(res, th0_s), self.get(res, thl_s)
            sh0, shl = self.get(res, sh0_s), self.get(res, shl_s)
            bad = self.missing(res, [md_spec, *ds_specs, th0_s, thl_s, sh0_s, shl_s])
            if bad is not None:
                rows.append(self.failed_row(f"MD tau={tau:g}", "", bad, res))
                continue
            t0, tl = self._at(th0, m["modes"]), self._at(thl, m["modes"])
            S_ds, dS_ds, _, _ = self._pooled(ds)
            ctx = "paper's ring, N = 200, L = 200 (one particle per mean free path)"
            for j, mode in enumerate(m["modes"]):
                rows.append(row(g, f"MD S(k) tau={tau:g} mode {mode}", "S_MD(k) / S_LNA(k)", 1.0,
                                "linear noise approximation, local collisions (l = 0)",
                                md["S"][j] / t0["S"][j], md["S_err"][j] / t0["S"][j], None,
                                "info", f"{ctx}: S_MD = {md['S'][j]:.3g} ± {md['S_err'][j]:.2g}, "
                                f"S_LNA = {t0['S'][j]:.3g}; the DSMC of the ring "
                                f"{S_ds[j]:.3g} ± {dS_ds[j]:.2g} (LNA with its window "
                                f"{tl['S'][j]:.3g})"))
            T_kin = th0["T"]
            for who, out, sh, l in (("MD", md, sh0, 0.0), ("ring DSMC", None, shl,
                                                             m["dsmc_window"])):
                if out is None:
                    T = float(np.mean([o["T"] for o in ds]))
                    dT = float(np.sqrt(sum(o["T_err"] ** 2 for o in ds)) / len(ds))
                    K = float(np.mean([o["K"] for o in ds]))
                    dK = float(np.sqrt(sum(o["K_err"] ** 2 for o in ds)) / len(ds))
                else:
                    T, dT, K, dK = out["T"], out["T_err"], out["K"], out["K_err"]
                rows.append(row(g, f"{who} T departure tau={tau:g}", "T / T_kin - 1",
                                sh["dT_rel"], f"mean shift of the LNA (l = {l:g}, ring L = 200)",
                                T / T_kin - 1, dT / T_kin, None, "info",
                                f"{ctx}; the theory's first order, error "
                                f"{sh['dT_rel_err']:.2g}"))
                rows.append(row(g, f"{who} kurtosis departure tau={tau:g}", "K - K_kin",
                                sh["dK"], f"mean shift of the LNA (l = {l:g}, ring L = 200)",
                                K - th0["K"], dK, None, "info",
                                f"{ctx}; the theory's first order, error {sh['dK_err']:.2g}"))

    def _grad_rows(self, res, g, rows, figs, figdir):
        gr = self.case["grad"]
        k_sig = self.case["dsmc"]["sigmas"]
        runs, half_dt, kin_spec, shift_spec = self._grad()
        kin, sh, hd = self.get(res, kin_spec), self.get(res, shift_spec), self.get(res, half_dt)
        outs = [self.get(res, r_) for _n, r_ in runs]
        bad = self.missing(res, [kin_spec, shift_spec, half_dt, *(r_ for _n, r_ in runs)])
        if bad is not None:
            rows.append(self.failed_row("Boltzmann-Grad", "", bad, res))
            return
        dens = np.array([n for n, _ in runs])
        T_kin, K_kin = kin["T"], kin["K"]
        last = outs[-1]
        # DSMC's dt bias at the largest n: 2 |X(dt) - X(dt/2)| (first order in dt)
        bias_T = 2 * abs(last["T"] - hd["T"]) / T_kin
        bias_T_err = 2 * math.hypot(last["T_err"], hd["T_err"]) / T_kin
        bias_K = 2 * abs(last["K"] - hd["K"])
        bias_K_err = 2 * math.hypot(last["K_err"], hd["K_err"])
        fits = {}
        for q, pred, perr, bias, bias_err, meas, err in (
                ("T", sh["dT_rel"], sh["dT_rel_err"], bias_T, bias_T_err,
                 np.array([o["T"] / T_kin - 1 for o in outs]),
                 np.array([o["T_err"] / T_kin for o in outs])),
                ("K", sh["dK"], sh["dK_err"], bias_K, bias_K_err,
                 np.array([o["K"] - K_kin for o in outs]), np.array([o["K_err"] for o in outs]))):
            label = "T_DSMC / T_kin - 1" if q == "T" else "K_DSMC - K_kin"
            for n, x, e in zip(dens, meas, err, strict=True):
                sig = math.hypot(e, bias_err)
                nxt = abs(pred / n) / n
                tol = k_sig * sig + perr / n + bias + nxt
                rows.append(row(g, f"Boltzmann-Grad {q} n={n:g}", label, pred / n,
                                "mean shift of the LNA, c / n", float(x), sig, tol, "within",
                                f"DSMC on L = 200, {n:g} particles per unit length, Lambda n "
                                f"= 1, l = {gr['l']:g}; c = {pred:.4g}",
                                tolerance_parts={"sigmas": k_sig, "uncertainty": sig,
                                                 "theory": perr / n, "dt_bias": bias,
                                                 "next_order": nxt}))
            # c from a weighted fit of c/n + b/n^2
            A = np.stack([1 / dens, 1 / dens ** 2], axis=1) / err[:, None]
            coef, *_ = np.linalg.lstsq(A, meas / err, rcond=None)
            cov = np.linalg.inv(A.T @ A)
            response = np.linalg.lstsq(A, 1 / err, rcond=None)[0][0]   # to a constant bias
            c_fit, c_err = float(coef[0]), float(math.sqrt(cov[0, 0]))
            tol = k_sig * c_err + perr + abs(response) * bias
            fits[q] = (coef, meas, err)
            rows.append(row(g, f"Boltzmann-Grad {q} coefficient",
                            f"c in ({label}) = c / n + b / n^2", pred,
                            "mean shift of the LNA (first order)", c_fit, c_err, tol, "within",
                            f"weighted fit over n = {dens.tolist()}; b = {coef[1]:.3g}",
                            tolerance_parts={"sigmas": k_sig, "uncertainty": c_err,
                                             "theory": perr,
                                             "dt_bias": abs(response) * bias}))
        fig, axes = plt.subplots(1, 2, figsize=(8.5, 3.5))
        for ax, (q, (coef, meas, err)), pred in zip(axes, fits.items(),
                                                     (sh["dT_rel"], sh["dK"]), strict=True):
            ax.errorbar(dens, meas * dens, yerr=k_sig * err * dens, fmt="o", label="DSMC x n")
            nn = np.geomspace(dens.min(), dens.max(), 50)
            ax.plot(nn, coef[0] + coef[1] / nn, "-", lw=0.8, label="fit c + b / n")
            ax.axhline(pred, color="k", ls="--", lw=0.8, label="LNA mean shift c")
            ax.set_xscale("log")
            ax.set_xlabel("particles per unit length n (Lambda n = 1)")
            ax.set_ylabel("n (T/T_kin - 1)" if q == "T" else "n (K - K_kin)")
            ax.legend(frameon=False, fontsize=7)
        fig.tight_layout()
        figs.append(_save(fig, figdir, "boltzmann_grad.png"))

    def rows(self, res, figdir):
        rows, figs = [], []
        self._dsmc_rows(res, self.name, rows, figs, figdir)
        self._md_rows(res, self.name, rows)
        self._grad_rows(res, self.name, rows, figs, figdir)
        return rows, figs
