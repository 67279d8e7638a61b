"""Report groups ``kinetic_vs_spatial_dsmc`` (the phase-space solver against spatial DSMC:
density waves) and ``md_vs_kinetic`` (ring MD against the kinetic theory and the 1D DSMC of
the same ring)."""

from __future__ import annotations

import math

import numpy as np

from .base import Group, _save, plt, row, seeded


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
