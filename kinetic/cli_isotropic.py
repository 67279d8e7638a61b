"""``kinetic steady --dim 2|3`` and ``kinetic run`` with ``[physics] dim = 2`` or ``3``: the
isotropic homogeneous equation (:mod:`kinetic.isotropic`), a thin layer over its API."""

from __future__ import annotations

import argparse
import json
import sys

from .cli_common import clean, recording_warnings, report_warnings, state_outputs
from .params import ParameterError, Parameters


def steady(args: argparse.Namespace) -> int:
    """``kinetic steady --dim 2|3``: the isotropic driven or cooling state."""
    from .io.hdf5 import save_isotropic_state
    from .isotropic.operators import check_dimension
    from .isotropic.steady import MAX_NODES, default_grid, isotropic_state
    from .plotting import plot_isotropic

    rule = args.rule or "hard-spheres"
    check_dimension(args.dim, rule)
    if args.extrapolate:
        raise ParameterError("--extrapolate is for --dim 1 (in --dim 2, 3 the error estimate is "
                             "the companion grid's)")
    if args.kernel != "hard-rods":
        raise ParameterError(f"--kernel {args.kernel} is for --dim 1; in --dim {args.dim} the "
                             "pair rate is Lambda |g| and --rule chooses the collision")
    params = Parameters(r=args.r, tau=args.tau, T_F=args.tf, density=args.density,
                        Lambda=args.Lambda)
    if not (args.residual_tol > 0):
        raise ParameterError(f"residual-tol = {args.residual_tol!r} is invalid; valid range "
                             "(0, inf)")
    if args.nv is not None and not (8 <= args.nv <= MAX_NODES):
        raise ParameterError(f"nv = {args.nv} is invalid; valid range 8..{MAX_NODES} in "
                             f"--dim {args.dim}")
    grid = default_grid(params, args.dim, rule, args.nv, args.vmax)
    out, png = state_outputs(args.out, not args.no_plot)
    state, caught = recording_warnings(isotropic_state, params, args.dim, rule, grid,
                                       tol=args.residual_tol, target=args.tol,
                                       nv_max=min(args.nv_max, MAX_NODES))
    report_warnings(caught + list(state.warnings))
    save_isotropic_state(state, out)
    what = "cooling state" if params.free_cooling else f"steady state tau={params.tau:g}"
    if not args.no_plot:
        plot_isotropic(state, png, title=f"{what}, d = {args.dim}, {rule}, r = {params.r:g}: "
                       f"a2 = {state.a2:.4g}")
    summary = clean(state.summary())
    summary["output"] = str(out)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{what} in d = {args.dim} ({rule}; {state.iterations} Newton iterations, "
              f"residual {state.residual:.2e}, nv {state.grid.nodes}, vmax "
              f"{state.grid.vmax:.3g}, {state.wall_s:.2f} s)")
        keys = ["temperature", "a2", "tail_mass_3", "tail_mass_4", "dissipation"] + \
            (["cooling_rate"] if params.free_cooling else ["energy_balance_residual"])
        for k in keys:
            err = summary.get(f"{k}_error")
            val = summary[k]
            print(f"  {k:24s} {val:.10g}" + ("" if err is None or k.endswith("residual")
                                             else f"  +- {err:.2g} (grid)"))
        print(f"  wrote {out}" + ("" if args.no_plot else f" and {png}"))
    return 0 if state.converged else 1


def run(args: argparse.Namespace, cfg, out) -> int:
    """``kinetic run`` of an :class:`kinetic.io.config.IsotropicRunConfig`."""
    from .io.config import ConfigError
    from .io.hdf5 import check_writable, load_isotropic_run, save_isotropic_run
    from .isotropic.run import IsotropicSolver
    from .plotting import plot_isotropic, plot_isotropic_series

    png_f = out.with_name(out.stem + "-f.png")
    png_t = out.with_name(out.stem + "-series.png")
    for p in (png_f, png_t):
        check_writable(p)
    solver = IsotropicSolver(cfg.params, cfg.dim, cfg.rule, cfg.grid, cfg.rtol)
    prev = None
    if args.resume and out.exists():
        try:
            prev = load_isotropic_run(out)
        except (OSError, ValueError, KeyError) as exc:
            raise ConfigError(f"cannot resume from {out}: {exc}") from None
        if prev.params != cfg.params or prev.rule != cfg.rule or prev.grid != cfg.grid:
            raise ConfigError(f"cannot resume from {out}: it was made with other parameters, "
                              "rule or grid")
        if prev.t >= cfg.t_end:
            print(f"kinetic: {out} already reached t = {prev.t:g} >= t_end", file=sys.stderr)
            return 0
    elif args.resume:
        print(f"kinetic: no checkpoint at {out}; starting from t = 0", file=sys.stderr)
    progress = not args.no_progress and sys.stderr.isatty()
    result = solver.run(cfg.t_end, temperature=cfg.initial_temperature, shape=cfg.shape,
                        interval=cfg.interval, resume=prev, progress=progress,
                        on_output=lambda r: save_isotropic_run(r, out, cfg.text))
    if cfg.grid_errors:
        result.grid_errors = solver.grid_errors(result, cfg.initial_temperature, cfg.shape,
                                                cfg.t_end)
    else:
        result.warnings.append("no grid error estimate ([output] grid_errors = false)")
    save_isotropic_run(result, out, cfg.text)
    report_warnings(result.warnings)
    state = result.state()
    what = "scaled f(c), c = |v| / sqrt(T)" if cfg.params.free_cooling else "f(|v|)"
    plot_isotropic(state, png_f, title=f"t = {result.t:g}: {what}, d = {cfg.dim}, {cfg.rule}")
    plot_isotropic_series(result, png_t)
    summary = clean(result.summary())
    summary["output"] = str(out)
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"isotropic run in d = {cfg.dim} ({cfg.rule}) to t = {result.t:g}: {result.steps} "
          f"steps ({result.rejected_steps} rejected), nv {cfg.grid.nodes}, vmax "
          f"{cfg.grid.vmax:.3g}, {result.wall_s:.2f} s; step error estimate "
          f"{result.step_error_estimate:.2g}")
    keys = ["temperature", "a2", "tail_mass_3", "tail_mass_4", "dissipation"] + \
        (["cooling_rate"] if cfg.params.free_cooling else ["energy_rate"])
    for k in keys:
        err = summary.get(f"{k}_error")
        print(f"  {k:24s} {summary[k]:.10g}" + ("" if err is None else
                                                f"  +- {err:.2g} (grid)"))
    print(f"  wrote {out}, {png_f.name} and {png_t.name}")
    return 0
