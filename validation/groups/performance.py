"""Report group ``performance``: speeds as ratios to the baseline loops timed in the same
run."""

from __future__ import annotations

import math
import statistics

from .base import Group, row


def half_range(values) -> float:
    """Half the range of repeated measurements over their median (0 for fewer than two):
    the within-run spread of a timing."""
    values = [float(v) for v in values if v is not None]
    if len(values) < 2:
        return 0.0
    return (max(values) - min(values)) / (2.0 * statistics.median(values))


def combined(*spreads: float) -> float:
    return math.sqrt(sum(x * x for x in spreads))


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

    def checked(self, name: str, quantity: str, target: float, source: str, measured: float,
                rule: str, comparison: str, within: float, key: str,
                inputs: dict | None = None) -> dict:
        """A timing checked against its target with a margin from the machine's noise: the
        relative spread sigma is the larger of the row's within-run spread (``within``: half
        the range of its repeats) and the run-to-run spread measured for it on the reference
        machines (performance.toml [spread], ``key``); the rule passes unless the measured
        value misses the target by more than [spread] sigmas x sigma x target."""
        spread = self.case["spread"]
        run_to_run = spread[key]
        sigma = max(within, run_to_run)
        k = spread["sigmas"]
        margin = k * sigma * target
        return row(self.name, name, quantity, target, source, measured, sigma * measured,
                   -margin, rule, comparison + f"; spread: within the run {100 * within:.1f} %, "
                   f"run to run {100 * run_to_run:.1f} % (performance.toml); sigma = "
                   f"{100 * sigma:.1f} %, margin {k:g} sigma = {margin:.3g}",
                   tolerance_parts={"spread_sigmas": k, "relative_spread": sigma,
                                    "within_run_spread": within,
                                    "run_to_run_spread": run_to_run},
                   inputs=inputs)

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
        before, after = out.get("baseline_before", {}), out.get("baseline_after", {})

        def drift(key: str) -> float:
            """The baseline's change between its timings before and after the benchmarks."""
            if key not in before or key not in after:
                return 0.0
            return abs(before[key] / after[key] - 1.0) / 2.0

        ratios = (
            ("collision kernel nv=256", "pair updates per stream update",
             c256["pair_updates_per_s"], stream, t["collision_pairs_per_stream_update"],
             "kinetic", c256.get("pair_updates_per_s_all", []), "stream_updates_per_s",
             "collision"),
            ("ring MD N=200 (event engine)", "collisions per dependent chain step",
             ring200["collisions_per_s"], chain, t["ring_collisions_per_chain_step"],
             "particles", ring200.get("collisions_per_s_all", []), "chain_steps_per_s",
             "ring_engine"),
            ("DSMC 1D N=2000", "particle steps per stream update",
             d1["particle_steps_per_s"], stream, t["dsmc_1d_steps_per_stream_update"],
             "particles", d1.get("particle_steps_per_s_all", []), "stream_updates_per_s",
             "dsmc_1d"),
            ("DSMC mean field N=2000", "particle steps per stream update",
             dh["particle_steps_per_s"], stream, t["dsmc_homogeneous_steps_per_stream_update"],
             "particles", dh.get("particle_steps_per_s_all", []), "stream_updates_per_s",
             "dsmc_homogeneous"))
        for name, quantity, rate, baseline, target, pkg, reps, base_key, key in ratios:
            rows.append(self.checked(
                name, quantity, target, "target (performance.toml)", rate / baseline, "above",
                f"{pkg}: {rate:.3g}/s (median of {len(reps)}) against the baseline's "
                f"{baseline:.3g}/s, one core of {cpu}",
                combined(half_range(reps), drift(base_key)), key,
                inputs={"rate": rate, "baseline": baseline, "repeats": reps}))
        engine = {r["N"]: r["ns_per_collision"] for r in out["ring"] if "engine" in r["case"]}
        engine_reps = {r["N"]: r.get("collisions_per_s_all", []) for r in out["ring"]
                       if "engine" in r["case"]}
        growth = engine[20000] / engine[200]
        bound = t["ring_growth_factor"] * math.log(20000) / math.log(200)
        rows.append(self.checked(
            "ring MD per-collision cost N=20000 / N=200", "ratio", bound,
            f"{t['ring_growth_factor']:g} x the log N growth", growth, "below",
            "event engine, the same run", combined(half_range(engine_reps[200]),
                                                   half_range(engine_reps[20000])),
            "ring_growth", inputs={"ns_per_collision": engine}))
        st = out["kinetic_steady"]
        rows.append(self.checked(
            "steady state nv=256: Newton against time stepping", "speedup (wall time ratio)",
            t["newton_speedup_over_time_stepping"], "target (performance.toml)",
            st["speedup"], "above", f"Newton {st['newton_wall_s'] * 1e3:.1f} ms (median of "
            f"{len(st.get('newton_wall_s_all', []))}), time stepping "
            f"{st['timestep_wall_s']:.2f} s to the same state (difference "
            f"{st['max_rel_difference']:.1e})", half_range(st.get("newton_wall_s_all", [])),
            "newton_speedup"))
        if "kinetic_modes" in out:
            md = out["kinetic_modes"]
            work = md["wall_s"] * stream
            rows.append(self.checked(
                f"linear modes nv=256, {md['n_k']} k", "wall time x stream rate (the work in "
                "baseline updates)", t["modes_wall_s"] * t["stream_reference"],
                f"{t['modes_wall_s']:g} s on the reference host", work, "below",
                f"kinetic: {md['wall_s']:.2f} s (median of {len(md.get('wall_s_all', []))}) "
                f"on {cpu} (2 cores, LAPACK's own threads)",
                combined(half_range(md.get("wall_s_all", [])), drift("stream_updates_per_s")),
                "modes_work", inputs={"wall_s": md["wall_s"]}))
        if "kinetic_walls" in out:
            w = out["kinetic_walls"]
            work = w["newton_wall_s"] * stream
            rows.append(self.checked(
                f"walls model L=5 steady state, default grid ({w['nx']}, {w['nv']})",
                "wall time x stream rate (the work in baseline updates)",
                t["walls_steady_wall_s"] * t["stream_reference"],
                f"{t['walls_steady_wall_s']:g} s on the reference host", work, "below",
                f"kinetic: direct solve to a residual of 1e-8, median "
                f"{w['newton_wall_s']:.2f} s of 3 (" + ", ".join(
                    f"{x:.2f}" for x in w["newton_wall_s_all"]) + f") on {cpu} (2 cores), "
                f"{w['newton_iterations']} iterations",
                combined(half_range(w["newton_wall_s_all"]), drift("stream_updates_per_s")),
                "walls_work", inputs={"wall_s": w["newton_wall_s"]}))
            rows.append(row(g, "stepping between walls against the ring, same grid",
                            "wall time per unit simulated time, walls / ring", None, "",
                            w["walls_over_ring"], None, None, "info",
                            f"{w['walls_wall_s_per_unit_time']:.3g} s against "
                            f"{w['ring_wall_s_per_unit_time']:.3g} s per unit time, split step "
                            f"{w['split_step']:.3g} (medians of 3, alternated)"))
        for a in out.get("transport_auto", []):
            w, e = a["wall_s"], a["errors"]

            def errs(transport: str, e: dict = e) -> str:
                return ", ".join(f"{f} {v:.2e}" for f, v in e[transport].items())

            ws = a["wall_s_all"]
            auto_reps = [x / min(ws["explicit"][i], ws["shift"][i])
                         for i, x in enumerate(ws["auto"])]
            rows.append(self.checked(
                f"transport auto, {a['case']} (nx=512, nv=128, rtol={a['rtol']:g})",
                "wall time against the better transport at equal accuracy",
                t["auto_transport_over_better"], "target (performance.toml)",
                a["auto_over_better"], "below",
                f"auto chose {a['chosen']} ({a['choice']['reason']}); medians of "
                f"{len(a['wall_s_all']['auto'])}: explicit {w['explicit']:.1f} s, shift "
                f"{w['shift']:.1f} s, auto {w['auto']:.1f} s; errors against the converged "
                f"run: explicit {errs('explicit')}; shift {errs('shift')}; at equal accuracy: "
                f"{', '.join(a['admissible'])}; auto's records "
                + ("equal" if a["auto_equals_chosen"] else "DIFFER FROM") +
                f" the {a['chosen']} run's", half_range(auto_reps), "transport_auto",
                inputs={"wall_s": w, "errors": e}))
        if "ring_baseline" in out:
            rows.extend(self._baseline_rows(out["ring_baseline"], t, cpu))
        bath = out.get("ring_bath_default", [])
        for n in sorted({b["N"] for b in bath}):
            old, new = (next(b for b in bath if b["N"] == n and b["default"] is d
                             and (d or b["dt_bath"] == 0.02)) for d in (False, True))
            ratio = new["simulated_time_per_s"] / old["simulated_time_per_s"]
            checked = n == t["bath_default_N"]

            def rates(b: dict) -> str:
                return (f"dt_bath = {b['dt_bath']:g} ({b.get('bath_substeps', 1)} "
                        f"sub-steps): {b['simulated_time_per_s']:.4g} "
                        f"simulated time/s ({b['collisions_per_s']:.3g} collisions/s), "
                        f"resolved collision rate {b['collision_rate_resolved']:.4f} ± "
                        f"{b['collision_rate_resolved_err']:.4f} (all collisions "
                        f"{b['collision_rate_per_particle']:.4f} ± "
                        f"{b['collision_rate_per_particle_err']:.4f}), T = {b['T']:.4f} ± "
                        f"{b['T_err']:.4f}, kurtosis {b['K']:.3f} ± {b['K_err']:.3f}" + (
                            f", d2 {b['d2']:.3f} ± {b['d2_err']:.3f}" if "d2" in b else ""))
            paired = [a_ / b_ for a_, b_ in zip(new.get("simulated_time_per_s_all", []),
                                                old.get("simulated_time_per_s_all", []),
                                                strict=True)]
            text = (f"{rates(new)}; {rates(old)}; collisions/s ratio "
                    f"{new['collisions_per_s'] / old['collisions_per_s']:.3g} (t = "
                    f"{new['t']:g} per chain from one state, in alternated segments; the "
                    "accuracy checks are md_bath_step's)")
            if checked:
                rows.append(self.checked(
                    f"ring MD N={n} tau=100 r=0.6: default bath step against 0.02",
                    "simulated time per wall second, ratio (the same run)",
                    t["bath_default_speedup"], "target (performance.toml)", ratio, "above",
                    text, half_range(paired), "bath_default", inputs={"old": old, "new": new}))
            else:
                rows.append(row(
                    g, f"ring MD N={n} tau=100 r=0.6: default bath step against 0.02",
                    "simulated time per wall second, ratio (the same run)", None, "", ratio,
                    half_range(paired) * ratio if paired else None, None, "info", text,
                    inputs={"old": old, "new": new}))
            glob = next((b for b in bath if b["N"] == n and not b["default"]
                         and b["dt_bath"] == new["dt_bath"]), None)
            if glob is not None:
                rows.append(row(
                    g, f"ring MD N={n} tau=100 r=0.6: global step at the default dt_bath "
                    "against 0.02", "simulated time per wall second, ratio (the same run)",
                    None, "", glob["simulated_time_per_s"] / old["simulated_time_per_s"],
                    None, None, "info", f"{rates(glob)} (every particle kicked every "
                    "dt_bath: first order in it for d2 and the collision rates)",
                    inputs={"old": old, "global": glob}))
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

    def _baseline_rows(self, b: dict, t: dict, cpu: str) -> list[dict]:
        """The ring MD against its stored baseline commit: the wall time ratio and whether the
        events are the same (validation.bench_particles.bench_ring_baseline)."""
        g, name = self.name, f"ring MD against {b['commit']}, the same events"
        if not b["available"]:
            return [row(g, name, "wall time ratio", None, "", None, None, None, "info",
                        f"not measured: {b['reason']}")]
        w = b["wall_s_all"]
        case = " ".join(b["args"][1:])
        ev = b["events"]
        differ = sum(ev["current"][k] != ev["baseline"][k] for k in ev["current"])
        return [
            self.checked(
                f"{name}: wall time", "wall_s, current / baseline (median of the ratios in "
                "alternated pairs)", t["ring_md_over_baseline"], "target (performance.toml)",
                b["ratio"], "below",
                f"{case} (current: --bath-substeps 1); medians {b['wall_s']['current']:.3f} s "
                f"against {b['wall_s']['baseline']:.3f} s over {len(w['current'])} pairs "
                f"on {cpu}", half_range([c_ / b_ for c_, b_ in zip(w["current"], w["baseline"],
                                                                   strict=True)]),
                "ring_baseline", inputs={"wall_s_all": w}),
            row(g, f"{name}: events", "observables that differ (collisions, energy, "
                "kurtosis)", 0.0, "bit-identical events", float(differ), None, 0.0, "within",
                f"current {ev['current']}; baseline {ev['baseline']}", inputs=ev),
        ]
