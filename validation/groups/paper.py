"""Report groups of the paper's claims (ring MD, walls model, 2D DSMC): d2, P(v), the box
statistics, the energy balance and the thermodynamic limit."""

from __future__ import annotations

import math

import numpy as np

from .base import Group, _save, plt, row, seeded


# ------------------------------------------------------------------------ the paper (MD)
class PaperD2(Group):
    name = "paper_d2"
    title = "Correlation dimension d2 of the ring (paper Fig. 2)"

    def _specs(self):
        c = self.case["d2"]
        q = self.size(c)
        return [[seeded({"kind": "ring", "r": r, "tau": c["tau"], "t_end": q["t_end"],
                         "t_equil": q["t_equil"], "replica": s, "extras": True,
                         "bath_step": c["bath_step"], "cost": q["t_end"] / 1e3})
                 for s in range(q["seeds"])] for r in c["r"]]

    def _delta_specs(self):
        """The disputed case, r = c["r"][0], with the collapse regularisation changed."""
        c = self.case["d2"]
        q = self.size(c)
        return [seeded({"kind": "ring", "r": c["r"][0], "tau": c["tau"], "t_end": q["t_end"],
                        "t_equil": q["t_equil"], "delta": d, "extras": True,
                        "bath_step": c["bath_step"], "cost": q["t_end"] / 1e3})
                for d in c["delta_scan"]]

    def specs(self):
        return [s for group in self._specs() for s in group] + self._delta_specs()

    @staticmethod
    def _d2(out, fit) -> tuple[float, float]:
        from particles.observables import correlation_dimension

        R, C = np.array(out["C"]["R"]), np.array(out["C"]["C"])
        spacing = out["C"]["spacing"]
        return correlation_dimension(R, C, (fit[0] * spacing, fit[1] * spacing))

    def rows(self, res, figdir):
        c = self.case["d2"]
        fit = c["fit_range"]
        rows, figs = [], []
        fig, (ax, ax_slope) = plt.subplots(1, 2, figsize=(10, 4))
        for k, (r, ref, group) in enumerate(zip(c["r"], c["reference"], self._specs(),
                                                strict=True)):
            outs = [self.get(res, s) for s in group]
            if any(o is None for o in outs):
                rows.append(self.failed_row(f"d2 r={r}", "d2", group[0], res))
                continue
            d2 = np.array([self._d2(o, fit)[0] for o in outs])
            err = (d2.std(ddof=1) / math.sqrt(len(d2)) if len(d2) > 1
                   else self._d2(outs[0], fit)[1])
            R = np.array(outs[0]["C"]["R"]) / outs[0]["C"]["spacing"]
            CC = np.mean([o["C"]["C"] for o in outs], axis=0)      # pooled over seeds
            ok = CC > 0
            local = np.diff(np.log(CC[ok])) / np.diff(np.log(R[ok]))
            mid = np.sqrt(R[ok][1:] * R[ok][:-1])
            inside = local[(mid >= fit[0]) & (mid <= fit[1])]
            span = float(inside.max() - inside.min()) if inside.size else float("nan")
            parts = {"sigmas": c["sigmas"], "uncertainty": err, "rounding": c["rounding"][k],
                     "fit_range_half_span": 0.5 * span}
            tol = c["sigmas"] * err + c["rounding"][k] + 0.5 * span
            inputs = {"seeds": len(outs), "fit_range_spacings": fit,
                      "local_slope_in_fit_range": [float(inside.min()), float(inside.max())],
                      "local_slope_all": [float(local.min()), float(local.max())]}
            evidence = ""
            if k == 0:
                deltas = [(sp["delta"], self.get(res, sp)) for sp in self._delta_specs()]
                scan = {f"{d:g}": self._d2(o, fit)[0] for d, o in deltas if o is not None}
                inputs["d2_by_delta"] = dict({"0.001": float(d2.mean())}, **scan)
                evidence = "; delta scan " + ", ".join(f"{d}: {v:.3f}" for d, v in
                                                       inputs["d2_by_delta"].items())
            rows.append(row(self.name, f"d2 tau={c['tau']:g} r={r}", f"d2 from C(R), fit on "
                            f"{fit[0]}-{fit[1]} mean spacings", ref, "paper", d2.mean(), err,
                            tol, "within",
                            f"ring MD vs the paper ({len(outs)} seed"
                            f"{'s' if len(outs) > 1 else ''}); local slope "
                            f"{inside.min():.2f}-{inside.max():.2f} inside the fit range, "
                            f"{local.min():.2f}-{local.max():.2f} on {R[ok][0]:.0e}-"
                            f"{R[ok][-1]:.0f} spacings" + evidence,
                            kind="claim", tolerance_parts=parts, inputs=inputs))
            ax.loglog(R, CC, label=f"r = {r}: d2 = {d2.mean():.2f}")
            # local slope d log C / d log R: how d2 depends on the fit range
            ax_slope.semilogx(mid, local, label=f"r = {r}")
            ax_slope.axhline(ref, ls=":", lw=0.8)
        ax.set_xlabel("R (mean spacings)")
        ax.set_ylabel("C(R)")
        ax.legend(frameon=False)
        ax_slope.axvspan(fit[0], fit[1], alpha=0.1, label="fit range")
        ax_slope.set_xlabel("R (mean spacings)")
        ax_slope.set_ylabel("local slope of C(R)")
        ax_slope.set_ylim(0.3, 1.3)
        ax_slope.legend(frameon=False, fontsize=8)
        ax.set_title(f"tau = {c['tau']:g}, N = 200, L = 200")
        fig.tight_layout()
        figs.append(_save(fig, figdir, "d2.png"))
        # density snapshot (paper Fig. 1) from the first r
        out = self.get(res, self._specs()[0][0])
        if out is not None:
            fig, ax = plt.subplots(figsize=(5.5, 3))
            counts, edges = np.histogram(out["snapshot"], bins=100, range=(0, 200))
            ax.step(edges[:-1], counts, where="post")
            ax.axhline(2.0, ls="--", color="k", lw=0.8)
            ax.set_xlabel("x")
            ax.set_ylabel("particles per box")
            ax.set_title(f"snapshot, tau = {c['tau']:g}, r = {c['r'][0]}")
            figs.append(_save(fig, figdir, "snapshot.png"))
        return rows, figs


class VelocityDistribution(Group):
    name = "paper_pv"
    title = "Velocity distribution P(v/sigma) (paper Fig. 3)"

    def _specs(self):
        c = self.case["velocity_distribution"]
        q = self.size(c)
        out = []
        for tau, r in c["cases"]:
            t_end = q["t_end"] if tau > 1 else q["t_end_short_tau"]
            out.append(seeded({"kind": "ring", "r": r, "tau": tau, "t_end": t_end,
                               "t_equil": min(q["t_equil"], 0.2 * t_end), "extras": True,
                               "snapshot": 5.0 if tau > 1 else 0.5, "cost": t_end / 1e3 * (
                                   1 if tau > 1 else 100)}))
        return out

    def specs(self):
        return self._specs()

    def rows(self, res, figdir):
        from particles.observables import toy_model_scaled

        rows, figs = [], []
        fig, ax = plt.subplots(figsize=(5.5, 4))
        u = np.linspace(-6, 6, 241)
        ax.semilogy(u, np.exp(-u * u / 2) / math.sqrt(2 * math.pi), "k-.", label="Gaussian")
        for spec in self._specs():
            out = self.get(res, spec)
            label = f"tau={spec['tau']:g}, r={spec['r']}"
            if out is None:
                rows.append(self.failed_row(f"kurtosis {label}", "kurtosis", spec, res))
                continue
            s = out["summary"]
            K, dK = s["kurtosis"], s["kurtosis_err"]
            k = self.case["velocity_distribution"]["sigmas"]
            parts = {"sigmas": k, "uncertainty": dK}
            how = ("pooled over snapshots about the known mean 0 (the bath): no O(1/N) bias")
            if spec["tau"] < 1:
                rows.append(row(self.name, f"kurtosis {label}", "kurtosis of v (Gaussian)",
                                3.0, "paper: Gaussian", K, dK, k * dK, "within",
                                f"ring MD vs the Gaussian; {how}", kind="claim",
                                tolerance_parts=parts))
            else:
                rows.append(row(self.name, f"kurtosis {label}", "kurtosis of v (> 3: "
                                "non-Gaussian tails)", 3.0, "paper: non-Gaussian", K, dK,
                                k * dK, "above", f"ring MD vs the Gaussian; {how}",
                                kind="claim", tolerance_parts=parts))
                bf = out["box_fit"]
                ax.semilogy(u, toy_model_scaled(u, bf["alpha"], bf["beta"]), "--",
                            label=f"toy model (alpha={bf['alpha']:.2f}, beta={bf['beta']:.2f})")
            h = out["hist_scaled"]
            d = np.array(h["density"])
            e = np.array(h["error"])
            ok = d > 0
            ax.errorbar(np.array(h["centres"])[ok], d[ok], yerr=e[ok], fmt="o", ms=3,
                        label=f"MD {label}")
        ax.set_ylim(1e-5, 1)
        ax.set_xlabel("v / sigma")
        ax.set_ylabel("P(v / sigma)")
        ax.legend(frameon=False, fontsize=7)
        figs.append(_save(fig, figdir, "pv.png"))
        return rows, figs


class Boxes(Group):
    name = "paper_boxes"
    title = "Box statistics at tau = 100, r = 0.7"

    def spec(self):
        c = self.case["boxes"]
        q = self.size(c)
        return seeded({"kind": "ring", "r": c["r"], "tau": c["tau"], "t_end": q["t_end"],
                       "t_equil": q["t_equil"], "extras": True, "bath_step": c["bath_step"],
                       "cost": q["t_end"] / 1e3})

    def specs(self):
        return [self.spec()]

    @staticmethod
    def _fits(out, c) -> list[dict]:
        """The exponents fitted from each lower end m_min of the case (the fit-range
        dependence), N_coll over the m >= m_min as well."""
        from particles.observables import fit_box_exponents

        b = {k: np.array(v, dtype=float) for k, v in out["boxes"].items()}
        fits = []
        for m_min in c["fit_m_min"]:
            f = fit_box_exponents(b, m_min=m_min, min_boxes=c["min_boxes"])
            rho, rate = np.array(out["ncoll"]["rho"]), np.array(out["ncoll"]["rate"])
            m = np.arange(1, rho.size + 1)          # rho = m / (box length), m = 1, 2, ...
            ok = np.isfinite(rate) & (rate > 0) & (m >= m_min)
            if ok.sum() >= 3:
                k, cov = np.polyfit(np.log(rho[ok]), np.log(rate[ok]), 1, cov=True)
                f["ncoll_exponent"], f["ncoll_exponent_err"] = float(k[0]), \
                    float(math.sqrt(cov[0, 0]))
            else:
                f["ncoll_exponent"] = f["ncoll_exponent_err"] = float("nan")
            fits.append(f)
        return fits

    def rows(self, res, figdir):
        c = self.case["boxes"]
        out = self.get(res, self.spec())
        names = [("alpha", "N_box(m) ~ exp(-alpha m)/m"), ("beta", "sigma^2(m) ~ m^-beta"),
                 ("gamma", "v_rel(m) ~ m^-gamma"), ("ncoll_exponent", "N_coll(rho) ~ rho^k")]
        if out is None:
            return [self.failed_row(k, q, self.spec(), res) for k, q in names], []
        rows = []
        fits = self._fits(out, c)
        for key, quantity in names:
            ref = c[key]
            m, e = fits[0][key], fits[0][f"{key}_err"]
            others = [f[key] for f in fits]
            half_span = 0.5 * (max(others) - min(others))
            parts = {"sigmas": c["sigmas"], "uncertainty": e, "rounding": c["rounding"][key],
                     "fit_range_half_span": half_span}
            tol = c["sigmas"] * e + c["rounding"][key] + half_span
            rows.append(row(self.name, key, quantity, ref, "paper", m, e, tol, "within",
                            "ring MD vs the paper; fits from m_min = " + ", ".join(
                                f"{mm}: {v:.3f}" for mm, v in zip(c["fit_m_min"], others,
                                                                   strict=True)),
                            kind="claim", tolerance_parts=parts,
                            inputs={"fit_m_min": c["fit_m_min"], "by_m_min": others}))
        b = out["boxes"]
        fig, axes = plt.subplots(2, 2, figsize=(8, 6))
        m = np.array(b["m"], dtype=float)
        axes[0, 0].semilogy(m[1:], np.array(b["N_box"])[1:] * m[1:], "o")
        axes[0, 0].set_title("m N_box(m)")
        axes[0, 1].loglog(m[1:], np.array(b["sigma2"])[1:], "o")
        axes[0, 1].set_title("sigma^2(m)")
        axes[1, 0].loglog(m[2:], np.array(b["v_rel"])[2:], "o")
        axes[1, 0].set_title("v_rel(m)")
        axes[1, 1].loglog(out["ncoll"]["rho"], out["ncoll"]["rate"], "o")
        axes[1, 1].set_title("N_coll(rho)")
        for ax in axes.flat:
            ax.grid(alpha=0.3)
        fig.tight_layout()
        return rows, [_save(fig, figdir, "boxes.png")]


class EnergyBalance(Group):
    name = "paper_energy_balance"
    title = "Energy balance W = (T_F - 2E)/tau (paper eq. 3)"

    def _specs(self):
        c = self.case["energy_balance"]
        q = self.size(c)
        return [seeded({"kind": "ring", "r": r, "tau": tau, "t_end": q["t_end"],
                        "t_equil": q["t_equil"], "cost": q["t_end"] / 1e3})
                for tau in c["tau"] for r in c["r"]]

    def specs(self):
        return self._specs()

    def rows(self, res, figdir):
        k = self.case["energy_balance"]["sigmas"]
        rows, pts = [], []
        for spec in self._specs():
            out = self.get(res, spec)
            name = f"tau={spec['tau']:g} r={spec['r']}"
            if out is None:
                rows.append(self.failed_row(name, "W/[(T_F-2E)/tau] - 1", spec, res))
                continue
            s = out["summary"]
            res_, err = s["energy_balance_residual"], s["energy_balance_residual_err"]
            rows.append(row(self.name, name, "W / [(T_F - 2E)/tau] - 1", 0.0,
                            "eq. 3 (energy conservation)", res_, err, k * err, "within",
                            "ring MD vs the energy balance: an identity of the dynamics",
                            tolerance_parts={"sigmas": k, "uncertainty": err}))
            pts.append(((1 - 2 * s["energy"]) / spec["tau"], s["dissipation"]))
        figs = []
        if pts:
            fig, ax = plt.subplots(figsize=(4.5, 4))
            p = np.array(pts)
            ax.loglog(p[:, 0], p[:, 1], "o")
            lim = [p.min() * 0.8, p.max() * 1.2]
            ax.plot(lim, lim, "k--", lw=0.8)
            ax.set_xlabel("(T_F - 2E)/tau")
            ax.set_ylabel("W")
            figs.append(_save(fig, figdir, "energy_balance.png"))
        return rows, figs


class ThermodynamicLimit(Group):
    name = "paper_thermo_limit"
    title = "<E> and <W> against N: ring vs walls model"

    def _specs(self):
        c = self.case["thermodynamic_limit"]
        q = self.size(c)
        ring = {r: [seeded({"kind": "ring", "n": n, "length": float(n), "r": r,
                            "tau": c["tau"], "t_end": q["t_end"], "t_equil": q["t_equil"],
                            "cost": q["t_end"] / 1e3 * n / 200}) for n in c["n"]]
                for r in c["r"]}
        t_per_n = q["walls_t_per_n"]
        walls = {delta: {n: [seeded({"kind": "walls", "n": n, "length": float(n),
                                     "r": c["walls_r"], "delta": delta, "t_end": t_per_n * n,
                                     "t_equil": 0.2 * t_per_n * n, "replica": replica})
                             for replica in range(c["walls_seeds"])]
                         for n in (c["walls_n"] if delta == c["walls_delta"][0]
                                   else c["walls_n"][-1:])}
                 for delta in c["walls_delta"]}
        return ring, walls

    def specs(self):
        ring, walls = self._specs()
        out = [s for specs in ring.values() for s in specs]
        out += [s for by_n in walls.values() for specs in by_n.values() for s in specs]
        return out

    def _walls_energy(self, res, specs):
        """Mean E over seeds and its standard error from the seed-to-seed spread."""
        outs = [self.get(res, s) for s in specs]
        if any(o is None for o in outs):
            return None
        E = np.array([o["summary"]["energy"] for o in outs])
        W = np.array([o["summary"]["dissipation"] for o in outs])
        return E.mean(), E.std(ddof=1) / math.sqrt(E.size), W.mean()

    def rows(self, res, figdir):
        c = self.case["thermodynamic_limit"]
        ring, walls = self._specs()
        k = c["sigmas"]
        rows = []
        data = {}
        for r, specs in ring.items():
            outs = [self.get(res, s) for s in specs]
            if any(o is None for o in outs):
                rows.append(self.failed_row(f"ring E(N) r={r:g}", "E(N)", specs[0], res))
                continue
            E = np.array([o["summary"]["energy"] for o in outs])
            dE = np.array([o["summary"]["energy_err"] for o in outs])
            W = np.array([o["summary"]["dissipation"] for o in outs])
            data[f"ring r={r:g}"] = (np.array(c["n"]), E, dE, W)
            # every N from n_min on against the largest: the worst standardised difference
            z = np.abs(E[:-1] - E[-1]) / np.hypot(dE[:-1], dE[-1])
            z[np.array(c["n"][:-1]) < c["n_min"]] = 0.0
            j = int(np.argmax(z))
            rows.append(row(self.name, f"ring r={r:g}: E(N) independent of N",
                            "max over N of |E(N) - E(N_max)| / sigma (uncertainty 1: its "
                            "unit)", 0.0,
                            "paper: thermodynamic limit", float(z[j]), 1.0, k, "within",
                            f"ring MD, tau = {c['tau']:g}, N >= {c['n_min']} of {c['n']}: "
                            f"worst N = "
                            f"{c['n'][j]} (E = {E[j]:.4g} vs {E[-1]:.4g})", kind="claim",
                            tolerance_parts={"sigmas": k},
                            inputs={"N": c["n"], "E": E.tolist(), "E_err": dE.tolist()}))
        d0, d1 = c["walls_delta"]
        ws = [self._walls_energy(res, walls[d0][n]) for n in c["walls_n"]]
        if any(w is None for w in ws):
            rows.append(self.failed_row("walls E(N)", "E(N)", walls[d0][c["walls_n"][0]][0],
                                        res))
        else:
            n = np.array(c["walls_n"], dtype=float)
            E, dE, W = (np.array(a) for a in zip(*ws, strict=True))
            data[f"walls r={c['walls_r']:g}"] = (n, E, dE, W)
            # weighted fit of ln E = a - c N, with d ln E = dE / E
            coef, cov = np.polyfit(n, np.log(E), 1, w=E / dE, cov="unscaled")
            cdec, cerr = -coef[0], math.sqrt(cov[0, 0])
            chi2 = float(np.sum(((np.log(E) - np.polyval(coef, n)) * E / dE) ** 2))
            dof = len(n) - 2
            rows.append(row(self.name, f"walls r={c['walls_r']:g}: E(N) ~ exp(-cN)",
                            "decay constant c", 0.0, "paper: exp(-cN), c > 0", cdec, cerr,
                            k * cerr, "above",
                            f"walls MD, N = {c['walls_n'][0]}..{c['walls_n'][-1]}, "
                            f"{c['walls_seeds']} seeds each; E falls "
                            f"{E[0] / E[-1]:.3g}x", kind="claim",
                            tolerance_parts={"sigmas": k, "uncertainty": cerr}))
            # the form, not only the sign: ln E linear in N within the seed errors
            rows.append(row(self.name, f"walls r={c['walls_r']:g}: exponential in N",
                            "chi^2 / dof of the fit ln E = a - c N", 1.0, "exp(-cN) exactly",
                            chi2 / dof, math.sqrt(2.0 / dof), c["max_reduced_chi2"] - 1.0,
                            "within", f"{dof} degrees of freedom; errors from the seed spread "
                            "(uncertainty: sqrt(2 / dof), the spread of chi^2/dof when the "
                            "law holds)",
                            kind="claim", inputs={"N": n.tolist(), "E": E.tolist(),
                                                  "E_err": dE.tolist()}))
            n_max = c["walls_n"][-1]
            other = self._walls_energy(res, walls[d1][n_max])
            if other is not None:
                diff = other[0] / E[-1] - 1
                err = math.hypot(other[1] / other[0], dE[-1] / E[-1]) * (1 + diff)
                rows.append(row(self.name, f"walls: E independent of delta (N={n_max})",
                                f"E(delta={d1:g}) / E(delta={d0:g}) - 1", 0.0,
                                "regularisation must not matter", diff, err, k * err,
                                "within", "walls MD, independent seeds",
                                tolerance_parts={"sigmas": k, "uncertainty": err}))
        figs = []
        if data:
            fig, axes = plt.subplots(1, 2, figsize=(8, 3.5))
            for label, (n, E, dE, W) in data.items():
                axes[0].errorbar(n, E, yerr=dE, fmt="o-", label=label)
                axes[1].plot(n, W, "o-", label=label)
            for ax, lab in zip(axes, ("<E>", "<W>"), strict=True):
                ax.set_yscale("log")
                ax.set_xlabel("N")
                ax.set_ylabel(lab)
            axes[0].legend(frameon=False)
            figs.append(_save(fig, figdir, "thermo_limit.png"))
        return rows, figs


class DSMC2D(Group):
    name = "paper_dsmc_2d"
    title = "2D DSMC at large tau and strong inelasticity"

    def spec(self):
        c = self.case["dsmc_2d"]
        q = self.size(c)
        return seeded({"kind": "dsmc", "mode": "2d", "n": c["n"], "length": c["length"],
                       "r": c["r"], "tau": c["tau"], "t_end": q["t_end"],
                       "t_equil": q["t_equil"], "snapshot": 2.0, "l_fit": c["d2_fit_l"],
                       "cost": q["t_end"] / 100})

    def specs(self):
        return [self.spec()]

    def rows(self, res, figdir):
        out = self.get(res, self.spec())
        if out is None:
            return [self.failed_row("d2 < 2", "d2", self.spec(), res)], []
        c = self.case["dsmc_2d"]
        k = c["sigmas"]
        s = out["summary"]
        K, dK = out["K"], out["K_err"]
        d2, d2_err = out["d2"], out["d2_err"]
        lo, hi = out["d2_fit_range"]
        return [row(self.name, "d2 < 2", f"d2 (2D, fit {lo:.3g}-{hi:.3g}: l to 10 l, above "
                    "the collision window l)", 2.0, "paper: below 2", d2, d2_err, k * d2_err,
                    "below", "2D DSMC vs the paper; below l DSMC has no spatial structure "
                    "(C ~ R^2 whatever the clustering)", kind="claim",
                    tolerance_parts={"sigmas": k, "uncertainty": d2_err},
                    inputs={"fit_range_in_l": c["d2_fit_l"],
                            "g_max_exceeded_share": s.get("g_max_exceeded_share")}),
                row(self.name, "non-Gaussian tails", "kurtosis per component", 3.0,
                    "paper: non-Gaussian", K, dK, k * dK, "above",
                    "2D DSMC vs the Gaussian (pooled, about the known mean 0)", kind="claim",
                    tolerance_parts={"sigmas": k, "uncertainty": dK})], []
