"""Command line: ``particles ring|walls|dsmc`` (a thin layer over the models).

Bad input exits with status 2 and one line on stderr, before anything is written; a runaway
collision count (inelastic collapse) exits with status 3 and a one-line message.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from .models import (
    MODELS,
    CollapseError,
    DSMCParameters,
    ParticleParameterError,
    RingParameters,
    WallsParameters,
)


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def parse_args(self, args=None, namespace=None):  # type: ignore[override]
        # argparse drops a "--" value (``--window=--`` gives []): refuse it as a value
        for token in (sys.argv[1:] if args is None else args):
            if isinstance(token, str) and token.startswith("--") and token.endswith("=--"):
                raise UsageError(f"argument {token.split('=')[0]}: '--' is not a valid value")
        return super().parse_args(args, namespace)

    def error(self, message: str) -> None:
        raise UsageError(message)


def _f(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _i(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="particles", description="Particle codes for the driven inelastic gas "
                 "of Puglisi et al., PRL 81, 3848 (1998): ring MD, walls model, DSMC.")
    sub = ap.add_subparsers(dest="model", required=True, parser_class=_Parser)
    for name, hlp in (("ring", "event-driven MD on the ring with the Langevin bath"),
                      ("walls", "Du-Li-Kadanoff walls model (elastic or thermal wall at 0, "
                                "thermal wall at L)"),
                      ("dsmc", "the paper's Bird-like DSMC (1D ring, homogeneous, 2D)")):
        s = sub.add_parser(name, help=hlp)
        s.add_argument("--n", type=_i, default=200, help="number of particles (>= 2)")
        s.add_argument("--length", type=_f, default=200.0, help="system size L > 0")
        s.add_argument("--r", type=_f, default=0.7, help="restitution coefficient (0, 1]")
        s.add_argument("--tf", type=_f, default=1.0,
                       help="bath temperature T_F (walls: thermal-wall temperature)")
        s.add_argument("--t-end", type=_f, default=None, help="final time")
        s.add_argument("--t-equil", type=_f, default=None,
                       help="transient excluded from the averages")
        s.add_argument("--sample", type=_f, default=1.0, help="record interval")
        s.add_argument("--snapshot", type=_f, default=10.0, help="x, v snapshot interval")
        s.add_argument("--seed", type=_i, default=0, help="random seed (>= 0)")
        s.add_argument("--out", default=f"particles-{name}.h5", help="HDF5 output")
        s.add_argument("--resume", action="store_true",
                       help="continue the run stored in --out to --t-end")
        s.add_argument("--checkpoint", type=_f, default=None,
                       help="checkpoint interval in simulated time (default: 1/20 of the "
                       "run, and at least 30 s of wall time apart)")
        s.add_argument("--no-progress", action="store_true")
        s.add_argument("--json", action="store_true", help="print one JSON object on stdout")
        s.add_argument("--n-boxes", type=_i, default=100, help="boxes for N_box, N_coll")
        if name in ("ring", "dsmc"):
            s.add_argument("--tau", type=_f, default=100.0, help="bath relaxation time > 0 "
                           "(inf: free cooling from the temperature --tf)")
        if name in ("ring", "walls"):
            s.add_argument("--delta", type=_f, default=1e-3,
                           help="collisions with |g| < delta are elastic (collapse guard)")
        if name == "ring":
            s.add_argument("--dt-bath", type=_f, default=None,
                           help="bath step (< tau; default 0.08 min(tau, the mean free time "
                           "at the mean-field T), which resolves T and the kurtosis; d2 "
                           "needs about 8x less)")
            s.add_argument("--bath-substeps", type=_i, default=None,
                           help="sub-steps per bath step: a particle that collides is kicked "
                           "at each of them for the rest of the step (default: sub-steps of "
                           "at most 0.01 min(tau, the mean free time); 1: every particle "
                           "takes the bath step)")
            s.add_argument("--max-collisions", type=_i, default=None,
                           help="collisions per bath step (without a bath: per --sample "
                           "interval) that stop the run")
        if name == "walls":
            s.add_argument("--max-events", type=_i, default=None,
                           help="events per sampling interval that stop the run")
            s.add_argument("--left", default="specular",
                           help="the wall at x = 0: specular (elastic, the default) or thermal")
            s.add_argument("--left-temperature", type=_f, default=None,
                           help="temperature of a thermal wall at x = 0 (the wall at L is at "
                           "--tf)")
        if name == "dsmc":
            s.add_argument("--mode", default="1d", help="1d, homogeneous or 2d")
            s.add_argument("--homogeneous", action="store_true", help="same as --mode homogeneous")
            s.add_argument("--kernel", default="hard-rods", help="hard-rods or maxwell")
            s.add_argument("--lambda", dest="Lambda", type=_f, default=1.0,
                           help="collision-rate prefactor (1 for point particles)")
            s.add_argument("--dt", type=_f, default=None, help="DSMC time step (< tau)")
            s.add_argument("--l", type=_f, default=None, help="collision range")
            s.add_argument("--left", default="periodic",
                           help="1d: the boundary at x = 0: periodic (the ring, the default), "
                           "specular or thermal (walls need --right too)")
            s.add_argument("--right", default="periodic",
                           help="1d: the boundary at x = L: periodic, specular or thermal")
            s.add_argument("--left-temperature", type=_f, default=None,
                           help="temperature of a thermal wall at x = 0")
            s.add_argument("--right-temperature", type=_f, default=None,
                           help="temperature of a thermal wall at x = L")
            s.add_argument("--dim", type=_i, default=None,
                           help="--mode homogeneous in 2 or 3 velocity dimensions (the "
                           "isotropic reference of kinetic steady --dim)")
            s.add_argument("--rule", default=None,
                           help="with --dim: hard-spheres (default) or random-direction (the "
                           "paper's 2D rule)")
            s.add_argument("--rescale", action="store_true",
                           help="free cooling (--tau inf, homogeneous or 1d): dilate the "
                           "velocities back to the variance T_F after every step (samples the "
                           "cooling state; Lambda n sqrt(T_F) t is the scaled time)")
    return ap


def make_params(a: argparse.Namespace):
    common = dict(n=a.n, length=a.length, r=a.r, n_boxes=a.n_boxes)
    if a.model == "ring":
        return RingParameters(tau=a.tau, T_F=a.tf, delta=a.delta, dt_bath=a.dt_bath,
                              bath_substeps=a.bath_substeps, max_collisions=a.max_collisions,
                              **common)
    if a.model == "walls":
        return WallsParameters(T=a.tf, delta=a.delta, max_events=a.max_events, left=a.left,
                               T_left=a.left_temperature, **common)
    mode = "homogeneous" if a.homogeneous else a.mode
    return DSMCParameters(tau=a.tau, T_F=a.tf, Lambda=a.Lambda, kernel=a.kernel, mode=mode,
                          dt=a.dt, l=a.l, rescale=a.rescale, left=a.left, right=a.right,
                          left_temperature=a.left_temperature,
                          right_temperature=a.right_temperature, **common)


#: the largest run accepted: particle-time units (N t_end), steps (t_end / dt) and records
MAX_PARTICLE_TIME = 1e12
MAX_STEPS = 1e9
MAX_RECORDS = 1e7
#: by default, checkpoints at least this far apart in wall time (s)
CHECKPOINT_WALL_S = 30.0


def check_work(params, t_end: float, sample: float) -> None:
    """Refuse, before anything is written, a run that could not end in days: N t_end above
    ``MAX_PARTICLE_TIME`` (at 1e7 particle updates per second, 1e5 s), more than ``MAX_STEPS``
    bath or DSMC steps, or more than ``MAX_RECORDS`` records."""
    work = params.n * t_end
    if work > MAX_PARTICLE_TIME:
        raise ParticleParameterError(
            f"t-end = {t_end:g} with n = {params.n} is {work:.3g} particle-time units; valid: "
            f"n t-end <= {MAX_PARTICLE_TIME:.0e}")
    step = getattr(params, "dt_bath", None) or getattr(params, "dt", None)
    if step and t_end / step > MAX_STEPS:
        raise ParticleParameterError(
            f"t-end = {t_end:g} needs {t_end / step:.3g} steps of {step:g}; valid: at most "
            f"{MAX_STEPS:.0e} steps")
    if t_end / sample > MAX_RECORDS:
        raise ParticleParameterError(
            f"sample = {sample:g} asks for {t_end / sample:.3g} records; valid: at most "
            f"{MAX_RECORDS:.0e}")


def _clean(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, (np.floating, np.integer)):
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            v = None if math.isnan(v) else "inf"
        out[k] = v
    return out


def _isotropic_dsmc(a: argparse.Namespace) -> int:
    """``particles dsmc --mode homogeneous --dim 2|3 [--rule R] [--resume]``."""
    from .io import check_writable
    from .isotropic import (
        IsotropicDSMCParameters,
        initial_state,
        load_isotropic,
        run_isotropic_dsmc,
        save_isotropic,
    )

    mode = "homogeneous" if a.homogeneous else a.mode
    if a.dim is None:
        raise ParticleParameterError("--rule is for --mode homogeneous --dim 2 or 3")
    if mode != "homogeneous":
        raise ParticleParameterError(f"--dim is for --mode homogeneous (mode = {mode}; the "
                                     "spatial 2D DSMC is --mode 2d without --dim)")
    if a.kernel != "hard-rods" or a.l is not None or a.left != "periodic":
        raise ParticleParameterError("--dim 2, 3 takes no --kernel (the rate is Lambda |g|), "
                                     "--l or walls")
    if not (a.length > 0 and math.isfinite(a.length)):
        raise ParticleParameterError(f"length = {a.length:g} is out of range; valid (0, inf)")
    p = IsotropicDSMCParameters(dim=a.dim, rule=a.rule or "hard-spheres", n=a.n, r=a.r,
                                tau=a.tau, T_F=a.tf, density=a.n / a.length, Lambda=a.Lambda,
                                dt=a.dt, rescale=a.rescale)
    t_end = a.t_end if a.t_end is not None else 2000.0
    if not (t_end > 0 and math.isfinite(t_end)):
        raise ParticleParameterError(f"t-end = {t_end:g} is out of range; valid (0, inf)")
    t_equil = a.t_equil if a.t_equil is not None else min(0.2 * t_end, 5 * p.tau)
    if a.checkpoint is not None and not (a.checkpoint > 0 and math.isfinite(a.checkpoint)):
        raise ParticleParameterError(f"checkpoint = {a.checkpoint:g} is out of range; valid "
                                     "(0, inf)")
    check_work(p, t_end, p.dt)
    out = check_writable(a.out)
    state, summary = None, None
    if a.resume and out.exists():
        try:
            stored, state, summary = load_isotropic(out)
        except (OSError, KeyError, TypeError, ValueError) as exc:
            raise ParticleParameterError(f"cannot resume {out}: {exc}") from None
        if stored != p:
            raise ParticleParameterError(f"cannot resume {out}: it was made with other "
                                         "parameters")
        if (state.seed, state.t_end, state.t_equil) != (a.seed, t_end, t_equil):
            raise ParticleParameterError(
                f"cannot resume {out}: it was made with seed {state.seed}, t-end "
                f"{state.t_end:g}, t-equil {state.t_equil:g} (a run resumes to the t-end it "
                "was started with)")
        if state.complete and summary is not None:
            print(f"particles: {out} is complete; its summary", file=sys.stderr)
    elif a.resume:
        print(f"particles: no checkpoint at {out}; starting from t = 0", file=sys.stderr)
    if summary is None or not state.complete:
        if state is None:
            state = initial_state(p, t_end, t_equil, a.seed)
        every = a.checkpoint if a.checkpoint is not None else t_end / 20
        min_wall = 0.0 if a.checkpoint is not None else CHECKPOINT_WALL_S
        summary = _clean(run_isotropic_dsmc(
            p, t_end, t_equil, a.seed, resume=state, checkpoint_interval=every,
            checkpoint_min_wall_s=min_wall,
            on_checkpoint=lambda s: save_isotropic(None, out, p, s)))
        save_isotropic(summary, out, p, state)
    summary["output"] = str(out)
    if a.json:
        print(json.dumps(summary))
        return 0
    for k in ("temperature", "a2", "tail_mass_3", "tail_mass_4", "dissipation", "cooling_rate",
              "energy_balance_residual", "collisions", "particle_steps_per_s", "wall_s"):
        if k in summary and summary[k] is not None:
            err = summary.get(k + "_error")
            value = f"{summary[k]:.6g}" + (f" ± {err:.2g}" if isinstance(err, float) else "")
            print(f"  {k:28s} {value}")
    print(f"  wrote {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    from . import io
    from .analysis import summarize

    try:
        a = build_parser().parse_args(argv)
        if a.model == "dsmc" and (a.dim is not None or a.rule is not None):
            return _isotropic_dsmc(a)
        params = make_params(a)
        tau = getattr(params, "tau", math.inf)
        default_end = 2000.0 if a.model != "walls" else 500.0
        t_end = a.t_end if a.t_end is not None else default_end
        if not (t_end > 0) or not math.isfinite(t_end):
            raise ParticleParameterError(f"t-end = {t_end:g} is out of range; valid (0, inf)")
        t_equil = a.t_equil if a.t_equil is not None else min(0.2 * t_end, 5 * tau)
        if not (0 <= t_equil < t_end):
            raise ParticleParameterError(
                f"t-equil = {t_equil:g} is out of range; valid [0, t-end = {t_end:g})")
        for name, val in (("sample", a.sample), ("snapshot", a.snapshot)):
            if not (val > 0) or not math.isfinite(val):
                raise ParticleParameterError(f"{name} = {val:g} is out of range; valid (0, inf)")
        check_work(params, t_end, a.sample)
        out = io.check_writable(a.out)
        cls, _ = MODELS[a.model]
        if a.resume and out.exists():
            sim = io.restore(out)
            if sim.params != params or sim.seed != a.seed:
                raise ParticleParameterError(
                    f"cannot resume {out}: it was made with other parameters or seed")
        else:
            if a.resume:
                print(f"particles: no checkpoint at {out}; starting from t = 0", file=sys.stderr)
            sim = cls(params, a.seed)
        ckpt = a.checkpoint if a.checkpoint is not None else t_end / 20
        # by default a checkpoint is written at most every CHECKPOINT_WALL_S of wall time:
        # a short run writes only its final file (a full write each time; 20 of them were a
        # fifth of a 2-second run's wall time)
        min_wall = 0.0 if a.checkpoint is not None else CHECKPOINT_WALL_S
        try:
            sim.run(t_end, a.sample, a.snapshot, progress=not a.no_progress and None,
                    on_checkpoint=lambda s: io.save(s, out), checkpoint_interval=ckpt,
                    checkpoint_min_wall_s=min_wall)
        except ParticleParameterError as exc:      # found during the run: files may exist
            print(f"particles: error: {str(exc).splitlines()[0]}; {out} holds the last "
                  "checkpoint", file=sys.stderr)
            return 3
        summary = _clean(summarize(sim, t_equil))
        if summary.get("d2_resolved_by_bath_step") is False:
            print(f"particles: note: dt_bath = {params.dt_bath:g} with "
                  f"{params.bath_substeps} sub-step(s) resolves T, the kurtosis and the "
                  f"resolved collision rate, not d2 (first order in dt_bath / bath_substeps); "
                  "leave --bath-substeps at its default, or take dt_bath / bath_substeps "
                  f"<= {summary['d2_bath_step']:g}, to resolve d2 to 0.01", file=sys.stderr)
        io.save(sim, out, summary)
        summary["output"] = str(out)
    except UsageError as exc:
        print(f"particles: error: {exc}", file=sys.stderr)
        return 2
    except (ParticleParameterError, OSError, ValueError) as exc:
        print(f"particles: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    except CollapseError as exc:
        print(f"particles: error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("particles: interrupted; the output holds the last checkpoint (by default "
              f"written every {CHECKPOINT_WALL_S:g} s of wall time at most)", file=sys.stderr)
        return 130
    if a.json:
        print(json.dumps(summary))
    else:
        keys = ("temperature", "kurtosis", "energy", "dissipation", "injection_left",
                "injection_right", "energy_balance_residual",
                "collision_rate_resolved", "collision_rate_per_particle",
                "grazing_collision_fraction", "scaled_time", "temperature_over_haff",
                "cooling_exponent", "clustering_onset_t", "d2", "collisions",
                "regularised_collisions", "simulated_time_per_s",
                "collisions_per_s", "particle_steps_per_s", "wall_s")
        for k in keys:
            if k in summary:
                err = summary.get(k + "_err")
                value = summary[k]
                if isinstance(value, float):
                    value = f"{value:.6g}" + (f" ± {err:.2g}" if isinstance(err, float) else "")
                print(f"  {k:28s} {value}")
        for k, why in summary.get("unresolved", {}).items():
            print(f"  not resolved: {k}: {why}")
        print(f"  wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
