"""Report group ``walls``: the kinetic solver between walls against the exact elastic
solutions, against 1D DSMC with the same walls, the walls model's E(N) in kinetic theory beside
the MD's, and the Pasini-Cordero clustering threshold (validation/cases/walls.toml)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from .base import Group, _save, plt, row, seeded

#: the kinetic runs' velocity range, in thermal speeds of the hottest wall (the emitted flux
#: beyond it: exp(-12.5) = 4e-6 of the wall's)
VMAX_SPEEDS = 5.0


def _boundary(case: dict) -> dict:
    return {k: case.get(k) for k in ("left", "right", "left_temperature", "right_temperature")}


def _t_max(case: dict) -> float:
    return max(t for t in (case.get("left_temperature"), case.get("right_temperature"))
               if t is not None)


class Walls(Group):
    name = "walls"
    title = "Walls: the kinetic solver between walls against exact solutions, DSMC and MD"

    # ----------------------------------------------------------------------- the specs
    def _kinetic(self, case: dict, nx: int, nv: int, tol: float, bins: int,
                 companions: bool = True, method: str = "newton", **extra) -> dict:
        return {"kind": "kinetic_walls", "boundary": _boundary(case), "r": case["r"],
                "length": case["length"], "vmax": VMAX_SPEEDS * math.sqrt(_t_max(case)),
                "nx": nx, "nv": nv, "bins": bins, "steady_tol": tol, "method": method,
                "companions": companions, "cost": nx * nv ** 2 / 2e5 * case["length"],
                **extra}

    def _dsmc(self, case: dict, n: int, t_end: float, t_equil: float) -> dict:
        c = self.case["dsmc"]
        return seeded({"kind": "dsmc_walls", "boundary": _boundary(case), "r": case["r"],
                       "length": case["length"], "n": n, "l": c["l"], "dt": c["dt"],
                       "t_end": t_end, "t_equil": t_equil, "bins": c["bins"],
                       "v_range": VMAX_SPEEDS * math.sqrt(_t_max(case)),
                       "cost": n * t_end / c["dt"] / 2e7})

    def _exact_spec(self) -> dict:
        e = self.case["exact"]
        return {"kind": "kinetic_walls_exact", **{k: e[k] for k in (
            "T_L", "T_R", "length", "nx", "nv", "vmax", "t_end", "tau_bath", "bath_length")},
            "cost": 20.0}

    def _stepping_specs(self) -> tuple[dict, dict]:
        s = dict(self.case["exact"]["stepping"], **self.size(self.case["exact"])["stepping"])
        case = {"left": "specular", "right": "thermal", "right_temperature": 1.0, "r": s["r"],
                "length": s["length"]}
        step = self._kinetic(case, s["nx"], s["nv"], s["steady_tol"], 8, companions=False,
                             method="stepping", interval=s["interval"], t_max=s["t_max"])
        newton = self._kinetic(case, s["nx"], s["nv"], 1e-10, 8, companions=False)
        return step, newton

    def _dsmc_cases(self) -> list[tuple[dict, dict, dict]]:
        c = self.case["dsmc"]
        q = self.size(c)
        k = q["kinetic"]
        return [(case, self._kinetic(case, k["nx"], k["nv"], c["steady_tol"], c["bins"]),
                 self._dsmc(case, q["n"], q["t_end"], q["t_equil"]))
                for case in (c["cases"][i] for i in q["cases"])]

    def _limit_specs(self) -> list[tuple[int, dict]]:
        c = self.case["limit"]
        q = self.size(c)
        out = []
        for n in q["n"]:
            case = {"left": "specular", "right": "thermal", "right_temperature": 1.0,
                    "r": c["r"], "length": float(n)}
            extra = {"max_iter": q["max_iter"]} if "max_iter" in q else {}
            out.append((n, self._kinetic(case, q["nx"], q["nv"], c["steady_tol"], 8,
                                         **extra)))
        return out

    def _md_limit_specs(self) -> dict:
        """The paper group's walls MD runs (the same specs: stored once), by N."""
        from .paper import ThermodynamicLimit

        paper = tomllib.loads((Path(__file__).parents[1] / "cases" / "paper.toml").read_text())
        group = ThermodynamicLimit(paper, self.mode)
        walls = group._specs()[1]
        delta = paper["thermodynamic_limit"]["walls_delta"][0]
        return {"group": group, "specs": walls[delta],
                "r": paper["thermodynamic_limit"]["walls_r"]}

    def _pc_specs(self) -> dict:
        c = self.case["pasini_cordero"]
        q = self.size(c)
        out: dict = {m: [] for m in q["methods"]}
        for delta in q.get("deltas", c["deltas"]):
            case = {"left": "thermal", "left_temperature": 1.0 - delta, "right": "thermal",
                    "right_temperature": 1.0 + delta, "r": c["r"], "length": c["length"]}
            if "kinetic" in out:
                out["kinetic"].append((delta, self._kinetic(case, q["nx"], q["nv"],
                                                            c["steady_tol"], c["bins"],
                                                            companions=False,
                                                            max_iter=q.get("max_iter",
                                                                           c["max_iter"]))))
            if "dsmc" in out:
                spec = self._dsmc(case, q["n_dsmc"], q["t_end"], q["t_equil"])
                spec["bins"] = c["bins"]
                out["dsmc"].append((delta, seeded({k: v for k, v in spec.items()
                                                   if k != "seed"})))
            if "md" in out:
                out["md"].append((delta, seeded({
                    "kind": "walls_md", "boundary": _boundary(case), "r": c["r"],
                    "n": int(c["length"]), "length": c["length"], "t_end": q["md_t_end"],
                    "t_equil": 0.1 * q["md_t_end"], "bins": c["bins"],
                    "v_range": VMAX_SPEEDS * math.sqrt(1.0 + delta),
                    "cost": q["md_t_end"] / 2e4})))
        return out

    def _figure_specs(self) -> tuple[dict, dict, dict, dict | None]:
        f = self.size(self.case["figure"])
        c = self.case["dsmc"]
        case = c["cases"][f["case"]]
        q = self.size(c)
        k = q["kinetic"]
        kin = self._kinetic(case, k["nx"], k["nv"], c["steady_tol"], c["bins"])
        ds = self._dsmc(case, q["n"], q["t_end"], q["t_equil"])
        md = None
        if f["md"]:
            n = int(round(case["length"]))
            md = seeded({"kind": "walls_md", "boundary": _boundary(case), "r": case["r"],
                         "n": n, "length": float(n), "t_end": self.case["figure"]["md_t_end"],
                         "t_equil": 0.1 * self.case["figure"]["md_t_end"],
                         "bins": c["bins"], "v_range": VMAX_SPEEDS * math.sqrt(_t_max(case)),
                         "cost": 5.0})
        return case, kin, ds, md

    def specs(self) -> list[dict]:
        out = [self._exact_spec(), *self._stepping_specs()]
        for _case, kin, ds in self._dsmc_cases():
            out += [kin, ds]
        out += [s for _n, s in self._limit_specs()]
        out += [s for specs in self._md_limit_specs()["specs"].values() for s in specs]
        out += [s for pairs in self._pc_specs().values() for _d, s in pairs]
        _case, kin, ds, md = self._figure_specs()
        out += [kin, ds] + ([md] if md is not None else [])
        return out

    # ----------------------------------------------------------------------- the rows
    def rows(self, res, figdir):
        rows, figs = [], []
        rows += self._exact_rows(res)
        rows += self._dsmc_rows(res)
        limit_rows, fig = self._limit_rows(res, figdir)
        rows += limit_rows
        figs += [fig] if fig else []
        pc_rows, fig = self._pc_rows(res, figdir)
        rows += pc_rows
        figs += [fig] if fig else []
        figs += self._figures(res, figdir)
        return rows, figs

    def _exact_rows(self, res) -> list[dict]:
        e = self.case["exact"]
        spec = self._exact_spec()
        out = self.get(res, spec)
        if out is None:
            return [self.failed_row("exact elastic states", "", spec, res)]
        coarse, fine = out["two_thermal"]
        n = np.asarray(fine["n"])
        T, Tc = np.mean(fine["T"]), np.mean(coarse["T"])
        T_exact = math.sqrt(e["T_L"] * e["T_R"])
        q_exact = -math.sqrt(2 / math.pi) * T_exact * (math.sqrt(e["T_R"]) - math.sqrt(e["T_L"]))
        q, qc = np.mean(fine["q"]), np.mean(coarse["q"])
        where = f"r = 1, thermal walls at {e['T_L']:g} and {e['T_R']:g}, nv = {fine['nv']}"
        rows = [
            row(self.name, "collisionless state: n uniform", "max n / min n - 1 (x cells)",
                0.0, "exact: Q = 0 at r = 1", float(np.ptp(n) / n.mean()), None,
                e["roundoff"], "within", where,
                tolerance_parts={"roundoff": e["roundoff"]}),
            row(self.name, "collisionless state: T = sqrt(T_L T_R)", "mean over x of T",
                T_exact, "exact: right movers at T_L, left movers at T_R, equal fluxes", T,
                abs(T - Tc), abs(T - Tc), "within",
                f"{where}; tolerance: the difference from nv = {coarse['nv']} (an upper bound "
                f"of the grid error at order 2; that run: {Tc:.6g})",
                tolerance_parts={"grid_error": abs(T - Tc)},
                inputs={"T_max_minus_min": float(np.ptp(fine["T"]))}),
            row(self.name, "collisionless state: heat flux", "q / q_exact - 1", 0.0,
                "q = -n sqrt(2/pi) sqrt(T_L T_R) (sqrt(T_R) - sqrt(T_L))", q / q_exact - 1,
                abs(q - qc) / abs(q_exact), abs(q - qc) / abs(q_exact), "within",
                f"{where}; q uniform to {np.ptp(fine['q']):.2g}",
                tolerance_parts={"grid_error": abs(q - qc) / abs(q_exact)}),
            row(self.name, "one thermal wall: the wall's Maxwellian",
                "max |P - n M_Tw| / max P", 0.0, "exact: r = 1, specular + thermal wall",
                out["one_thermal"]["max_dev"], None, e["roundoff"], "within",
                f"T_w = {out['one_thermal']['T_w']:g}, from a lumpy start",
                tolerance_parts={"roundoff": e["roundoff"]}),
            row(self.name, "bath between specular walls: the bath's state",
                "max |P - P_bath| / max P", 0.0, "exact: r = 1, the bath's null vector",
                out["bath_specular"]["max_dev"], None, 10 * e["roundoff"], "within",
                f"tau = {e['tau_bath']:g}, L = {e['bath_length']:g}, from a lumpy start (120 "
                "tau)", tolerance_parts={"roundoff": 10 * e["roundoff"]}),
            row(self.name, "mass with every pair of walls", "max |N(t) / N(0) - 1|", 0.0,
                "conservation (both transports, r = 0.7, the bath)", out["mass_worst"], None,
                e["mass_tol"], "within", "specular-specular, specular-thermal, "
                "thermal-specular, thermal-thermal; explicit and shift; positive",
                tolerance_parts={"mass_tol": e["mass_tol"]}),
            row(self.name, "shift transport: walls do not limit the step",
                "vmax h / dx of the split steps taken", e["min_cfl"], "issue: a CFL >= 5",
                out["cfl_taken"], None, 0.0, "above",
                "r = 1 between thermal walls, one split step per record"),
        ]
        step_spec, newton_spec = self._stepping_specs()
        a, b = self.get(res, step_spec), self.get(res, newton_spec)
        if a is None or b is None:
            rows.append(self.failed_row("stepping against the direct solve", "E",
                                        step_spec if a is None else newton_spec, res))
            return rows
        a, b = a["run"], b["run"]
        st = a["steady"]
        E = b["energy"]
        step_err = (st["step_error"] or {}).get("energy", math.nan)
        distance = (st["distance"] or math.nan) * E
        direct = b["steady"]["residual"] * (st["relaxation_time"] or math.nan) * E
        tol = step_err + distance + direct
        rows.append(row(self.name, "steady state: stepping against the direct solve",
                        "E_stepping - E_newton", 0.0, "kinetic.spatial.newton (residual "
                        f"{b['steady']['residual']:.1g})", a["energy"] - E, step_err, tol,
                        "within", f"walls model r = {step_spec['r']:g}, L = "
                        f"{step_spec['length']:g}, ({step_spec['nx']}, {step_spec['nv']}); "
                        f"two phases, final split step {st['step']:.3g}",
                        tolerance_parts={"step_error": step_err, "distance": distance,
                                         "direct_solve": direct}))
        return rows

    @staticmethod
    def _errors(kin: dict) -> dict:
        """The kinetic grid error of every compared quantity (x + v companions)."""
        run, fv, co = kin["run"], kin["fine_v"], kin["coarse"]
        out = {}
        for key in ("energy", "dissipation"):
            out[key] = abs(run[key] - fv[key]) + abs(fv[key] - co[key])
        heat = [k["wall_heat_left"] + k["wall_heat_right"] for k in (run, fv, co)]
        out["heat"] = abs(heat[0] - heat[1]) + abs(heat[1] - heat[2])
        for key in ("n", "T"):
            a, b, c = (np.asarray(k["bins"][key]) for k in (run, fv, co))
            out[key] = np.abs(a - b) + np.abs(b - c)
        return out

    def _dsmc_rows(self, res) -> list[dict]:
        c = self.case["dsmc"]
        k = c["sigmas"]
        rows = []
        for case, kin_spec, ds_spec in self._dsmc_cases():
            kin, ds = self.get(res, kin_spec), self.get(res, ds_spec)
            if kin is None or ds is None:
                rows.append(self.failed_row(f"{case['name']}: E", "E",
                                            kin_spec if kin is None else ds_spec, res))
                continue
            err = self._errors(kin)
            run = kin["run"]
            note = (f"kinetic ({kin_spec['nx']}, {kin_spec['nv']}), vmax = "
                    f"{kin_spec['vmax']:.3g}; DSMC N = {ds_spec['n']}, t = "
                    f"{ds_spec['t_equil']:g}..{ds_spec['t_end']:g}")
            if run["unresolved_x"] is not None:
                note += (f"; the kinetic peak is narrower than 3 cells of v for x in "
                         f"[{run['unresolved_x'][0]:.3g}, {run['unresolved_x'][1]:.3g}]")
            for label, kq, dq, dse, gk in (
                    ("E", run["energy"], ds["energy"], ds["energy_err"], err["energy"]),
                    ("W", run["dissipation"], ds["dissipation"], ds["dissipation_err"],
                     err["dissipation"]),
                    ("wall heat", run["wall_heat_left"] + run["wall_heat_right"],
                     ds["injection"], ds["injection_err"], err["heat"])):
                rows.append(row(self.name, f"{case['name']}: {label}",
                                f"{label} per particle (DSMC - kinetic)", kq, "kinetic steady "
                                "state (direct solve)", dq, dse, k * dse + gk, "within", note,
                                tolerance_parts={"sigmas": k, "uncertainty": dse,
                                                 "kinetic_grid_error": gk}))
            for label, key in (("n(x)", "n"), ("T(x)", "T")):
                kq = np.asarray(run["bins"][key])
                dq, dse = np.asarray(ds[key]), np.asarray(ds[f"{key}_err"])
                allowed = k * dse + err[key]
                j = int(np.argmax(np.abs(dq - kq) / allowed))
                rows.append(row(self.name, f"{case['name']}: {label}, worst bin",
                                f"{label} in bin {j + 1} of {len(kq)}", float(kq[j]),
                                "kinetic steady state (direct solve)", float(dq[j]),
                                float(dse[j]), float(allowed[j]), "within",
                                f"{note}; worst |diff| / tol = "
                                f"{float(np.abs(dq[j] - kq[j]) / allowed[j]):.2f}",
                                tolerance_parts={"sigmas": k, "uncertainty": float(dse[j]),
                                                 "kinetic_grid_error": float(err[key][j])},
                                inputs={"kinetic": kq.tolist(), "dsmc": dq.tolist(),
                                        "dsmc_err": dse.tolist()}))
        return rows

    def _limit_rows(self, res, figdir) -> tuple[list[dict], str | None]:
        c = self.case["limit"]
        rows = []
        points = []
        for n, spec in self._limit_specs():
            kin = self.get(res, spec)
            if kin is None:
                rows.append(self.failed_row(f"walls model N={n}: kinetic E", "E", spec, res))
                continue
            err = self._errors(kin)
            run = kin["run"]
            converged = all(kin[k]["steady"]["reached"] for k in ("run", "fine_v", "coarse"))
            resolved = run["thermal_width_cells"] >= c["min_thermal_cells"] and converged
            # Richardson (order 2, measured in the tests and the companions) from nv/2
            rich = run["energy"] + (run["energy"] - kin["fine_v"]["energy"]) / 3.0
            points.append((n, run["energy"], err["energy"], run["dissipation"], resolved))
            rows.append(row(self.name, f"walls model N={n}: kinetic E", "E per particle",
                            None, "", run["energy"], err["energy"], None, "info",
                            f"L = {n} mean free paths, r = {c['r']:g}, ({spec['nx']}, "
                            f"{spec['nv']}); W = {run['dissipation']:.4g}; Richardson from nv/2: "
                            f"E = {rich:.5g}; coldest cell's thermal width "
                            f"{run['thermal_width_cells']:.3g} cells of v" +
                            ("" if resolved else " (the v grid does not resolve the cold layer" +
                             ("" if converged else "; the direct solve stopped short") +
                             ": not fitted)"),
                            inputs={"W": run["dissipation"], "resolved": resolved,
                                    "richardson": rich}))
        md = self._md_limit_specs()
        md_points = []
        for n, specs in md["specs"].items():
            e = md["group"]._walls_energy(res, specs)
            if e is not None:
                md_points.append((n, e[0], e[1]))
        fit = [(n, E, dE) for n, E, dE, _W, ok in points if ok]
        md_c = None
        if len(md_points) >= 3:
            n_md, E_md, dE_md = (np.array(a, dtype=float) for a in zip(*md_points, strict=True))
            coef, cov = np.polyfit(n_md, np.log(E_md), 1, w=E_md / dE_md, cov="unscaled")
            md_c = (-coef[0], math.sqrt(cov[0, 0]))
        if len(fit) >= 3:
            n_k, E_k, dE_k = (np.array(a, dtype=float) for a in zip(*fit, strict=True))
            coef, cov = np.polyfit(n_k, np.log(E_k), 1, w=E_k / np.maximum(dE_k, 1e-300),
                                   cov="unscaled")
            ck, dck = -coef[0], math.sqrt(cov[0, 0])
            chi2 = float(np.sum(((np.log(E_k) - np.polyval(coef, n_k)) * E_k / dE_k) ** 2))
            dof = len(n_k) - 2
            local = np.diff(-np.log(E_k)) / np.diff(n_k)
            rows.append(row(self.name, "walls model: kinetic c in E(N) ~ exp(-cN)",
                            "c of the fit ln E = a - c N", md_c[0] if md_c else None,
                            "walls MD (paper_thermo_limit runs)", ck, dck, None, "info",
                            f"kinetic N = {', '.join(str(int(x)) for x in n_k)} (resolved); "
                            f"reduced chi^2 {chi2 / max(dof, 1):.3g} with the grid errors; "
                            f"local c between neighbours: " +
                            ", ".join(f"{x:.3g}" for x in local) +
                            (f"; MD c = {md_c[0]:.3f} +- {md_c[1]:.3f}" if md_c else ""),
                            inputs={"N": n_k.tolist(), "E": E_k.tolist(),
                                    "E_err": dE_k.tolist(), "reduced_chi2": chi2 / max(dof, 1),
                                    "local_c": local.tolist()}))
        else:
            c_two = None
            if len(fit) == 2:
                (n0, E0, _d0), (n1, E1, _d1) = fit
                c_two = math.log(E0 / E1) / (n1 - n0)
            rows.append(row(self.name, "walls model: kinetic c in E(N) ~ exp(-cN)",
                            "c between the resolved N", md_c[0] if md_c else None,
                            "walls MD (paper_thermo_limit runs)", c_two, None, None, "info",
                            f"{len(fit)} resolved N: no fit, no test of the form" +
                            (f"; MD c = {md_c[0]:.3f} +- {md_c[1]:.3f}" if md_c else "")))
        if not points:
            return rows, None
        fig, ax = plt.subplots(figsize=(5.5, 3.8))
        n_all = np.array([p[0] for p in points], dtype=float)
        ax.errorbar(n_all, [p[1] for p in points], yerr=[p[2] for p in points], fmt="o-",
                    label="kinetic (molecular chaos)")
        bad = [p for p in points if not p[4]]
        if bad:
            ax.plot([p[0] for p in bad], [p[1] for p in bad], "x", ms=10, color="k",
                    label="kinetic, cold layer unresolved")
        if md_points:
            ax.errorbar([p[0] for p in md_points], [p[1] for p in md_points],
                        yerr=[p[2] for p in md_points], fmt="s--", label="walls MD")
        ax.set_yscale("log")
        ax.set_xlabel("N = L / mean free path")
        ax.set_ylabel("<E> per particle")
        ax.legend(frameon=False, fontsize=8)
        fig.tight_layout()
        return rows, _save(fig, figdir, "walls_limit.png")

    @staticmethod
    def _has_cluster(n: np.ndarray, err: np.ndarray | None) -> bool:
        """An interior density maximum above both wall bins by more than 3 standard errors
        (particles) or 1e-3 of the mean (kinetic)."""
        interior = int(np.argmax(n[1:-1])) + 1
        margin = 3.0 * err[interior] if err is not None else 1e-3 * float(n.mean())
        return bool(n[interior] > max(n[0], n[-1]) + margin)

    def _pc_rows(self, res, figdir) -> tuple[list[dict], str | None]:
        c = self.case["pasini_cordero"]
        rows = []
        fig, ax = plt.subplots(figsize=(5.5, 3.8))
        drew = False
        for method, pairs in self._pc_specs().items():
            flags, deltas = [], []
            for delta, spec in pairs:
                out = self.get(res, spec)
                if out is None:
                    break
                if method == "kinetic":
                    if not out["run"]["steady"]["reached"]:
                        out = None                    # not a steady state: no verdict on it
                        break
                    n, err = np.asarray(out["run"]["bins"]["n"]), None
                else:
                    n, err = np.asarray(out["n"]), np.asarray(out["n_err"])
                flags.append(self._has_cluster(n, err))
                deltas.append(delta)
                x = (np.arange(n.size) + 0.5) / n.size
                ax.plot(x, n / n.mean(), "-" if method == "kinetic" else ":",
                        label=f"{method}, Delta = {delta:g}" if method == "kinetic" or
                        delta == pairs[0][0] else None)
                drew = True
            if len(flags) < len(pairs):
                failed = self.failed_row(f"Pasini-Cordero threshold ({method})", "Delta*",
                                         pairs[len(flags)][1], res)
                if self.get(res, pairs[len(flags)][1]) is not None:   # ran, did not converge
                    failed = row(self.name, f"Pasini-Cordero threshold ({method})",
                                 "Delta*", None, "", None, None, None, "info",
                                 f"the direct solve did not converge at Delta = "
                                 f"{pairs[len(flags)][0]:g} (a cold wall's narrow emission "
                                 "on this v grid): no threshold")
                rows.append(failed)
                continue
            below = [d for d, f in zip(deltas, flags, strict=True) if f]
            above = [d for d, f in zip(deltas, flags, strict=True) if not f]
            if below and above and max(below) < min(above):
                text = f"{max(below):g} < Delta* <= {min(above):g}"
                value = 0.5 * (max(below) + min(above))
            elif not above:
                text, value = f"a cluster at every Delta up to {max(deltas):g}", None
            elif not below:
                text, value = f"no cluster at any Delta from {min(deltas):g}", None
            else:
                text, value = "not monotone in Delta", None
            rows.append(row(self.name, f"Pasini-Cordero threshold ({method})",
                            "Delta* = (T_R - T_L) / (T_R + T_L) above which no cluster forms",
                            None, "Pasini and Cordero, PRE 63, 041302 (2001)", value, None, None,
                            "info", f"{text}; r = {c['r']:g}, L = N = {c['length']:g}; cluster: "
                            f"an interior density maximum above both wall bins ({c['bins']} "
                            "bins) by 3 standard errors (particles) or 1e-3 (kinetic)",
                            inputs={"deltas": deltas, "cluster": flags}))
        if not drew:
            plt.close(fig)
            return rows, None
        ax.set_xlabel("x / L")
        ax.set_ylabel("n(x) / mean n")
        ax.set_title("two thermal walls at 1 - Delta and 1 + Delta")
        ax.legend(frameon=False, fontsize=7)
        fig.tight_layout()
        return rows, _save(fig, figdir, "walls_pasini_cordero.png")

    def _figures(self, res, figdir) -> list[str]:
        case, kin_spec, ds_spec, md_spec = self._figure_specs()
        kin, ds = self.get(res, kin_spec), self.get(res, ds_spec)
        if kin is None or ds is None:
            return []
        md = self.get(res, md_spec) if md_spec is not None else None
        run = kin["run"]
        bins = len(run["bins"]["n"])
        xb = (np.arange(bins) + 0.5) / bins * case["length"]
        err = self._errors(kin)
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
        for ax, key, label in ((axes[0], "n", "n(x) / mean n"), (axes[1], "T", "T(x)")):
            x = np.asarray(run["x"])
            ax.plot(x, run["density" if key == "n" else "temperature"], "-", lw=1,
                    label="kinetic (cells)")
            ax.errorbar(xb, run["bins"][key], yerr=err[key], fmt="o", ms=4,
                        label="kinetic (bins, grid error)")
            ax.errorbar(xb, ds[key], yerr=3 * np.asarray(ds[f"{key}_err"]), fmt="s", ms=3,
                        label=f"DSMC, N = {ds_spec['n']} (3 se)")
            if md is not None:
                ax.errorbar(xb, md[key], yerr=3 * np.asarray(md[f"{key}_err"]), fmt="^", ms=3,
                            label=f"walls MD, N = {md_spec['n']}")
            ax.set_xlabel("x")
            ax.set_ylabel(label)
        axes[0].legend(frameon=False, fontsize=8)
        fig.suptitle(case["name"])
        fig.tight_layout()
        names = [_save(fig, figdir, "walls_profiles.png")]
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
        v = np.asarray(run["v"])
        dx_bin = case["length"] / bins
        for ax, side, P in zip(axes, ("left", "right"), run["P_wall"], strict=True):
            P = np.asarray(P)
            ax.semilogy(v, P / (P.sum() * (v[1] - v[0])), "-", label="kinetic, wall cell")
            h = ds[f"pv_{side}"]
            ax.semilogy(h["centres"], np.maximum(h["density"], 1e-12), "o", ms=3,
                        label=f"DSMC, first bin ({dx_bin:.3g} wide)")
            if md is not None:
                h = md[f"pv_{side}"]
                ax.semilogy(h["centres"], np.maximum(h["density"], 1e-12), "^", ms=3,
                            label="walls MD, first bin")
            ax.set_xlabel("v")
            ax.set_title(f"P(v) at the {'x = 0' if side == 'left' else 'x = L'} wall "
                         f"({case[side]})")
        axes[0].set_ylabel("P(x_wall, v) / n")
        axes[0].set_ylim(1e-6, None)
        axes[0].legend(frameon=False, fontsize=8)
        fig.tight_layout()
        names.append(_save(fig, figdir, "walls_pv.png"))
        return names
