"""Report group ``linear_modes``: linearised kinetic theory, its exact spectrum, the
phase-space solver, DSMC and MD."""

from __future__ import annotations

import math

import numpy as np

from .base import Group, _save, plt, row, seeded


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
        from kinetic.linear.modes import kramers_eigenvalues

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
