"""Report group ``kinetic_vs_dsmc``: the homogeneous kinetic solver against homogeneous
DSMC."""

from __future__ import annotations

import math

import numpy as np

from ..tasks import TAIL_SIGMAS
from .base import Group, _save, plt, row, seeded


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
