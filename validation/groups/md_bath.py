"""Report group ``md_bath_step``: the ring MD's bath step, every observable's order in the
step and its error at the default."""

from __future__ import annotations

import math

import numpy as np

from particles.models import (
    BATH_STEP_FRACTION,
    d2_bath_step,
    default_bath_step,
    default_bath_substeps,
    reference_time,
)

from .base import Group, _save, plt, row, seeded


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

    def _spec(self, n, length, case, dt, q, replica, t_scale=1.0, substeps=1):
        c = self.case
        t_end = q["t_end"] * t_scale
        spec = {"kind": "md_bath", "n": n, "length": length, "r": case["r"],
                "tau": case["tau"], "dt_bath": dt, "snapshot": c["snapshot"],
                "t_end": t_end, "t_equil": q["t_equil"], "replica": replica,
                "cost": n * t_end / dt / 4e8}
        if substeps != 1:       # the global step's specs (and their stored runs) keep no key
            spec["bath_substeps"] = substeps
        return seeded(spec)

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
            # the default bath itself: the default step with its default sub-steps (version 5)
            default = default_bath_step(c["n"], c["length"], case["r"], case["tau"], 1.0)
            substeps = default_bath_substeps(default, c["n"], c["length"], case["r"],
                                             case["tau"], 1.0)
            defaults = [self._spec(c["n"], c["length"], case, default, q, s,
                                   case.get("t_scale", 1.0), substeps=substeps)
                        for s in range(q["seeds"])]
            out.append((case, t_ref, dts, runs, defaults))
        return out

    def _reference(self):
        c = self.case
        ref = dict(c["reference"], **self.size(c)["reference"])
        default = default_bath_step(ref["n"], ref["length"], ref["r"], ref["tau"], 1.0)
        # (dt_bath, sub-steps, which): the smallest step first, the default (with its
        # default sub-steps, the multirate bath) last
        substeps = default_bath_substeps(default, ref["n"], ref["length"], ref["r"],
                                         ref["tau"], 1.0)
        steps = [(ref["dt_bath"], 1, "reference"),
                 *((d, 1, "the old default") for d in ref["compare"]),
                 *((d, 1, "scan") for d in ref.get("scan", [])),
                 *([(default, 1, "global step")] if substeps > 1 else []),
                 (default, substeps, "the default")]
        runs = [[self._spec(ref["n"], ref["length"], ref, dt, ref, s, substeps=m)
                 for s in range(ref["seeds"])] for dt, m, _w in steps]
        return ref, steps, runs

    def specs(self):
        cases = [r_ for *_x, runs, defaults in self._cases()
                 for per_dt in [*runs, defaults] for r_ in per_dt]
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
            sigma = (bound - abs(err_def)) / c["bound_sigmas"]
            rows.append(self.bound_row(row(g, f"bath step {label} {name} at the default step",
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
                                    "covariance": cov.tolist(), "chi2": chi2, "dof": dof}),
                sigma, c["bound_sigmas"], c["decide_sigmas"]))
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
        sigma = (bound - abs(shift)) / c["bound_sigmas"]
        rows.append(self.bound_row(row(g, f"bath step {label} d2 at the d2 step",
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
                                "largest_dt": largest, "t_ref": t_ref}),
            sigma, c["bound_sigmas"], c["decide_sigmas"]))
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

    #: observables whose order in dt_bath and whose error at the default dt_bath get one info
    #: row per case (the global step there; the default bath itself is in _default_rows)
    ORDER_ROWS = (("rate_resolved", "the resolved collision rate (approach speed above "
                   "grazing_speed)"),
                  ("rate", "the rate of all collisions (grazing ones included)"),
                  ("pairs_001", "the pair excess below 0.01 spacing"),
                  ("pairs_01", "the pair excess below 0.1 spacing"),
                  ("alpha", "the box exponent alpha"))

    def _order_row(self, key, what, outs, dt, first, default, t_ref, label):
        """One observable's first-order fit X0 + c1 dt + c2 dt^2 over the first-order range of
        the global step: its relative error e / X0 at the default dt_bath, as the bound
        |e| + k sigma_e, with c1 / X0 (the order: 1 where c1 differs from 0 by more than
        ``sigmas`` errors). Info: the default bath takes sub-steps at that dt_bath (version
        5; it was checked against rate_target for the resolved rate in versions 3-4)."""
        c, g = self.case, self.name
        y, e = (np.array(v) for v in zip(*(self._pooled(os_, key) for os_ in outs),
                                           strict=True))
        coef, cov, chi2, dof = power_fit(dt[first], y[first], e[first], self.FIRST)
        err_def, bound = error_bound(coef, cov, self.FIRST, default, c["bound_sigmas"])
        c1, dc1 = coef[1] / coef[0], math.sqrt(cov[1][1]) / abs(coef[0])
        order = "first order" if abs(c1) > c["sigmas"] * dc1 else \
            f"no first-order term within {c['sigmas']:g} sigma"
        sigma = (bound - abs(err_def)) / c["bound_sigmas"]
        return self.bound_row(row(
            g, f"bath step {label} {key}, global step at the default dt_bath",
            f"|e| + {c['bound_sigmas']:g} sigma_e of {what}: the global step's error e / X0 "
            f"at the default dt_bath = {default:.4g} ({default / t_ref:.3g} t_ref)", None, "",
            bound, None, None, "info",
            f"e = {100 * err_def:+.2f} %; {order}: c1 / X0 = {c1:.3g} ± {dc1:.2g} per "
            f"unit dt_bath; fit over dt_bath <= {c['first_order_max']:g} t_ref: X0 = "
            f"{coef[0]:.5g}, chi^2/dof = {chi2:.1f}/{dof}; values "
            + ", ".join(f"{v:.4g} ± {u:.2g}" for v, u in zip(y, e, strict=True))
            + f" at dt_bath / t_ref = {[round(float(d) / t_ref, 4) for d in dt]}",
            inputs={"dt_bath": dt.tolist(), "values": y.tolist(), "errors": e.tolist(),
                    "coefficients": coef.tolist(), "covariance": cov.tolist(),
                    "error": err_def, "chi2": chi2, "dof": dof}),
            sigma, c["bound_sigmas"], c["decide_sigmas"])

    #: the default bath's observables checked against the dt -> 0 limit of the global step's
    #: scan (rate_target): the others are info
    DEFAULT_ROWS = (("rate_resolved", "the resolved collision rate", True),
                    ("rate", "the rate of all collisions", False),
                    ("T_sym", "T at the symmetric point", False),
                    ("K_sym", "the kurtosis at the symmetric point", False))

    def _default_rows(self, case, t_ref, dts, runs, defaults, res):
        """The default bath (the default dt_bath with its default sub-steps) against X0, the
        dt -> 0 limit of the global step's first-order fit over the same case: e = X / X0 - 1
        as the bound |e| + k sigma (sigma from the runs' and the fit's errors), the resolved
        collision rate checked against rate_target."""
        c, g = self.case, self.name
        label = f"tau={case['tau']:g} r={case['r']}"
        dt = np.array(dts)
        first = dt <= c["first_order_max"] * t_ref * (1 + 1e-9)
        outs = [[self.get(res, r_) for r_ in per_dt] for per_dt in runs]
        mine = [self.get(res, r_) for r_ in defaults]
        spec = defaults[0]
        substeps = spec.get("bath_substeps", 1)
        rows = []
        for key, what, checked in self.DEFAULT_ROWS:
            y, e = (np.array(v) for v in zip(*(self._pooled(os_, key) for os_ in outs),
                                               strict=True))
            coef, cov, chi2, dof = power_fit(dt[first], y[first], e[first], self.FIRST)
            X0, dX0 = float(coef[0]), math.sqrt(float(cov[0][0]))
            X, dX = self._pooled(mine, key)
            err = X / X0 - 1.0
            sigma = math.hypot(dX / X0, X * dX0 / X0 ** 2)
            bound = abs(err) + c["bound_sigmas"] * sigma
            rows.append(self.bound_row(row(
                g, f"bath step {label} {key} of the default bath",
                f"|e| + {c['bound_sigmas']:g} sigma of {what}: the default bath's (dt_bath = "
                f"{spec['dt_bath']:.4g}, {substeps} sub-steps) relative error e against the "
                "global step's dt -> 0 limit X0" if checked else
                f"{what}: the default bath's relative error e against X0",
                c["rate_target"] if checked else None,
                "the target (md_bath.toml)" if checked else "",
                bound if checked else err, sigma, 0.0 if checked else None,
                "below" if checked else "info",
                f"{X:.5g} ± {dX:.2g} against X0 = {X0:.5g} ± {dX0:.2g}: e = {100 * err:+.2f} % "
                f"± {100 * sigma:.2f} %; X0 from the fit X0 + c1 dt + c2 dt^2 over the global "
                f"step's dt_bath <= {c['first_order_max']:g} t_ref (chi^2/dof = "
                f"{chi2:.1f}/{dof})",
                inputs={"value": X, "error": dX, "X0": X0, "X0_error": dX0,
                        "dt_bath": spec["dt_bath"], "bath_substeps": substeps}),
                sigma, c["bound_sigmas"], c["decide_sigmas"]))
        return rows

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
        dts = [dt for dt, _m, _w in steps]
        for j, (dt, substeps, which) in enumerate(steps[1:], start=1):
            if substeps > 1:
                which = f"{which}, {substeps} sub-steps"
            rule = "info" if which in ("scan", "global step") else "within"
            for key, name in (("T_sym", "T"), ("K_sym", "kurtosis"), ("d2", "d2"),
                              ("S", "S(k)")):
                X, dX = self._pooled(outs[j], key)
                R, dR = self._pooled(outs[0], key)
                err = math.hypot(dX, dR)
                rows.append(row(g, f"bath step {label} {name} at dt_bath={dt:g} ({which})",
                                f"symmetric-point {name}" if key[1:2] == "_" else
                                f"{name} (positions)" if key == "d2" else
                                f"{name} (k = 2 pi / (100 spacings))",
                                R, f"dt_bath = {dts[0]:g}, "
                                "the same estimator", X, err,
                                c["sigmas"] * err if rule != "info" else None, rule,
                                f"{100 * (X / R - 1):+.3f} % ± {100 * err / R:.3f} %; "
                                f"{ref['seeds']} seeds of t = {ref['t_end']:g} each; "
                                f"collisions/s {rate[j]:.3g} against {rate[0]:.3g} "
                                "(runs sharing the machine; timed alone in the performance "
                                "group)", tolerance_parts={"sigmas": c["sigmas"],
                                                           "uncertainty": err}
                                if rule != "info" else {},
                                inputs={"dt_bath": dts, "collisions_per_s": rate}))
            rows.extend(self._reference_rate_rows(label, ref, steps, outs, j, which))
        return rows

    def _reference_rate_rows(self, label, ref, steps, outs, j, which):
        """At one step of the reference scan: the resolved collision rate's relative error
        against the smallest step, as the bound |e| + k sigma (checked against rate_target
        at the default and the old default), and, as info, the rate of all collisions, the
        grazing fraction, the close-pair excess, the box exponent and the simulated time
        per wall second."""
        c, g = self.case, self.name
        dts = [d for d, _m, _w in steps]
        dt = dts[j]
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
            # checked: the resolved rate at the default and the old default; the rate of
            # all collisions at the default (version 4)
            checked = (key == "rate_resolved" and which not in ("scan", "global step")) or (
                key == "rate" and which.startswith("the default"))
            bound = abs(e) + c["bound_sigmas"] * de
            rows.append(self.bound_row(row(g, f"bath step {label} {name} at dt_bath={dt:g} "
                                           f"({which})",
                            f"|e| + {c['bound_sigmas']:g} sigma of the {name}'s relative "
                            f"error e against dt_bath = {dts[0]:g}" if checked else
                            f"{name}, relative to dt_bath = {dts[0]:g}",
                            c["rate_target"] if checked else None,
                            "the target (md_bath.toml)" if checked else "",
                            bound if checked else e, None if checked else de,
                            0.0 if checked else None, "below" if checked else "info",
                            f"{X:.4g} ± {dX:.2g} against {R:.4g} ± {dR:.2g}: e = "
                            f"{100 * e:+.2f} % ± {100 * de:.2f} %; {ref['seeds']} seeds of "
                            f"t = {ref['t_end']:g} each",
                            inputs={"dt_bath": dts, "value": X, "error": dX,
                                    "reference": R, "reference_error": dR}),
                de, c["bound_sigmas"], c["decide_sigmas"]))
        speed = [float(np.median([o["simulated_time_per_s"] for o in os_])) for os_ in outs]
        rows.append(row(g, f"bath step {label} simulated time per second at dt_bath={dt:g} "
                        f"({which})", f"simulated time per wall second, ratio to dt_bath = "
                        f"{dts[0]:g}", None, "", speed[j] / speed[0], None, None, "info",
                        f"{speed[j]:.4g} against {speed[0]:.4g} (runs sharing the machine; "
                        "timed alone in the performance group)",
                        inputs={"dt_bath": dts, "simulated_time_per_s": speed}))
        return rows

    def rows(self, res, figdir):
        rows = []
        cases = self._cases()
        fig, axes = plt.subplots(2, (len(cases) + 1) // 2, figsize=(2.6 * len(cases), 6.4),
                                 squeeze=False)
        flat = axes.ravel()
        for ax, (case, t_ref, dts, runs, defaults) in zip(flat, cases, strict=False):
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
            bad = self.missing(res, defaults)
            if bad is not None:
                rows.append(self.failed_row(f"{label} the default bath", "", bad, res))
            else:
                rows.extend(self._default_rows(case, t_ref, [d for d, _p in kept],
                                               [p for _d, p in kept], defaults, res))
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
