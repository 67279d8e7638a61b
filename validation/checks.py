"""The checks of the report: each group turns its case (TOML) into run specs, and the runs'
results into rows (name, quantity, reference, measured, uncertainty, tolerance, verdict) and
figures. Verdicts are computed here from the numbers; tolerances come from the case files."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from particles.models import (  # noqa: E402
    BATH_STEP_FRACTION,
    d2_bath_step,
    default_bath_step,
    reference_time,
)

from .groups.base import Group, _clean, _save, row, seeded  # noqa: E402, F401
from .groups.hcs_instability import HCSInstability  # noqa: E402
from .tasks import TAIL_SIGMAS  # noqa: E402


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
                            "max over N of |E(N) - E(N_max)| / sigma", 0.0,
                            "paper: thermodynamic limit", float(z[j]), None, k, "within",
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
                            chi2 / dof, None, c["max_reduced_chi2"] - 1.0, "within",
                            f"{dof} degrees of freedom; errors from the seed spread",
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


# -------------------------------------------------------------- kinetic against DSMC
class KineticDSMC(Group):
    name = "kinetic_vs_dsmc"
    title = "Kinetic solver against homogeneous DSMC (Boltzmann exact)"

    def points(self):
        import kinetic

        c = self.case["homogeneous"]
        q = self.size(c)
        pts = []
        for kernel in c["kernels"]:
            for r in q["r"]:
                for tau in q["tau"]:
                    dt = min(tau / 20, 0.05)
                    # below tau = 0.1 the bath decorrelates the state fast: a tenth as long
                    short = 0.1 if tau < 0.1 else 1.0
                    t_end, t_equil = q["t_end"] * short, q["t_equil"] * short
                    if q.get("relaxation_times"):
                        T = kinetic.Parameters(r=r, tau=tau).expected_temperature()
                        relax = 1.0 / (2.0 / tau + 0.5 * (1 - r * r) * math.sqrt(T))
                        t_end = max(t_end, q["relaxation_times"] * relax)
                        t_equil = max(t_equil, 0.1 * q["relaxation_times"] * relax)
                    base = {"kind": "dsmc", "mode": "homogeneous", "n": q["n"],
                            "length": float(q["n"]), "r": r, "tau": tau, "kernel": kernel,
                            "t_end": round(t_end, 1), "t_equil": round(t_equil, 1)}
                    cost = q["n"] * t_end / dt / 1e7
                    # a seed of its own for every run: with one shared seed the rows' errors
                    # were correlated (the same random streams at neighbouring parameters)
                    pts.append({"kin": {"kind": "kinetic_steady", "r": r, "tau": tau,
                                        "kernel": kernel},
                                "d1": seeded(dict(base, dt=dt, cost=cost)),
                                "d2": seeded(dict(base, dt=dt / 2, cost=2 * cost))})
        return pts

    def dist_specs(self):
        """Per P(v) case: the kinetic solution (with tails) and DSMC at dt and dt/2."""
        c = self.case["distribution"]
        q = self.size(c)
        out = []
        for case in c["cases"]:
            base = {"kind": "dsmc", "mode": "homogeneous", "n": q["n"],
                    "length": float(q["n"]), "r": case["r"], "tau": case["tau"],
                    "kernel": case["kernel"], "t_end": q["t_end"], "t_equil": q["t_equil"],
                    "histogram": True, "tails": True}
            cost = q["n"] * q["t_end"] / c["dt"] / 1e7
            out.append({"kin": {"kind": "kinetic_steady", "r": case["r"], "tau": case["tau"],
                                "kernel": case["kernel"], "tails": True},
                        "d1": seeded(dict(base, dt=c["dt"], cost=cost)),
                        "d2": seeded(dict(base, dt=c["dt"] / 2, cost=2 * cost))})
        return out

    def specs(self):
        out = []
        for p in self.points():
            out += [p["kin"], p["d1"], p["d2"]]
        return out + [p[x] for p in self.dist_specs() for x in ("kin", "d1", "d2")]

    def rows(self, res, figdir):
        k = self.case["homogeneous"]["sigmas"]
        rows = []
        devs = []
        for p in self.points():
            kin, a, b = (self.get(res, p[x]) for x in ("kin", "d1", "d2"))
            name = (f"{p['kin']['kernel']} r={p['kin']['r']} tau={p['kin']['tau']:g}")
            if kin is None or a is None or b is None:
                bad = next(p[x] for x in ("kin", "d1", "d2") if self.get(res, p[x]) is None)
                rows.append(self.failed_row(name, "T", bad, res))
                continue
            for q, disc in (("T", "T_disc"), ("K", "K_disc")):
                extrap = 2 * b[q] - a[q]
                err = math.sqrt(4 * b[f"{q}_err"] ** 2 + a[f"{q}_err"] ** 2)
                tol = k * err + kin[disc]
                label = "temperature" if q == "T" else "kurtosis"
                rows.append(row(self.name, f"{label} {name}", f"{label} (DSMC extrapolated "
                                "to dt = 0)", kin[q], "kinetic steady state", extrap, err, tol,
                                "within", "kinetic vs DSMC (homogeneous)",
                                tolerance_parts={"sigmas": k, "uncertainty": err,
                                                 "kinetic_grid_error": kin[disc]},
                                inputs={"dsmc_dt": a[q], "dsmc_dt_half": b[q],
                                        "dt": p["d1"]["dt"]}))
                if q == "T":
                    devs.append((name, extrap / kin[q] - 1, err / kin[q]))
        figs = []
        if devs:
            fig, ax = plt.subplots(figsize=(7, 3.5))
            ax.errorbar(range(len(devs)), [d[1] for d in devs], yerr=[4 * d[2] for d in devs],
                        fmt="o")
            ax.axhline(0, color="k", lw=0.8)
            ax.set_xticks(range(len(devs)))
            ax.set_xticklabels([d[0] for d in devs], rotation=60, ha="right", fontsize=7)
            ax.set_ylabel("T_DSMC / T_kinetic - 1 (4 sigma bars)")
            figs.append(_save(fig, figdir, "kinetic_dsmc_T.png"))
        cases = self.dist_specs()
        fig, axes = plt.subplots(1, len(cases), figsize=(5 * len(cases), 4), squeeze=False)
        drew = False
        for ax, p in zip(axes[0], cases, strict=True):
            kin, a, b = (self.get(res, p[x]) for x in ("kin", "d1", "d2"))
            name = f"{p['kin']['kernel']} r={p['kin']['r']} tau={p['kin']['tau']:g}"
            if kin is None or a is None or b is None:
                bad = next(p[x] for x in ("kin", "d1", "d2") if self.get(res, p[x]) is None)
                rows.append(self.failed_row(f"P(v) tails {name}", "tail mass", bad, res))
                continue
            for s in TAIL_SIGMAS:
                extrap = 2 * b[f"tail{s}"] - a[f"tail{s}"]
                err = math.sqrt(4 * b[f"tail{s}_err"] ** 2 + a[f"tail{s}_err"] ** 2)
                tol = k * err + kin[f"tail{s}_disc"]
                rows.append(row(self.name, f"P(v) tail beyond {s} sigma {name}",
                                f"mass beyond {s} sigma (DSMC extrapolated to dt = 0)",
                                kin[f"tail{s}"], "kinetic steady state", extrap, err, tol,
                                "within", "kinetic vs DSMC (homogeneous)",
                                tolerance_parts={"sigmas": k, "uncertainty": err,
                                                 "kinetic_grid_error": kin[f"tail{s}_disc"]},
                                inputs={"dsmc_dt": a[f"tail{s}"],
                                        "dsmc_dt_half": b[f"tail{s}"]}))
            h = b["hist"]
            dens, herr = np.array(h["density"]), np.array(h["error"])
            ok = dens > 0
            ax.errorbar(np.array(h["centres"])[ok], dens[ok], yerr=herr[ok], fmt="o", ms=3,
                        label=f"DSMC (dt = {p['d2']['dt']:g}, N = {p['d2']['n']})")
            v = np.array(kin["v"])
            P = np.array(kin["P"]) / (np.sum(kin["P"]) * (v[1] - v[0]))
            ax.semilogy(v, P, "-", label="kinetic")
            T = kin["T"]
            ax.semilogy(v, np.exp(-v ** 2 / (2 * T)) / math.sqrt(2 * math.pi * T), ":",
                        lw=0.8, label="Gaussian at T")
            ax.set_ylim(P.max() * 1e-6, P.max() * 2)
            ax.set_xlabel("v")
            ax.set_ylabel("P(v) / n")
            ax.legend(frameon=False, fontsize=7)
            ax.set_title(name)
            drew = True
        if drew:
            figs.append(_save(fig, figdir, "kinetic_dsmc_pv.png"))
        else:
            plt.close(fig)
        return rows, figs


class DensityWave(Group):
    name = "kinetic_vs_spatial_dsmc"
    title = "Decay of a density wave: phase-space kinetic solver against 1D DSMC"

    def _specs(self):
        import kinetic

        c = self.case["wave"]
        q = self.size(c)
        density = q["n"] / c["length"]
        Lambda = c["Lambda_n"] / density
        kp = kinetic.Parameters(r=c["r"], tau=c["tau"], density=density, Lambda=Lambda)
        T0 = kinetic.steady_state(kp).temperature
        kin = {"kind": "kinetic_wave", "r": c["r"], "tau": c["tau"], "density": density,
               "Lambda": Lambda, "length": c["length"], "wave": c["amplitude"],
               "t_end": q["t_end"], "nx": q["nx"], "nv": q["nv"], "interval": 2.0}
        ds = [{"kind": "dsmc", "mode": "1d", "n": q["n"], "length": c["length"], "r": c["r"],
               "tau": c["tau"], "Lambda": Lambda, "wave": c["amplitude"], "T0": T0,
               "t_end": q["t_end"], "replica": s, "interval": 2.0,
               "cost": q["n"] * q["t_end"] / 0.05 / 4e6} for s in range(q["seeds"])]
        return kin, [seeded(s) for s in ds]

    def _small_n_specs(self, ds):
        """The same ensemble with N/10 particles (Lambda N fixed): DSMC's N dependence."""
        c = self.case["wave"]
        n = ds[0]["n"] // 10
        Lambda = c["Lambda_n"] / (n / c["length"])
        return [seeded({k: v for k, v in dict(s, n=n, Lambda=Lambda, cost=s["cost"] / 10)
                        .items() if k != "seed"}) for s in ds]

    def specs(self):
        kin, ds = self._specs()
        return [kin] + ds + self._small_n_specs(ds)

    def rows(self, res, figdir):
        c = self.case["wave"]
        kin_spec, ds_specs = self._specs()
        kin = self.get(res, kin_spec)
        outs = [self.get(res, s) for s in ds_specs]
        bad = self.missing(res, [kin_spec, *ds_specs])
        if bad is not None:
            return [self.failed_row(f"{w} wave", "mode-1 amplitude", bad, res)
                    for w in ("density", "kinetic-energy density")], []
        t = np.array(outs[0]["t"])
        rows = []
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        for ax, key, label in ((axes[0], "amplitude", "density"),
                               (axes[1], "energy_amplitude", "kinetic-energy density")):
            A = np.array([o[key] for o in outs])
            mean = A.mean(axis=0)
            # the seed spread of a few runs is itself uncertain (3 degrees of freedom for 4
            # seeds); it is floored by the exact variance of the estimator for N uncorrelated
            # positions, 2/N for the density mode and 2 <v^4>/<v^2>^2 / N = 2 K / N for the
            # energy-weighted one
            floor = math.sqrt((2.0 if key == "amplitude" else 2.0 * kin.get("K_steady", 3.0))
                              / (ds_specs[0]["n"] * len(A)))
            sem = np.maximum(A.std(axis=0, ddof=1) / math.sqrt(len(A)), floor)
            Ak = np.interp(t, kin["t"], kin[key])
            allowed = c["sigmas"] * sem + c["bias"] * c["amplitude"]
            worst = float(np.max(np.abs(mean - Ak) / allowed))
            j = int(np.argmax(np.abs(mean - Ak) / allowed))
            rows.append(row(self.name, f"{label} wave", f"mode-1 {label} amplitude, worst "
                            f"time t = {t[j]:g}", float(Ak[j]), "kinetic phase-space solver",
                            float(mean[j]), float(sem[j]), float(allowed[j]), "within",
                            f"kinetic vs ensemble of {len(A)} DSMC runs; worst |diff|/tol = "
                            f"{worst:.2f} (the time where the comparison is tightest)",
                            tolerance_parts={"sigmas": c["sigmas"], "uncertainty": sem[j],
                                             "dsmc_bias": c["bias"] * c["amplitude"]},
                            inputs={"uncertainty_floor": floor, "seeds": len(A)}))
            ax.plot(kin["t"], kin[key], "-", label="kinetic")
            ax.errorbar(t, mean, yerr=4 * sem, fmt="o", ms=3,
                        label=f"DSMC, N = {ds_specs[0]['n']}, {len(A)} seeds")
            small = [self.get(res, s) for s in self._small_n_specs(ds_specs)]
            if all(o is not None for o in small):
                B = np.array([o[key] for o in small])
                mean_b = B.mean(axis=0)
                sem_b = B.std(axis=0, ddof=1) / math.sqrt(len(B))
                z = np.abs(mean - mean_b) / np.hypot(sem, sem_b)
                jb = int(np.argmax(z))
                rows.append(row(self.name, f"{label} wave: DSMC N dependence",
                                f"mode-1 {label} amplitude at N/10 (worst time t = "
                                f"{t[jb]:g})", float(mean[jb]), f"DSMC at N = "
                                f"{ds_specs[0]['n']}", float(mean_b[jb]),
                                float(np.hypot(sem[jb], sem_b[jb])), None, "info",
                                f"{len(B)} DSMC runs at N/10 (Lambda N fixed); worst "
                                f"|diff| = {z[jb]:.1f} sigma"))
                ax.errorbar(t, mean_b, yerr=4 * sem_b, fmt="s", ms=2, alpha=0.6,
                            label=f"DSMC, N/10, {len(B)} seeds")
            ax.set_xlabel("t")
            ax.set_ylabel(f"mode-1 {label} amplitude")
            ax.legend(frameon=False)
        return rows, [_save(fig, figdir, "density_wave.png")]


class MDvsKinetic(Group):
    name = "md_vs_kinetic"
    title = "Where the 1D MD departs from the Boltzmann description"

    def _specs(self):
        c = self.case["md"]
        q = self.size(c)
        return [(seeded({"kind": "ring", "r": c["r"], "tau": tau, "t_end": q["t_end"],
                         "t_equil": q["t_equil"], "snapshot": min(5.0, tau),
                         "cost": q["t_end"] / 1e3 * max(1.0, 1.0 / tau)}),
                 {"kind": "kinetic_steady", "r": c["r"], "tau": tau, "kernel": "hard-rods"})
                for tau in c["tau"]]

    def _dsmc_specs(self, tau: float) -> list[dict]:
        """1D DSMC of the same ring (N = 200, L = 200): molecular chaos with positions, at
        every collision window l of the case (its result depends on l with no plateau)."""
        c = self.case["md"]
        q = self.size(c)
        return [seeded({"kind": "dsmc", "mode": "1d", "n": 200, "length": 200.0, "r": c["r"],
                        "tau": tau, "l": l, "t_end": q["t_end"], "t_equil": q["t_equil"],
                        "snapshot": min(5.0, tau),
                        "cost": q["t_end"] / 1e3 * max(1.0, 1.0 / tau)})
                for l in c["dsmc_l"]]

    def specs(self):
        out = [s for pair in self._specs() for s in pair]
        for tau in self.case["md"]["tau"]:
            out += self._dsmc_specs(tau)
        return out

    def rows(self, res, figdir):
        c = self.case["md"]
        k = c["sigmas"]
        rows, pts = [], []
        for md_spec, kin_spec in self._specs():
            tau = md_spec["tau"]
            md, kin = self.get(res, md_spec), self.get(res, kin_spec)
            ds = [self.get(res, sp) for sp in self._dsmc_specs(tau)]
            if md is None or kin is None or any(d is None for d in ds):
                rows.append(self.failed_row(f"T tau={tau:g}", "T", md_spec, res))
                continue
            s = md["summary"]
            near_boltzmann = tau in c["kinetic_rule_tau"]
            for q, label, err_key in (("temperature", "T", "temperature_err"),
                                      ("kurtosis", "kurtosis", "kurtosis_err")):
                kin_q = kin["T"] if q == "temperature" else kin["K"]
                d_vals = np.array([d["summary"][q] for d in ds])
                d_errs = np.array([d["summary"][err_key] for d in ds])
                ref_l = c["dsmc_l"].index(c["reference_l"])
                d_ref, d_err = d_vals[ref_l], d_errs[ref_l]
                # the window systematic: half the spread of DSMC over the windows l
                window = 0.5 * float(d_vals.max() - d_vals.min())
                by_l = {f"{l:g}": float(v) for l, v in zip(c["dsmc_l"], d_vals, strict=True)}
                scale = kin_q if q == "temperature" else 1.0
                # MD against the chaotic DSMC of the same ring (same N, L)
                dev = (s[q] - d_ref) / scale
                err = math.hypot(s[err_key], d_err) / scale
                tol = k * err + window / scale
                rows.append(row(self.name, f"MD vs 1D DSMC {label} tau={tau:g}",
                                f"({label}_MD - {label}_DSMC)" + (" / T_kin" if q ==
                                                                   "temperature" else ""),
                                0.0, f"1D DSMC, same N, L, l = {c['reference_l']:g}", dev,
                                err, tol, "within",
                                "does a molecularly chaotic gas with positions (the DSMC "
                                "family, within its window systematic) hold the MD value? "
                                "DSMC by window l: " + ", ".join(
                                    f"{lk}: {v:.4g}" for lk, v in by_l.items()),
                                tolerance_parts={"sigmas": k, "uncertainty": err,
                                                 "dsmc_window_half_spread": window / scale},
                                inputs={"dsmc_by_l": by_l, "md": s[q]}))
                # MD against the kinetic equation; where the gas is chaotic the allowance is
                # what the chaotic DSMC of the same ring itself departs by (the finite number
                # of particles per mean free path), measured, not assumed
                dev_k = (s[q] - kin_q) / scale
                err_k = s[err_key] / scale
                dsmc_dep = float(np.max(np.abs(d_vals - kin_q))) / scale
                err_both = math.hypot(err_k, d_err / scale)   # MD's and the allowance's error
                tol_k = k * err_both + dsmc_dep
                rows.append(row(self.name, f"MD vs kinetic {label} tau={tau:g}",
                                f"({label}_MD - {label}_kin)" + (" / T_kin" if q ==
                                                                  "temperature" else ""),
                                0.0, "kinetic steady state (molecular chaos, N = inf)", dev_k,
                                err_k, tol_k if near_boltzmann else None,
                                "within" if near_boltzmann else "info",
                                ("tau <= the collision time: Boltzmann expected, up to what "
                                 if near_boltzmann else "clustering regime, no prediction "
                                 "until the fluctuation theory; ") +
                                f"the 1D DSMC of the same ring departs from the kinetic value "
                                f"by up to {dsmc_dep:.3g} over its windows" + (
                                    "" if near_boltzmann else "; MD d2 on 2-20 spacings "
                                    f"{s.get('d2_coarse', float('nan')):.3f}"),
                                tolerance_parts={"sigmas": k, "uncertainty": err_both,
                                                 "dsmc_departure": dsmc_dep},
                                inputs={"kinetic": kin_q, "md": s[q], "dsmc_by_l": by_l}))
                if q == "temperature":
                    pts.append((tau, dev_k, err_k, (d_vals - kin_q) / kin_q))
        if not pts:
            return rows, []
        fig, ax = plt.subplots(figsize=(5.5, 3.8))
        p = np.array([(a, b, e) for a, b, e, _ in pts])
        ax.errorbar(p[:, 0], p[:, 1], yerr=4 * p[:, 2], fmt="o-", label="MD")
        for j, l in enumerate(c["dsmc_l"]):
            ax.plot(p[:, 0] * (1.05 + 0.05 * j), [x[3][j] for x in pts], "s--", ms=4,
                    label=f"1D DSMC, l = {l:g}")
        ax.set_xscale("log")
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xlabel("tau")
        ax.set_ylabel("T / T_kinetic - 1")
        ax.legend(frameon=False, fontsize=8)
        fig.tight_layout()
        return rows, [_save(fig, figdir, "md_vs_kinetic.png")]


class Performance(Group):
    name = "performance"
    title = "Performance on this machine (ratios to baseline loops of the same run)"

    def spec(self):
        quick = self.mode == "quick"
        # exclusive: timed alone, after the other runs, so no other run shares the machine
        return {"kind": "benchmarks", "quick": quick, "cost": 30.0 if quick else 120.0,
                "exclusive": True}

    def specs(self):
        return [self.spec()]

    def rows(self, res, figdir):
        out = self.get(res, self.spec())
        if out is None:
            return [self.failed_row("benchmarks", "", self.spec(), res)], []
        t = self.case["targets"]
        g = self.name
        rows = []
        cpu = out.get("machine", {}).get("cpu", "unknown CPU")
        base = out["baseline"]
        stream, chain = base["stream_updates_per_s"], base["chain_steps_per_s"]
        c256 = next(r for r in out["kinetic_collision"] if r["nv"] == 256)
        ring200 = next(r for r in out["ring"] if r["N"] == 200 and "engine" in r["case"])
        d1 = next(r for r in out["dsmc"] if r["mode"] == "1d" and r["N"] == 2000)
        dh = next(r for r in out["dsmc"] if r["mode"] == "homogeneous" and r["N"] == 2000)
        ratios = (
            ("collision kernel nv=256", "pair updates per stream update",
             c256["pair_updates_per_s"], stream, t["collision_pairs_per_stream_update"],
             "kinetic"),
            ("ring MD N=200 (event engine)", "collisions per dependent chain step",
             ring200["collisions_per_s"], chain, t["ring_collisions_per_chain_step"],
             "particles"),
            ("DSMC 1D N=2000", "particle steps per stream update",
             d1["particle_steps_per_s"], stream, t["dsmc_1d_steps_per_stream_update"],
             "particles"),
            ("DSMC mean field N=2000", "particle steps per stream update",
             dh["particle_steps_per_s"], stream, t["dsmc_homogeneous_steps_per_stream_update"],
             "particles"))
        for name, quantity, rate, baseline, target, pkg in ratios:
            rows.append(row(g, name, quantity, target, "target (performance.toml)",
                            rate / baseline, None, 0.0, "above",
                            f"{pkg}: {rate:.3g}/s against the baseline's {baseline:.3g}/s, "
                            f"one core of {cpu}", inputs={"rate": rate, "baseline": baseline}))
        engine = {r["N"]: r["ns_per_collision"] for r in out["ring"] if "engine" in r["case"]}
        growth = engine[20000] / engine[200]
        bound = t["ring_growth_factor"] * math.log(20000) / math.log(200)
        rows.append(row(g, "ring MD per-collision cost N=20000 / N=200", "ratio", bound,
                        f"{t['ring_growth_factor']:g} x the log N growth", growth, None, 0.0,
                        "below", "event engine, the same run",
                        inputs={"ns_per_collision": engine}))
        st = out["kinetic_steady"]
        rows.append(row(g, "steady state nv=256: Newton against time stepping",
                        "speedup (wall time ratio)", t["newton_speedup_over_time_stepping"],
                        "target (performance.toml)", st["speedup"], None, 0.0, "above",
                        f"Newton {st['newton_wall_s'] * 1e3:.1f} ms, time stepping "
                        f"{st['timestep_wall_s']:.2f} s to the same state (difference "
                        f"{st['max_rel_difference']:.1e})"))
        if "kinetic_modes" in out:
            md = out["kinetic_modes"]
            work = md["wall_s"] * stream
            rows.append(row(g, f"linear modes nv=256, {md['n_k']} k", "wall time x stream "
                            "rate (the work in baseline updates)",
                            t["modes_wall_s"] * t["stream_reference"],
                            f"{t['modes_wall_s']:g} s on the reference host", work, None, 0.0,
                            "below", f"kinetic: {md['wall_s']:.2f} s on {cpu} (2 cores, "
                            "LAPACK's own threads)", inputs={"wall_s": md["wall_s"]}))
        bath = out.get("ring_bath_default", [])
        for n in sorted({b["N"] for b in bath}):
            old, new = (next(b for b in bath if b["N"] == n and b["default"] is d)
                        for d in (False, True))
            ratio = new["simulated_time_per_s"] / old["simulated_time_per_s"]
            checked = n == t["bath_default_N"]

            def rates(b: dict) -> str:
                return (f"dt_bath = {b['dt_bath']:g}: {b['simulated_time_per_s']:.4g} "
                        f"simulated time/s ({b['collisions_per_s']:.3g} collisions/s), "
                        f"resolved collision rate {b['collision_rate_resolved']:.4f} ± "
                        f"{b['collision_rate_resolved_err']:.4f} (all collisions "
                        f"{b['collision_rate_per_particle']:.4f} ± "
                        f"{b['collision_rate_per_particle_err']:.4f}), T = {b['T']:.4f} ± "
                        f"{b['T_err']:.4f}, kurtosis {b['K']:.3f} ± {b['K_err']:.3f}")
            rows.append(row(
                g, f"ring MD N={n} tau=100 r=0.6: default bath step against 0.02",
                "simulated time per wall second, ratio (the same run)",
                t["bath_default_speedup"] if checked else None,
                "target (performance.toml)" if checked else "", ratio, None,
                0.0 if checked else None, "above" if checked else "info",
                f"{rates(new)}; {rates(old)}; collisions/s ratio "
                f"{new['collisions_per_s'] / old['collisions_per_s']:.3g} (t = {new['t']:g} "
                "per chain from one state; the accuracy checks are md_bath_step's; d2 is not "
                "resolved by the default step)", inputs={"old": old, "new": new}))
        for name, rate, unit in (("collision kernel nv=256", c256["pair_updates_per_s"],
                                  "pair updates/s"),
                                 ("ring MD N=200 (event engine)", ring200["collisions_per_s"],
                                  "collisions/s"),
                                 ("DSMC 1D N=2000", d1["particle_steps_per_s"], "steps/s"),
                                 ("DSMC mean field N=2000", dh["particle_steps_per_s"],
                                  "steps/s"),
                                 ("baseline stream", stream, "updates/s"),
                                 ("baseline chain", chain, "steps/s")):
            rows.append(row(g, f"{name} (absolute)", unit, None, "", rate, None, None, "info",
                            f"one core of {cpu}"))
        return rows, []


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

    def specs(self):
        out = list(self.maxwell_specs())
        for r in self.case["hard_rods"]["r"]:
            out += list(self.rod_specs(r).values())
        return out

    # rows ----------------------------------------------------------------
    def rows(self, res, figdir):
        rows, figs = self._maxwell_rows(res, figdir)
        r2, f2 = self._rod_rows(res, figdir)
        return rows + r2, figs + f2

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
        from .references import maxwell_scaling_solution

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


# ------------------------------------------------------------------- linear modes
def _ensemble_vs_linear(outs: list, lin_out: dict, n: int, amplitude: float, sigmas: float,
                        allowance: float):
    """An ensemble of wave runs against amplitude x Re n_k(t)/n_k(0): the times, the ensemble
    mean, its standard error (floored by the exact sqrt(2 / (N runs)) of the estimator for
    uncorrelated positions: a few runs' spread is itself uncertain), the prediction, the
    tolerance sigmas x error + allowance, the worst time and the floor."""
    t = np.array(outs[0]["t"])
    A = np.array([o["amplitude"] for o in outs])
    mean = A.mean(axis=0)
    floor = math.sqrt(2.0 / (n * len(A)))
    sem = np.maximum(A.std(axis=0, ddof=1) / math.sqrt(len(A)), floor)
    pred = amplitude * np.interp(t, lin_out["times"], lin_out["response_re"])
    allowed = sigmas * sem + allowance
    j = int(np.argmax(np.abs(mean - pred) / allowed))
    return t, mean, sem, pred, allowed, j, floor


class LinearModes(Group):
    name = "linear_modes"
    title = "Linearised kinetic theory: exact spectrum, the phase-space solver, DSMC"

    def _kramers(self):
        c = self.case["kramers"]
        return {"kind": "linear_kramers", "tau": c["tau"], "T_F": c["T_F"], "k": c["k"],
                "count": c["count"], "nv": c["nv"], "cost": 10.0}

    def _diffusion(self):
        return [{"kind": "linear_response", **case, "cost": 1.0}
                for case in self.case["diffusion"]["cases"]]

    def _wave_params(self, section: dict, r: float, tau: float, n: int) -> dict:
        density = n / section["length"]
        return {"r": r, "tau": tau, "density": density,
                "Lambda": section["Lambda_n"] / density}

    def _solver(self):
        c = self.case["solver"]
        base = self._wave_params(c, c["r"], c["tau"], 20000)
        times = np.arange(0.0, c["t_end"] + 1e-9, c["interval"]).tolist()
        lin = {"kind": "linear_response", **base, "nv": c["nv"],
               "k": 2 * math.pi / c["length"], "times": times, "cost": 1.0}
        runs = [{"kind": "kinetic_wave", **base, "length": c["length"], "wave": c["amplitude"],
                 "t_end": c["t_end"], "nx": nx, "nv": c["nv"], "interval": c["interval"],
                 "cost": 5.0 * nx / 64} for nx in c["nx"]]
        return lin, runs

    def _particles(self):
        c = self.case["particles"]
        q = self.size(c)
        out = []
        for case in c["cases"]:
            base = self._wave_params(c, case["r"], case["tau"], q["n"])
            times = np.arange(0.0, q["t_end"] + 1e-9, 2.0).tolist()
            k = 2 * math.pi * case["mode"] / c["length"]
            lin = {"kind": "linear_response", **base, "k": k, "times": times, "cost": 1.0}
            T0 = self._steady_temperature(base)
            # mode 1 at the parameters of spatial.toml is the same ensemble (same specs)
            ds = [seeded({"kind": "dsmc", "mode": "1d", "n": q["n"], "length": c["length"],
                          "r": case["r"], "tau": case["tau"], "Lambda": base["Lambda"],
                          "wave": c["amplitude"], "T0": T0, "t_end": q["t_end"],
                          "interval": 2.0, "replica": s,
                          "cost": q["n"] * q["t_end"] / 0.05 / 4e6,
                          **({"wave_mode": case["mode"]} if case["mode"] != 1 else {})})
                  for s in range(q["seeds"])]
            out.append((case, lin, ds))
        return out

    def _md(self):
        c = self.case["md"]
        q = self.size(c)
        out = []
        for case in c["cases"]:
            base = {"r": case["r"], "tau": case["tau"], "density": c["n"] / c["length"],
                    "Lambda": 1.0}
            times = np.arange(0.0, q["t_end"] + 1e-9, 2.0).tolist()
            k = 2 * math.pi * c["wave_mode"] / c["length"]
            lin = {"kind": "linear_response", **base, "k": k, "times": times, "cost": 1.0}
            T0 = self._steady_temperature(base)
            runs = [seeded({"kind": "ring_wave", "n": c["n"], "length": c["length"],
                            "r": case["r"], "tau": case["tau"], "wave": c["amplitude"],
                            "wave_mode": c["wave_mode"], "T0": T0, "t_end": q["t_end"],
                            "interval": 2.0, "replica": s, "cost": q["t_end"] / 20})
                    for s in range(q["seeds"])]
            out.append((case, lin, runs))
        return out

    @staticmethod
    def _steady_temperature(base: dict) -> float:
        import kinetic

        return kinetic.steady_state(kinetic.Parameters(**base), error_estimate=False).temperature

    def _map(self):
        c = self.case["stability"]
        q = self.size(c)
        return {"kind": "linear_map", "r": c["r"], "tau": c["tau"], "k": q["k"],
                "cost": 2.0 * len(q["k"])}

    def specs(self):
        out = [self._kramers(), *self._diffusion(), self._map()]
        lin, runs = self._solver()
        out += [lin, *runs]
        for _case, lin, ds in self._particles():
            out += [lin, *ds]
        for _case, lin, runs in self._md():
            out += [lin, *runs]
        return out

    def rows(self, res, figdir):
        from kinetic.linear import kramers_eigenvalues

        g = self.name
        rows, figs = [], []
        # exact: the Kramers spectrum
        c = self.case["kramers"]
        kr = self.get(res, self._kramers())
        if kr is None:
            rows.append(self.failed_row("Kramers spectrum", "", self._kramers(), res))
        else:
            exact = kramers_eigenvalues(c["k"], c["tau"], c["T_F"], c["count"])
            errs = [float(np.max(np.abs(np.array(kr["eigenvalues"][str(nv)])[:, 0] / exact
                                        - 1))) for nv in c["nv"]]
            rows.append(row(g, f"Kramers spectrum r=1, k={c['k']:g}, nv={c['nv'][0]}",
                            f"max relative error of the leading {c['count']} eigenvalues", 0.0,
                            "exact: -n/tau - T_F tau k^2", errs[0], None, c["tolerance"],
                            "within", "L_k at r = 1 (no collisions) vs the exact spectrum",
                            inputs={"errors_by_nv": dict(zip(map(str, c["nv"]), errs,
                                                             strict=True))}))
            order = float(np.log2(errs[-2] / errs[-1]))
            rows.append(row(g, "Kramers spectrum: order in dv", "observed order from nv = "
                            + ", ".join(map(str, c["nv"])), c["min_order"],
                            "second-order bath", order, None, 0.0, "above",
                            "errors " + ", ".join(f"{e:.2e}" for e in errs)))
        # the small-k density branch against the moment closure
        tol = self.case["diffusion"]["tolerance"]
        for spec in self._diffusion():
            out = self.get(res, spec)
            name = f"D {spec.get('kernel', 'hard-rods')} r={spec['r']} tau={spec['tau']:g}"
            if out is None:
                rows.append(self.failed_row(name, "D", spec, res))
                continue
            dev = out["D"] / out["D_closure"] - 1
            rows.append(row(g, name, "D_perturbation / D_closure - 1", 0.0,
                            "moment closure tau d(n T_s)/dn", dev, None, tol, "within",
                            f"D = {out['D']:.6g} (second-order perturbation of L_k), closure "
                            f"{out['D_closure']:.6g}", inputs={"D": out["D"],
                                                                "D_closure": out["D_closure"]}))
        # solver: the phase-space solver at small amplitude
        cs = self.case["solver"]
        lin, runs = self._solver()
        lin_out = self.get(res, lin)
        outs = [self.get(res, r_) for r_ in runs]
        bad = self.missing(res, [lin, *runs])
        if bad is not None:
            rows.append(self.failed_row("phase-space solver vs L_k", "", bad, res))
        else:
            ref = np.array(lin_out["response_re"])
            devs = []
            for o in outs:
                A = np.array(o["amplitude"]) / o["amplitude"][0]
                devs.append(float(np.max(np.abs(A - np.interp(o["t"], lin_out["times"], ref)))))
            order = float(np.log2(devs[-2] / devs[-1]))
            rows.append(row(g, f"phase-space solver vs L_k, nx={cs['nx'][-1]}",
                            "max over t of |A(t)/A(0) - Re n_k(t)/n_k(0)|", 0.0,
                            "linear response of L_k (expm)", devs[-1], None, cs["tolerance"],
                            "within", f"amplitude {cs['amplitude']:g}; nx = "
                            + ", ".join(f"{nx}: {d:.2e}" for nx, d in
                                        zip(cs["nx"], devs, strict=True)),
                            inputs={"deviation_by_nx": dict(zip(map(str, cs["nx"]), devs,
                                                                strict=True))}))
            rows.append(row(g, "phase-space solver vs L_k: order in dx", "observed order",
                            cs["min_order"], "second-order transport", order, None, 0.0,
                            "above", "at fixed nv; the deviation is the x discretisation"))
        # particles: DSMC waves against the linear response
        cp = self.case["particles"]
        q = self.size(cp)
        fig, axes = plt.subplots(1, len(cp["cases"]), figsize=(4.5 * len(cp["cases"]), 3.6),
                                 squeeze=False)
        for ax, (case, lin, ds) in zip(axes[0], self._particles(), strict=True):
            lin_out = self.get(res, lin)
            outs = [self.get(res, d) for d in ds]
            name = f"DSMC wave r={case['r']} tau={case['tau']:g} mode {case['mode']}"
            bad = self.missing(res, [lin, *ds])
            if bad is not None:
                rows.append(self.failed_row(name, "", bad, res))
                continue
            t, mean, sem, pred, allowed, j, floor = _ensemble_vs_linear(
                outs, lin_out, q["n"], cp["amplitude"], cp["sigmas"],
                (cp["bias"] + cp["amplitude"] ** 2) * cp["amplitude"])
            A = np.array([o["amplitude"] for o in outs])
            rows.append(row(g, name, f"mode-{case['mode']} density amplitude, worst time t = "
                            f"{t[j]:g}", float(pred[j]), "linear response of L_k",
                            float(mean[j]), float(sem[j]), float(allowed[j]), "within",
                            f"ensemble of {len(A)} DSMC runs of N = {q['n']}; worst "
                            f"|diff|/tol = {abs(mean[j] - pred[j]) / allowed[j]:.2f}",
                            tolerance_parts={"sigmas": cp["sigmas"], "uncertainty": sem[j],
                                             "dsmc_bias": cp["bias"] * cp["amplitude"],
                                             "nonlinear": cp["amplitude"] ** 3},
                            inputs={"k": lin["k"], "uncertainty_floor": floor}))
            ax.plot(lin_out["times"], cp["amplitude"] * np.array(lin_out["response_re"]), "-",
                    label="L_k (linear)")
            ax.errorbar(t, mean, yerr=4 * sem, fmt="o", ms=3, label=f"DSMC, {len(A)} seeds")
            ax.set_title(f"r = {case['r']}, tau = {case['tau']:g}, mode {case['mode']}",
                         fontsize=9)
            ax.set_xlabel("t")
            ax.legend(frameon=False, fontsize=7)
        axes[0][0].set_ylabel("density amplitude")
        fig.tight_layout()
        figs.append(_save(fig, figdir, "linear_dsmc.png"))
        # MD waves: expected to agree where tau <= the collision time
        cm = self.case["md"]
        for case, lin, runs in self._md():
            lin_out = self.get(res, lin)
            outs = [self.get(res, r_) for r_ in runs]
            name = f"MD wave r={case['r']} tau={case['tau']:g}"
            bad = self.missing(res, [lin, *runs])
            if bad is not None:
                rows.append(self.failed_row(name, "", bad, res))
                continue
            t, mean, sem, pred, allowed, j, floor = _ensemble_vs_linear(
                outs, lin_out, cm["n"], cm["amplitude"], cm["sigmas"], cm["amplitude"] ** 3)
            A = np.array([o["amplitude"] for o in outs])
            agree = case["expect"] == "agree"
            rows.append(row(g, name, f"mode-{cm['wave_mode']} density amplitude, worst time "
                            f"t = {t[j]:g}", float(pred[j]), "linear response of L_k",
                            float(mean[j]), float(sem[j]), float(allowed[j]) if agree else None,
                            "within" if agree else "info",
                            ("tau <= the collision time: Boltzmann expected" if agree else
                             "tau >> the collision time: no prediction (not molecularly "
                             "chaotic)") + f"; {len(A)} MD runs of N = {cm['n']}, L = "
                            f"{cm['length']:g}; worst |diff| = "
                            f"{abs(mean[j] - pred[j]) / sem[j]:.1f} sigma",
                            kind="check",
                            tolerance_parts={"sigmas": cm["sigmas"], "uncertainty": sem[j],
                                             "nonlinear": cm["amplitude"] ** 3}
                            if agree else None, inputs={"uncertainty_floor": floor}))
        # stability map
        mp = self.get(res, self._map())
        if mp is None:
            rows.append(self.failed_row("stability map", "", self._map(), res))
        else:
            M = np.array([[x["max_growth"] for x in row_] for row_ in mp["map"]])
            worst = float(M.max())
            i, k_ = np.unravel_index(int(np.argmax(M)), M.shape)
            paper = mp["map"][mp["r"].index(0.7)][mp["tau"].index(100.0)] \
                if 0.7 in mp["r"] and 100.0 in mp["tau"] else None
            rows.append(row(g, "linear stability of the homogeneous state",
                            "largest growth rate of L_k over r x tau x k", 0.0,
                            "stable if negative", worst, None, None, "info",
                            f"{'stable' if worst < 0 else 'UNSTABLE'} over r = {mp['r']}, tau = "
                            f"{mp['tau']}, k = 0..{max(mp['k']):g}; least stable at r = "
                            f"{mp['r'][i]}, tau = {mp['tau'][k_]:g}"
                            + (f"; paper's parameters (r = 0.7, tau = 100): "
                               f"{paper['max_growth']:.3g}" if paper else ""),
                            inputs={"map": M.tolist()}))
            fig, ax = plt.subplots(figsize=(5.5, 4))
            im = ax.pcolormesh(np.arange(len(mp["tau"]) + 1), np.arange(len(mp["r"]) + 1),
                               np.log10(-np.minimum(M, -1e-300)), cmap="viridis")
            ax.set_xticks(np.arange(len(mp["tau"])) + 0.5, [f"{t:g}" for t in mp["tau"]])
            ax.set_yticks(np.arange(len(mp["r"])) + 0.5, [f"{r:g}" for r in mp["r"]])
            ax.set_xlabel("tau")
            ax.set_ylabel("r")
            fig.colorbar(im, ax=ax, label="log10 of the slowest decay rate (k > 0)")
            ax.set_title("homogeneous state: linearly stable everywhere" if worst < 0 else
                         "homogeneous state: unstable somewhere")
            figs.append(_save(fig, figdir, "stability_map.png"))
        return rows, figs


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


def power_fit(x: np.ndarray, y: np.ndarray, err: np.ndarray, powers: tuple[int, ...]
              ) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Weighted least squares of y = sum_k c_k x^{p_k} (p_k = ``powers``): the coefficients,
    their covariance (scaled by the Birge ratio chi^2/dof when it exceeds 1: errors too small
    for the scatter are widened, never narrowed), chi^2 and the degrees of freedom."""
    A = np.stack([x ** q for q in powers], axis=1) / err[:, None]
    cov = np.linalg.inv(A.T @ A)
    coef = cov @ A.T @ (y / err)
    chi2 = float(np.sum((A @ coef - y / err) ** 2))
    dof = len(x) - len(powers)
    if dof > 0 and chi2 > dof:
        cov = cov * (chi2 / dof)
    return coef, cov, chi2, dof


def error_bound(coef: np.ndarray, cov: np.ndarray, powers: tuple[int, ...], dt: float,
                sigmas: float, relative: bool = True) -> tuple[float, float]:
    """e = sum_{p > 0} c_p dt^p of a :func:`power_fit` (powers[0] = 0), divided by c_0 when
    ``relative``, and its standard error by the linearised covariance; returns
    (e, |e| + sigmas x sigma_e)."""
    X0 = coef[0] if relative else 1.0
    shift = sum(c * dt ** q for c, q in zip(coef[1:], powers[1:], strict=True))
    e = shift / X0
    grad = np.array([-shift / X0 ** 2 if relative else 0.0]
                    + [dt ** q / X0 for q in powers[1:]])
    sigma = math.sqrt(float(grad @ cov @ grad))
    return e, abs(e) + sigmas * sigma


def largest_accurate_step(coef: np.ndarray, cov: np.ndarray, powers: tuple[int, ...],
                          low: float, high: float, sigmas: float, target: float,
                          relative: bool = True) -> float | None:
    """The largest dt in [low, high] (400 points) whose :func:`error_bound` and every smaller
    one's stay within ``target``; None when the smallest does not."""
    largest = None
    for h in np.linspace(low, high, 400):
        if error_bound(coef, cov, powers, h, sigmas, relative)[1] > target:
            break
        largest = float(h)
    return largest


class MDBathStep(Group):
    name = "md_bath_step"
    title = "Ring MD: the bath splitting's error against dt_bath, sampled at three points"

    ESTIMATORS = (("T_pre", "T, end of flight (the state)"),
                  ("T_sym", "T, symmetric point (the snapshots)"),
                  ("T_flight", "T, flight average"),
                  ("K_pre", "kurtosis, end of flight"), ("K_sym", "kurtosis, symmetric point"))
    FIRST = (0, 1, 2)
    EVEN = (0, 2, 4)

    def _spec(self, n, length, case, dt, q, replica, t_scale=1.0):
        c = self.case
        t_end = q["t_end"] * t_scale
        return seeded({"kind": "md_bath", "n": n, "length": length, "r": case["r"],
                       "tau": case["tau"], "dt_bath": dt, "snapshot": c["snapshot"],
                       "t_end": t_end, "t_equil": q["t_equil"], "replica": replica,
                       "cost": n * t_end / dt / 4e8})

    def _cases(self):
        c = self.case
        q = self.size(c)
        out = []
        for case in q.get("cases", c["cases"]):
            fractions = q.get("fractions", case.get("fractions", c["fractions"]))
            t_ref = reference_time(c["n"] / c["length"], case["r"], case["tau"], 1.0)
            dts = [f * t_ref for f in fractions]
            runs = [[self._spec(c["n"], c["length"], case, dt, q, s, case.get("t_scale", 1.0))
                     for s in range(q["seeds"])] for dt in dts]
            out.append((case, t_ref, dts, runs))
        return out

    def _reference(self):
        c = self.case
        ref = dict(c["reference"], **self.size(c)["reference"])
        default = default_bath_step(ref["n"], ref["length"], ref["r"], ref["tau"], 1.0)
        steps = [ref["dt_bath"], *ref["compare"], *ref.get("scan", []), default]
        runs = [[self._spec(ref["n"], ref["length"], ref, dt, ref, s)
                 for s in range(ref["seeds"])] for dt in steps]
        return ref, steps, runs

    def specs(self):
        cases = [r_ for *_x, runs in self._cases() for per_dt in runs for r_ in per_dt]
        return cases + [r_ for per_dt in self._reference()[2] for r_ in per_dt]

    @staticmethod
    def _pooled(outs: list[dict], key: str) -> tuple[float, float]:
        """The mean over seeds and its error from the runs' blocking errors."""
        return (float(np.mean([o[key] for o in outs])),
                float(np.sqrt(sum(o[key + "_err"] ** 2 for o in outs)) / len(outs)))

    def _case_rows(self, case, t_ref, dts, runs, res, ax):
        c, g = self.case, self.name
        label = f"tau={case['tau']:g} r={case['r']}"
        rows = []
        dt = np.array(dts)
        default = default_bath_step(c["n"], c["length"], case["r"], case["tau"], 1.0)
        first = dt <= c["first_order_max"] * t_ref * (1 + 1e-9)
        fits = {}
        for key, what in self.ESTIMATORS:
            outs = [[self.get(res, r_) for r_ in per_dt] for per_dt in runs]
            y, e = (np.array(v) for v in zip(*(self._pooled(os_, key) for os_ in outs),
                                               strict=True))
            coef, cov, chi2, dof = power_fit(dt[first], y[first], e[first], self.FIRST)
            err = np.sqrt(np.diag(cov))
            ax.errorbar(dt / t_ref, (y - coef[0]) / coef[0], yerr=e / coef[0], fmt="o-",
                        ms=3, label=what)
            c1, dc1 = coef[1] / coef[0], err[1] / coef[0]
            symmetric = key.endswith("_sym")
            tol = c["sigmas"] * dc1 if symmetric else None
            extra = ""
            if key == "T_pre":
                at_old = float(np.polyval(coef[::-1], c["old_default_dt"]) / coef[0] - 1)
                extra = (f"; at the old default dt_bath = {c['old_default_dt']:g} this T is "
                         f"{100 * at_old:+.2f} %")
            rows.append(row(g, f"bath step {label} {key} first order",
                            f"c1 / X0 of {what} (per unit dt_bath)", 0.0 if symmetric
                            else None, "a symmetric splitting: O(dt^2)" if symmetric else "",
                            c1, dc1, tol, "within" if symmetric else "info",
                            f"fit X0 + c1 dt + c2 dt^2 over dt_bath <= "
                            f"{c['first_order_max']:g} t_ref (t_ref = {t_ref:.4g}): X0 = "
                            f"{coef[0]:.5g} ± {err[0]:.2g}, chi^2/dof = {chi2:.1f}/{dof}"
                            + extra,
                            tolerance_parts={"sigmas": c["sigmas"], "uncertainty": dc1}
                            if symmetric else {},
                            inputs={"dt_bath": dts, "t_ref": t_ref, "values": y.tolist(),
                                    "errors": e.tolist(), "coefficients": coef.tolist(),
                                    "coefficient_errors": err.tolist(), "chi2": chi2,
                                    "dof": dof}))
            fits[key] = (y, e)
        for key in ("T_sym", "K_sym"):
            y, e = fits[key]
            coef, cov, chi2, dof = power_fit(dt, y, e, self.EVEN)
            err_def, bound = error_bound(coef, cov, self.EVEN, default, c["bound_sigmas"])
            largest = largest_accurate_step(coef, cov, self.EVEN, dt[0], dt[-1],
                                            c["bound_sigmas"], c["target"])
            name = "T" if key == "T_sym" else "kurtosis"
            rows.append(row(g, f"bath step {label} {name} at the default step",
                            f"|e| + {c['bound_sigmas']:g} sigma_e of the symmetric-point "
                            f"{name}'s splitting error e / X0 at the default dt_bath = "
                            f"{default:.4g} ({default / t_ref:.3g} t_ref)", c["target"],
                            "the target (md_bath.toml)", bound, None, 0.0, "below",
                            f"e = {100 * err_def:+.3f} %; fit X0 + c2 dt^2 + c4 dt^4 over "
                            f"dt_bath = {[round(d, 5) for d in dts]}: X0 = {coef[0]:.5g}, "
                            f"c2 / X0 = {coef[1] / coef[0]:.3g}, chi^2/dof = "
                            f"{chi2:.1f}/{dof}",
                            inputs={"dt_bath": dts, "default_dt": default, "t_ref": t_ref,
                                    "error": err_def, "coefficients": coef.tolist(),
                                    "covariance": cov.tolist(), "chi2": chi2, "dof": dof}))
            rows.append(row(g, f"bath step {label} {name}: largest accurate step",
                            f"largest dt_bath / t_ref with the symmetric-point {name}'s "
                            f"bound within {100 * c['target']:g} % (and every smaller step)",
                            None, "", None if largest is None else largest / t_ref, None,
                            None, "info", f"the default takes {BATH_STEP_FRACTION:g} t_ref "
                            f"(rounded down to 1/k); t_ref = {t_ref:.4g}",
                            inputs={"largest_dt": largest, "t_ref": t_ref}))
        outs = [[self.get(res, r_) for r_ in per_dt] for per_dt in runs]
        near = int(np.argmin(np.abs(np.log(dt / default))))
        # positions (the same at every point of the step): d2 is first order in dt (the pairs
        # closer than g dt_bath meet no kick between their collisions)
        y, e = (np.array(v) for v in zip(*(self._pooled(os_, "d2") for os_ in outs),
                                           strict=True))
        coef, cov, chi2, dof = power_fit(dt[first], y[first], e[first], self.FIRST)
        ax.errorbar(dt / t_ref, (y - coef[0]) / coef[0], yerr=e / coef[0], fmt="s--", ms=3,
                    color="0.3", label="d2 (positions)")
        d2_step = d2_bath_step(c["n"], c["length"], case["r"], case["tau"], 1.0)
        shift, bound = error_bound(coef, cov, self.FIRST, d2_step, c["bound_sigmas"],
                                   relative=False)
        at_default = error_bound(coef, cov, self.FIRST, default, 0.0, relative=False)[0]
        largest = largest_accurate_step(coef, cov, self.FIRST, dt[0], dt[first][-1],
                                        c["bound_sigmas"], c["d2_target"], relative=False)
        rows.append(row(g, f"bath step {label} d2 at the d2 step",
                        f"|e| + {c['bound_sigmas']:g} sigma_e of d2's splitting error e (d2 "
                        f"absolute) at the d2 step dt_bath = {d2_step:.4g} "
                        f"({d2_step / t_ref:.3g} t_ref)", c["d2_target"],
                        "the target (md_bath.toml)", bound, None, 0.0, "below",
                        f"e = {shift:+.4f}; at the default step {default:.4g}: "
                        f"{at_default:+.4f}; fit X0 + c1 dt + c2 dt^2 over dt_bath <= "
                        f"{c['first_order_max']:g} t_ref: d2(0) = {coef[0]:.4f}, c1 = "
                        f"{coef[1]:.3g} ± {math.sqrt(cov[1][1]):.2g}, chi^2/dof = "
                        f"{chi2:.1f}/{dof}; d2 = " + ", ".join(f"{v:.4f}" for v in y)
                        + f" at dt_bath / t_ref = {[round(d / t_ref, 4) for d in dts]}; the "
                        "largest accurate step: " + ("none" if largest is None else
                                                     f"{largest / t_ref:.3g} t_ref"),
                        inputs={"dt_bath": dts, "values": y.tolist(), "errors": e.tolist(),
                                "coefficients": coef.tolist(), "covariance": cov.tolist(),
                                "largest_dt": largest, "t_ref": t_ref}))
        y, e = (np.array(v) for v in zip(*(self._pooled(os_, "S") for os_ in outs),
                                           strict=True))
        rows.append(row(g, f"bath step {label} S at the default step",
                        "S(k = 2 pi / (100 spacings)) at the scan's step nearest the default "
                        "minus at its smallest", None, "", float(y[near] - y[0]),
                        float(math.hypot(e[near], e[0])), None, "info", "S = "
                        + ", ".join(f"{v:.3g} ± {u:.2g}" for v, u in zip(y, e, strict=True))
                        + f" at dt_bath / t_ref = {[round(d / t_ref, 4) for d in dts]}",
                        inputs={"dt_bath": dts, "values": y.tolist(), "errors": e.tolist()}))
        for key, what in self.ORDER_ROWS:
            rows.append(self._order_row(key, what, outs, dt, first, default, t_ref, label))
        res_y, res_e = (np.array(v) for v in zip(
            *(self._pooled(os_, "residual") for os_ in outs), strict=True))
        rows.append(row(g, f"bath step {label} energy balance",
                        "W / [(T_F - 2E) / tau] - 1, E the flight average, at the scan's step "
                        "nearest the default", None, "", float(res_y[near]),
                        float(res_e[near]), None, "info", "at dt_bath / t_ref = "
                        + ", ".join(f"{d / t_ref:.3g}: {100 * v:+.2f} % ± {100 * u:.2f}"
                                    for d, v, u in zip(dts, res_y, res_e, strict=True)),
                        inputs={"dt_bath": dts, "values": res_y.tolist(),
                                "errors": res_e.tolist()}))
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(default / t_ref, color="0.6", lw=0.8, ls="--")
        ax.axvline(d2_step / t_ref, color="0.6", lw=0.8, ls=":")
        ax.set_xscale("log")
        ax.set_xlabel("dt_bath / t_ref")
        ax.set_title(label, fontsize=9)
        return rows

    #: observables whose order in dt_bath and error at the default get one row per case: the
    #: resolved collision rate is checked (md_bath.toml's rate_target), the rest are info
    ORDER_ROWS = (("rate_resolved", "the resolved collision rate (approach speed above "
                   "grazing_speed)"),
                  ("rate", "the rate of all collisions (grazing ones included)"),
                  ("pairs_001", "the pair excess below 0.01 spacing"),
                  ("pairs_01", "the pair excess below 0.1 spacing"),
                  ("alpha", "the box exponent alpha"))

    def _order_row(self, key, what, outs, dt, first, default, t_ref, label):
        """One observable's first-order fit X0 + c1 dt + c2 dt^2 over the first-order range:
        its relative error e / X0 at the default step, as the bound |e| + k sigma_e (checked
        against rate_target for the resolved collision rate, info otherwise), with c1 / X0
        (the order: 1 where c1 differs from 0 by more than ``sigmas`` errors)."""
        c, g = self.case, self.name
        y, e = (np.array(v) for v in zip(*(self._pooled(os_, key) for os_ in outs),
                                           strict=True))
        coef, cov, chi2, dof = power_fit(dt[first], y[first], e[first], self.FIRST)
        err_def, bound = error_bound(coef, cov, self.FIRST, default, c["bound_sigmas"])
        c1, dc1 = coef[1] / coef[0], math.sqrt(cov[1][1]) / abs(coef[0])
        order = "first order" if abs(c1) > c["sigmas"] * dc1 else \
            f"no first-order term within {c['sigmas']:g} sigma"
        checked = key == "rate_resolved"
        return row(g, f"bath step {label} {key} at the default step",
                   f"|e| + {c['bound_sigmas']:g} sigma_e of {what}: its error e / X0 at the "
                   f"default dt_bath = {default:.4g} ({default / t_ref:.3g} t_ref)",
                   c["rate_target"] if checked else None,
                   "the target (md_bath.toml)" if checked else "", bound, None,
                   0.0 if checked else None, "below" if checked else "info",
                   f"e = {100 * err_def:+.2f} %; {order}: c1 / X0 = {c1:.3g} ± {dc1:.2g} per "
                   f"unit dt_bath; fit over dt_bath <= {c['first_order_max']:g} t_ref: X0 = "
                   f"{coef[0]:.5g}, chi^2/dof = {chi2:.1f}/{dof}; values "
                   + ", ".join(f"{v:.4g} ± {u:.2g}" for v, u in zip(y, e, strict=True))
                   + f" at dt_bath / t_ref = {[round(d / t_ref, 4) for d in dt]}",
                   inputs={"dt_bath": dt.tolist(), "values": y.tolist(), "errors": e.tolist(),
                           "coefficients": coef.tolist(), "covariance": cov.tolist(),
                           "error": err_def, "chi2": chi2, "dof": dof})

    def _reference_rows(self, res):
        c, g = self.case, self.name
        ref, steps, runs = self._reference()
        label = f"N={ref['n']} tau={ref['tau']:g} r={ref['r']}"
        bad = self.missing(res, [r_ for per_dt in runs for r_ in per_dt])
        if bad is not None:
            return [self.failed_row(f"bath step reference {label}", "", bad, res)]
        outs = [[self.get(res, r_) for r_ in per_dt] for per_dt in runs]
        rows = []
        rate = [float(np.mean([o["collisions_per_s"] for o in os_])) for os_ in outs]
        scan = ref.get("scan", [])
        for j, dt in enumerate(steps[1:], start=1):
            which = "the default" if j == len(steps) - 1 else "scan" if dt in scan \
                else "the old default"
            rule = "info" if which == "scan" else "within"
            for key, name in (("T_sym", "T"), ("K_sym", "kurtosis"), ("d2", "d2"),
                              ("S", "S(k)")):
                X, dX = self._pooled(outs[j], key)
                R, dR = self._pooled(outs[0], key)
                err = math.hypot(dX, dR)
                rows.append(row(g, f"bath step {label} {name} at dt_bath={dt:g} ({which})",
                                f"symmetric-point {name}" if key[1:2] == "_" else
                                f"{name} (positions)" if key == "d2" else
                                f"{name} (k = 2 pi / (100 spacings))",
                                R, f"dt_bath = {steps[0]:g}, "
                                "the same estimator", X, err,
                                c["sigmas"] * err if rule != "info" else None, rule,
                                f"{100 * (X / R - 1):+.3f} % ± {100 * err / R:.3f} %; "
                                f"{ref['seeds']} seeds of t = {ref['t_end']:g} each; "
                                f"collisions/s {rate[j]:.3g} against {rate[0]:.3g} "
                                "(runs sharing the machine; timed alone in the performance "
                                "group)", tolerance_parts={"sigmas": c["sigmas"],
                                                           "uncertainty": err}
                                if rule != "info" else {},
                                inputs={"dt_bath": steps, "collisions_per_s": rate}))
            rows.extend(self._reference_rate_rows(label, ref, steps, outs, j, which))
        return rows

    def _reference_rate_rows(self, label, ref, steps, outs, j, which):
        """At one step of the reference scan: the resolved collision rate's relative error
        against the smallest step, as the bound |e| + k sigma (checked against rate_target
        at the default and the old default), and, as info, the rate of all collisions, the
        grazing fraction, the close-pair excess, the box exponent and the simulated time
        per wall second."""
        c, g = self.case, self.name
        dt = steps[j]
        rows = []
        for key, name in (("rate_resolved", "resolved collision rate"),
                          ("rate", "rate of all collisions"), ("grazing", "grazing fraction"),
                          ("pairs_001", "pair excess below 0.01 spacing"),
                          ("pairs_01", "pair excess below 0.1 spacing"),
                          ("alpha", "box exponent alpha")):
            if key == "grazing":
                X, dX = float(np.mean([o[key] for o in outs[j]])), 0.0
                R, dR = float(np.mean([o[key] for o in outs[0]])), 0.0
            else:
                X, dX = self._pooled(outs[j], key)
                R, dR = self._pooled(outs[0], key)
            e = X / R - 1.0
            de = math.hypot(dX / R, X * dR / R ** 2)
            checked = key == "rate_resolved" and which != "scan"
            bound = abs(e) + c["bound_sigmas"] * de
            rows.append(row(g, f"bath step {label} {name} at dt_bath={dt:g} ({which})",
                            f"|e| + {c['bound_sigmas']:g} sigma of the {name}'s relative "
                            f"error e against dt_bath = {steps[0]:g}" if checked else
                            f"{name}, relative to dt_bath = {steps[0]:g}",
                            c["rate_target"] if checked else None,
                            "the target (md_bath.toml)" if checked else "",
                            bound if checked else e, None if checked else de,
                            0.0 if checked else None, "below" if checked else "info",
                            f"{X:.4g} ± {dX:.2g} against {R:.4g} ± {dR:.2g}: e = "
                            f"{100 * e:+.2f} % ± {100 * de:.2f} %; {ref['seeds']} seeds of "
                            f"t = {ref['t_end']:g} each",
                            inputs={"dt_bath": steps, "value": X, "error": dX,
                                    "reference": R, "reference_error": dR}))
        speed = [float(np.median([o["simulated_time_per_s"] for o in os_])) for os_ in outs]
        rows.append(row(g, f"bath step {label} simulated time per second at dt_bath={dt:g} "
                        f"({which})", f"simulated time per wall second, ratio to dt_bath = "
                        f"{steps[0]:g}", None, "", speed[j] / speed[0], None, None, "info",
                        f"{speed[j]:.4g} against {speed[0]:.4g} (runs sharing the machine; "
                        "timed alone in the performance group)",
                        inputs={"dt_bath": steps, "simulated_time_per_s": speed}))
        return rows

    def rows(self, res, figdir):
        rows = []
        cases = self._cases()
        fig, axes = plt.subplots(2, (len(cases) + 1) // 2, figsize=(2.6 * len(cases), 6.4),
                                 squeeze=False)
        flat = axes.ravel()
        for ax, (case, t_ref, dts, runs) in zip(flat, cases, strict=False):
            label = f"bath step tau={case['tau']:g} r={case['r']}"
            # a step at which a run collapsed (the collapse guard stopped it) is a result,
            # not a failure: it leaves the fits and is reported
            collapsed = [d for d, per_dt in zip(dts, runs, strict=True)
                         if any(self.collapsed(res, r_) for r_ in per_dt)]
            kept = [(d, per_dt) for d, per_dt in zip(dts, runs, strict=True)
                    if d not in collapsed]
            bad = self.missing(res, [r_ for _d, per_dt in kept for r_ in per_dt])
            if bad is not None:
                rows.append(self.failed_row(label, "", bad, res))
                continue
            rows.extend(self._case_rows(case, t_ref, [d for d, _p in kept],
                                        [p for _d, p in kept], res, ax))
            rows.append(row(self.name, f"{label} collapse", "bath steps at which a run "
                            "collapsed (more than max_collisions collisions in one step)",
                            None, "", len(collapsed), None, None, "info",
                            "none" if not collapsed else "dt_bath / t_ref = " + ", ".join(
                                f"{d / t_ref:.3g}" for d in collapsed) + " (left out of the "
                            "fits): the longer the flight without noise, the closer the "
                            "ring comes to inelastic collapse",
                            inputs={"collapsed_dt_bath": collapsed}))
        for ax in flat[len(cases):]:
            ax.set_visible(False)
        flat[0].set_ylabel("X(dt) / X0 - 1")
        flat[0].legend(frameon=False, fontsize=6)
        fig.tight_layout()
        rows.extend(self._reference_rows(res))
        return rows, [_save(fig, figdir, "md_bath_step.png")]


GROUPS = [PaperD2, VelocityDistribution, Boxes, EnergyBalance, ThermodynamicLimit, DSMC2D,
          KineticDSMC, DensityWave, MDvsKinetic, Cooling, LinearModes, Fluctuations,
          MDBathStep, HCSInstability, Performance]
