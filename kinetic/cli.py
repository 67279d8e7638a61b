"""Command line: ``kinetic steady``, ``kinetic modes`` and ``kinetic run`` (a thin layer over
the public API).

Bad input exits with status 2 and a one-line message on stderr; nothing is written then. A run
that fails numerically (a step that cannot keep P non-negative) exits with status 3 and one
line; its output file keeps the last checkpoint.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from .cli_common import clean as _clean
from .cli_common import recording_warnings, state_outputs
from .cli_common import report_warnings as _report_warnings
from .grid import VelocityGrid
from .io.config import ConfigError, parse_config
from .params import KERNELS, ParameterError, Parameters


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def parse_args(self, args=None, namespace=None):  # type: ignore[override]
        # argparse drops a "--" value (``--window=--`` gives []): refuse it as a value
        for token in (sys.argv[1:] if args is None else args):
            if isinstance(token, str) and token.startswith("--") and token.endswith("=--"):
                raise UsageError(f"argument {token.split('=')[0]}: '--' is not a valid value")
        return super().parse_args(args, namespace)

    def error(self, message: str) -> None:  # one line, status 2
        raise UsageError(message)


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _list_of(convert, what: str, text: str) -> list:
    """A comma-separated list of ``convert``-able items (argparse type helper)."""
    try:
        values = [convert(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of "
                                         f"{what}") from None
    if not values:
        raise argparse.ArgumentTypeError("an empty list")
    return values


def _float_list(text: str) -> list[float]:
    return _list_of(float, "numbers", text)


def _int_list(text: str) -> list[int]:
    return _list_of(int, "integers", text)


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="kinetic", description="Homogeneous Fokker-Planck-Boltzmann solver "
                     "for the driven inelastic gas of Puglisi et al., PRL 81, 3848 (1998).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    st = sub.add_parser("steady", help="direct steady-state solve (Newton); with --tau inf "
                        "the homogeneous cooling state")
    st.add_argument("--r", type=_float, default=0.7, help="restitution coefficient (0, 1]")
    st.add_argument("--tau", type=_float, default=100.0,
                    help="bath relaxation time > 0, or inf (the cooling state)")
    st.add_argument("--tf", type=_float, default=1.0, help="bath temperature T_F > 0")
    st.add_argument("--density", type=_float, default=1.0, help="number density n > 0")
    st.add_argument("--lambda", dest="Lambda", type=_float, default=1.0,
                    help="collision-rate prefactor Lambda > 0 (1 for point particles)")
    st.add_argument("--kernel", default="hard-rods", help=f"one of {', '.join(KERNELS)}")
    st.add_argument("--nv", type=_int, default=None,
                    help="velocity cells (default 256; 512 for maxwell; --tau inf: 2 vmax/0.05)")
    st.add_argument("--vmax", type=_float, default=None,
                    help="velocity range (default from the expected granular temperature and "
                    "tails; --tau inf: in thermal speeds)")
    st.add_argument("--order", type=_int, default=2,
                    help="order of the velocity discretisation: 2 (default; positive) or 4 "
                    "(the cubic pair rule and fourth-order bath and dilation: the same error "
                    "on about a quarter of the cells; small negative values in the far tails "
                    "are reported)")
    st.add_argument("--tol", type=_float, default=None,
                    help="target relative error of T and the kurtosis: the grid is refined "
                    "until the error estimate meets it (or the run says it cannot)")
    st.add_argument("--residual-tol", type=_float, default=1e-10,
                    help="Newton's relative residual target")
    st.add_argument("--nv-max", type=_int, default=4096, help="cost bound for refinement")
    st.add_argument("--extrapolate", action="store_true",
                    help="the products extrapolated in dv from the solves on nv, nv/2, nv/4 "
                    "and nv/8 cells (nv >= 512; hard rods), with the error of that "
                    "extrapolation (e.g. --tau inf --nv 1600 --extrapolate: the cooling "
                    "state's kurtosis to better than 1e-4 in half a second)")
    st.add_argument("--dim", type=_int, default=1,
                    help="velocity dimensions: 1 (default), or 2 and 3 (an isotropic state "
                    "f(|v|) on a grid of speeds)")
    st.add_argument("--rule", default=None,
                    help="collision rule in --dim 2, 3: hard-spheres (default) or "
                    "random-direction (the paper's 2D rule)")
    st.add_argument("--out", default="kinetic-steady.h5",
                    help="HDF5 output (a PNG of P(v) is written beside it)")
    st.add_argument("--no-plot", action="store_true", help="skip the PNG")
    st.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    md = sub.add_parser("modes", help="linearised operator: modes, stability, response")
    for a in st._actions:
        if a.dest in ("r", "tau", "tf", "density", "Lambda", "kernel", "nv", "vmax", "order"):
            md._add_action(a)
    md.add_argument("--k", required=True, type=_float_list,
                    help="wavenumbers, comma separated")
    md.add_argument("--times", type=_float_list, default=None,
                    help="times for the density response n_k(t)/n_k(0), comma separated")
    md.add_argument("--count", type=_int, default=8, help="eigenvalues per k (>= 8)")
    md.add_argument("--structure-factor", action="store_true",
                    help="also S(k) and the decay time of F(k, t)/S(k) of the particle process "
                    "(linear noise approximation; k > 0); with --tau inf, S(k, s) at --times "
                    "as it grows from the ideal gas of the cooling state")
    md.add_argument("--window", type=_float, default=0.0,
                    help="DSMC's collision window l for --structure-factor and --mean-shift "
                    "(0: local)")
    md.add_argument("--mean-shift", action="store_true",
                    help="also the particle process's first-order shift of T and the kurtosis "
                    "from the kinetic values (the pair correlations through the collision "
                    "integral)")
    md.add_argument("--length", type=_float, default=None,
                    help="ring length for --mean-shift (default: the infinite line)")
    md.add_argument("--critical", action="store_true",
                    help="tau = inf: also the critical wavenumber k_c of the cooling state, with "
                    "its grid error")
    md.add_argument("--out", default="kinetic-modes.h5",
                    help="HDF5 output (a PNG of the dispersion relation is written beside it)")
    md.add_argument("--no-plot", action="store_true", help="skip the PNG")
    md.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    rn = sub.add_parser("run", help="time-dependent run from a TOML configuration")
    rn.add_argument("config", help="TOML file ([physics], [grid], [initial], [run], [output])")
    rn.add_argument("--out", default=None, help="HDF5 output (overrides [output] file)")
    rn.add_argument("--resume", action="store_true",
                    help="continue from the last checkpoint in the output file")
    rn.add_argument("--rtol", type=_float, default=None,
                    help="local error tolerance per step (overrides [run] rtol; default 1e-4)")
    rn.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    rn.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    sn = sub.add_parser("snapshots", help="P(x, v) of a phase-space run's stored snapshots: "
                        "a figure at chosen snapshots, a GIF of n(x, t) and P(x, v, t)")
    sn.add_argument("file", help="HDF5 file of a phase-space run with [output] snapshots")
    sn.add_argument("--records", type=_int_list, default=None,
                    help="snapshot indices for the figure (default: first, middle, last)")
    sn.add_argument("--png", default=None, help="the figure (default FILE-snapshots.png)")
    sn.add_argument("--gif", default=None, help="also write the animation here")
    sn.add_argument("--fps", type=_float, default=5.0, help="frames per second of the GIF")
    sn.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    return parser


def _cmd_snapshots(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .io.hdf5 import check_writable, load
    from .spatial.snapshots import (
        PhaseSpaceRun,
        animate_phase_run,
        plot_phase_snapshots,
        snapshot_summary,
    )

    path = Path(args.file)
    if not path.is_file():
        raise ParameterError(f"file {str(path)!r} not found")
    try:
        run = load(path)
    except (OSError, ValueError, KeyError) as exc:
        raise ParameterError(f"cannot read {path}: {exc}") from None
    if not isinstance(run, PhaseSpaceRun):
        raise ParameterError(f"{path} holds no phase-space run")
    if run.snapshots == 0:
        run.phase_snapshot(0)                  # the one-line reason
    records = args.records if args.records is not None else \
        sorted({0, run.snapshots // 2, run.snapshots - 1})
    for i in records:
        if not -run.snapshots <= i < run.snapshots:
            raise ParameterError(f"record {i} is invalid; valid: an integer in "
                                 f"[{-run.snapshots}, {run.snapshots - 1}]")
    if not (args.fps > 0 and math.isfinite(args.fps)):
        raise ParameterError(f"fps = {args.fps!r} is invalid; valid range (0, inf)")
    png = check_writable(args.png or path.with_name(path.stem + "-snapshots.png"))
    gif = check_writable(args.gif) if args.gif else None
    plot_phase_snapshots(run, records, png)
    if gif is not None:
        animate_phase_run(run, gif, args.fps)
    summary = {**snapshot_summary(run), "records": records, "png": str(png),
               "gif": None if gif is None else str(gif)}
    if args.json:
        print(json.dumps(_clean(summary)))
    else:
        print(f"{run.snapshots} snapshots of P(x, v) in {path}; wrote {png}"
              + ("" if gif is None else f" and {gif}"))
    return 0


def _cmd_steady(args: argparse.Namespace) -> int:
    if args.dim != 1:
        from .cli_isotropic import steady

        return steady(args)
    if args.rule is not None:
        raise ParameterError("--rule is for --dim 2 or 3 (in 1D every rule is the same: "
                             "--kernel chooses the rate)")
    from .homogeneous.steady import check_memory, steady_state
    from .io.hdf5 import save_cooling_state, save_steady
    from .plotting import plot_distribution

    params = Parameters(r=args.r, tau=args.tau, T_F=args.tf, density=args.density,
                        Lambda=args.Lambda, kernel=args.kernel)
    if not (args.residual_tol > 0):
        raise ParameterError(f"residual-tol = {args.residual_tol!r} is invalid; valid range "
                             "(0, inf)")
    if args.tol is not None and not (0 < args.tol < 1):
        raise ParameterError(f"tol = {args.tol!r} is invalid; valid range (0, 1)")
    if params.free_cooling:
        from .homogeneous.cooling import scaled_grid

        grid = scaled_grid(params, args.nv, args.vmax, order=args.order)
    else:
        grid = VelocityGrid.for_parameters(params, args.nv, args.vmax, args.order)
    check_memory(grid.nv)
    if not params.free_cooling:
        params_grid_check(params, grid)
    out, png = state_outputs(args.out, not args.no_plot)
    if params.free_cooling:
        from .homogeneous.cooling import cooling_state

        def progress(message: str) -> None:         # on a terminal only: a solve near
            print(f"kinetic: {message}", file=sys.stderr, flush=True)   # r = 1 is minutes

        result, caught = recording_warnings(
            cooling_state, params, grid, tol=args.residual_tol, target=args.tol,
            nv_max=args.nv_max, progress=progress if sys.stderr.isatty() else None,
            extrapolate=args.extrapolate)
        x, values = result.grid.v, result.f
    else:
        result, caught = recording_warnings(
            steady_state, params, None if args.nv is None and args.vmax is None else grid,
            tol=args.residual_tol, target=args.tol, nv_max=args.nv_max,
            extrapolate=args.extrapolate, order=args.order)
        x, values = result.grid.v, result.P
    _report_warnings(caught + list(result.warnings))
    if params.free_cooling:
        save_cooling_state(result, out)
        title = (f"cooling state r={params.r:g} ({params.kernel}): kurtosis "
                 f"{result.kurtosis:.5g}, cooling rate {result.cooling_rate:.5g}")
    else:
        save_steady(result, out)
        title = (f"steady state r={params.r:g} tau={params.tau:g}: T={result.temperature:.5g}, "
                 f"kurtosis={result.kurtosis:.5f}")
    if not args.no_plot:
        plot_distribution(values, x, png, title=title)
    summary = _clean(result.summary())
    summary["output"] = str(out)
    if args.json:
        print(json.dumps(summary))
    else:
        if params.free_cooling:
            print(f"cooling state ({result.iterations} Newton iterations, residual "
                  f"{result.residual:.2e}, {result.wall_s * 1e3:.1f} ms)")
            if result.extrapolated:
                print(f"  extrapolated in dc from nv = {result.grid.nv} and its halvings; the "
                      "errors are the extrapolation's one rung coarser")
            keys = ("kurtosis", "kurtosis_error", "cooling_rate", "cooling_rate_error",
                    "tail_mass_3", "tail_mass_4", "missing_dissipation")
        else:
            print(f"steady state ({result.method}, {result.iterations} iterations, "
                  f"residual {result.residual:.2e}, {result.wall_s * 1e3:.1f} ms)")
            if result.extrapolated:
                print(f"  T and the kurtosis extrapolated in dv from nv = {result.grid.nv} and "
                      "its halvings; the errors are the extrapolation's one rung coarser")
            keys = ("temperature", "temperature_error", "kurtosis", "kurtosis_error",
                    "dissipation", "energy_balance_residual", "leakage")
        for k in keys:
            val = summary[k]
            print(f"  {k:24s} {val:.10g}" if isinstance(val, (int, float)) else
                  f"  {k:24s} {val}")
        print(f"  wrote {out}" + ("" if args.no_plot else f" and {png}"))
    return 0 if result.converged else 1


def params_grid_check(params: Parameters, grid: VelocityGrid) -> None:
    """Fail early, with the parameter named, if the bath cannot be built on ``grid``."""
    from .operators import BathOperator

    BathOperator(params, grid)


def _cmd_modes_cooling(args: argparse.Namespace, params: Parameters) -> int:
    """``kinetic modes --tau inf``: L_k of the homogeneous cooling state in scaled variables
    (k in 1/l, eigenvalues in units of the collision frequency), its exact k = 0 values and,
    with --critical, k_c and its grid error."""
    from .homogeneous.cooling import scaled_grid
    from .homogeneous.steady import check_memory
    from .io.hdf5 import save_modes
    from .linear.hcs import (
        critical_wavenumber,
        exact_k0_eigenvalues,
        hcs_operator,
        k0_eigenvalues,
    )
    from .linear.modes import LinearizedFPB
    from .plotting import plot_dispersion

    if args.mean_shift:
        raise ParameterError("--mean-shift is for finite tau (around a steady state)")
    if args.structure_factor and args.times is None:
        raise ParameterError("--structure-factor with --tau inf needs --times (S(k, s) grows "
                             "from the homogeneous ideal gas at s = 0)")
    if args.structure_factor and any(k == 0.0 for k in args.k):
        raise ParameterError("--structure-factor needs k != 0 (at k = 0 the mass is fixed)")
    grid = scaled_grid(params, args.nv, args.vmax, order=args.order)
    check_memory(grid.nv)
    out, png = state_outputs(args.out, not args.no_plot)
    op = hcs_operator(params, grid)
    count = min(args.count, grid.nv)
    # the grid errors of the responses: the same on the grid of twice the spacing
    companion = None
    if args.times is not None and grid.nv >= 64:
        companion = hcs_operator(params, grid.with_cells(grid.nv // 2 + grid.nv // 2 % 2))
    eigenvalues, labels, responses, response_errors = [], [], [], []
    for k in args.k:
        lin = LinearizedFPB(params, k, steady=op)
        ms = lin.modes(count)
        eigenvalues.append([m.eigenvalue for m in ms])
        labels.append([m.label for m in ms])
        if args.times is not None:
            resp = lin.density_response(args.times)
            responses.append(resp)
            if companion is not None:
                other = LinearizedFPB(params, k, steady=companion).density_response(args.times)
                response_errors.append(np.abs(resp - other))
    growth = [max(w.real for w in ws) for ws in eigenvalues]
    exact = exact_k0_eigenvalues(params.kernel, op.zeta)
    at_k0 = k0_eigenvalues(op)
    summary = {
        "k": list(args.k),
        "eigenvalues": [[[w.real, w.imag] for w in ws] for ws in eigenvalues],
        "labels": labels, "growth_rate": growth,
        "units": "scaled variables of the cooling state: c = v / sqrt(T), k in 1/l "
                 "(l = 1/(Lambda n)), rates per collision time (Lambda n sqrt(T); Lambda n "
                 "for Maxwell molecules)",
        "zeta": op.zeta, "kurtosis": op.state.kurtosis,
        "k0_exact": exact, "k0_eigenvalues": at_k0,
        "k0_deviation_over_zeta": {m: (at_k0[m] - exact[m]) / op.zeta for m in exact},
        "nv": grid.nv, "cmax": grid.vmax, **params.to_dict()}
    if args.critical:
        summary.update(critical_wavenumber(params, op=op).summary())
    warned = []
    if args.times is not None:
        summary["times"] = list(args.times)
        summary["density_response"] = [[[z.real, z.imag] for z in resp] for resp in responses]
        summary["density_response_error"] = [e.tolist() for e in response_errors] \
            if companion is not None else None
        summary["error_convention"] = (
            "|value(dc) - value(2 dc)|: the same on the grid of twice the spacing, an upper "
            "bound of the grid error where it falls at order >= 1 (the density response of the "
            "hard-rod HCS converges at order 3 with the scaling identities of "
            "kinetic.linear.hcs.with_hcs_identities)")
        if params.kernel == "hard-rods":
            from .linear.hcs import small_k_density_response

            R2 = small_k_density_response(op.zeta, -0.5 * op.zeta, args.times)
            summary["density_response_euler_order"] = [(1.0 + k * k * R2).tolist()
                                                       for k in args.k]
            summary["density_response_euler_order_note"] = (
                "1 + k^2 R2(s), the linearised hydrodynamics of the HCS at Euler order: exact "
                "to O(k^2); the unstable branch adds O(k^4) e^{lambda s} (valid where that is "
                "small)")
        for k, resp, err in zip(args.k, responses, response_errors, strict=False):
            for z, e, t in zip(resp, err, args.times, strict=True):
                if abs(z) > 0 and e > 0.1 * abs(z):
                    warned.append(f"the density response at k = {k:g}, s = {t:g} is "
                                  f"{z.real:.4g} with a grid error {e:.2g} (> 10 %): refine "
                                  "--nv")
    if args.structure_factor:
        from .fluctuations.hcs import CoolingFluctuations

        fl = CoolingFluctuations(params, window=args.window, operator=op)
        summary["structure_factor"] = [fl.structure_factor(k, args.times).tolist()
                                       for k in args.k]
        if companion is not None:
            flc = CoolingFluctuations(params, window=args.window, operator=companion)
            summary["structure_factor_error"] = [
                np.abs(np.asarray(S) - flc.structure_factor(k, args.times)).tolist()
                for k, S in zip(args.k, summary["structure_factor"], strict=True)]
        summary["window"] = args.window
        summary["structure_factor_convention"] = (
            "S(k, s) = <|n_k|^2>/N per particle at the scaled times s, from the homogeneous "
            "ideal gas of the HCS at s = 0 (S = 1); linear noise approximation, valid while S "
            "is small against the particles per mean free path; window: DSMC's half-width of "
            "partners in mean free paths")
    summary["warnings"] = warned
    _report_warnings(warned)
    save_modes(summary, op, out)
    if not args.no_plot:
        plot_dispersion(args.k, eigenvalues, labels, png,
                        title=f"HCS, r = {params.r:g}: zeta* = {op.zeta:.4g}")
    summary = _clean(summary)
    summary["output"] = str(out)
    if args.json:
        print(json.dumps(summary))
    else:
        kc = (f"; k_c = {summary['critical_wavenumber']:.5g} ± "
              f"{summary['critical_wavenumber_error']:.2g} / l" if args.critical else "")
        print(f"HCS linear modes at {len(args.k)} k (zeta* = {op.zeta:.6g}): largest growth "
              f"rate {max(growth):.4g} per collision time{kc}; wrote {out}")
    return 0


def _cmd_modes(args: argparse.Namespace) -> int:
    from .homogeneous.steady import check_memory, steady_state
    from .io.hdf5 import save_modes
    from .linear.modes import LinearizedFPB, closure_diffusion, linear_base
    from .plotting import plot_dispersion

    params = Parameters(r=args.r, tau=args.tau, T_F=args.tf, density=args.density,
                        Lambda=args.Lambda, kernel=args.kernel)
    if any(not math.isfinite(k) for k in args.k):
        raise ParameterError("k must be finite")
    if args.times is not None and any(not (t >= 0 and math.isfinite(t)) for t in args.times):
        raise ParameterError("times must be finite and non-negative")
    if args.count < 8:
        raise ParameterError(f"count = {args.count} is invalid; valid: integer >= 8")
    if not (args.window >= 0 and math.isfinite(args.window)):
        raise ParameterError(f"window = {args.window!r} is invalid; valid range [0, inf)")
    if args.length is not None and not (args.length > 0 and math.isfinite(args.length)):
        raise ParameterError(f"length = {args.length!r} is invalid; valid range (0, inf)")
    if params.free_cooling:
        return _cmd_modes_cooling(args, params)
    if args.critical:
        raise ParameterError("--critical is for tau = inf (a driven gas is linearly stable)")
    grid = VelocityGrid.for_parameters(params, args.nv, args.vmax, args.order)
    check_memory(grid.nv)
    params_grid_check(params, grid)
    out, png = state_outputs(args.out, not args.no_plot)
    steady = steady_state(params, grid, error_estimate=False)
    count = min(args.count, grid.nv)
    eigenvalues, labels, responses = [], [], []
    base = linear_base(params, grid, steady.P)
    for k in args.k:
        op = LinearizedFPB(params, k, steady=steady, base=base)
        ms = op.modes(count)
        eigenvalues.append([m.eigenvalue for m in ms])
        labels.append([m.label for m in ms])
        if args.times is not None:
            responses.append(op.density_response(args.times))
    # stable: every eigenvalue decays, but the conserved density mode at k = 0
    worst = -math.inf
    for k, ws in zip(args.k, eigenvalues, strict=True):
        re = sorted((w.real for w in ws), reverse=True)
        if k == 0.0:
            re = re[1:]
        worst = max(worst, re[0] if re else -math.inf)
    D = LinearizedFPB(params, 0.0, steady=steady, base=base).diffusion_coefficient()
    summary = {
        "k": list(args.k),
        "eigenvalues": [[[w.real, w.imag] for w in ws] for ws in eigenvalues],
        "labels": labels,
        "stable": bool(worst < 0.0), "max_growth_rate": worst,
        "temperature": steady.temperature, "kurtosis": steady.kurtosis,
        "diffusion_coefficient": D,
        "closure_diffusion_coefficient": closure_diffusion(params, grid),
        "nv": grid.nv, "vmax": grid.vmax, **params.to_dict()}
    if args.times is not None:
        summary["times"] = list(args.times)
        summary["density_response"] = [[[z.real, z.imag] for z in resp] for resp in responses]
    if args.structure_factor:
        from .fluctuations.lna import FluctuatingFPB

        if any(k == 0.0 for k in args.k):
            raise ParameterError("--structure-factor needs k > 0 (at k = 0 the mass is "
                                 "conserved)")
        fl = FluctuatingFPB(params, grid, window=args.window, steady=steady)
        summary["window"] = args.window
        summary["structure_factor"] = [fl.structure_factor(k) for k in args.k]
        summary["decay_time"] = [fl.decay_time(k) for k in args.k]
        summary["structure_factor_k0"] = params.T_F * params.tau / D
        summary["velocity_structure"] = [fl.velocity_structure(k) for k in args.k]
    if args.mean_shift:
        from .fluctuations.lna import FluctuatingFPB

        fl = FluctuatingFPB(params, grid, window=args.window, steady=steady)
        summary["window"] = args.window
        summary["mean_shift"] = fl.mean_shift(args.length).summary()
    save_modes(summary, steady, out)
    if not args.no_plot:
        plot_dispersion(args.k, eigenvalues, labels, png,
                        title=f"r = {params.r:g}, tau = {params.tau:g}: T = "
                        f"{steady.temperature:.4g}, D = {D:.4g}")
    summary = _clean(summary)
    summary["output"] = str(out)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"linear modes at {len(args.k)} k (steady T = {steady.temperature:.6g}): "
              f"{'stable' if summary['stable'] else 'UNSTABLE'}, largest growth rate "
              f"{worst:.4g}; D = {D:.6g} (moment closure "
              f"{summary['closure_diffusion_coefficient']:.6g}); wrote {out}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from .homogeneous.solver import HomogeneousSolver
    from .homogeneous.steady import check_memory
    from .io.hdf5 import check_writable, load, save_run
    from .plotting import plot_distribution, plot_series

    cfg = parse_config(args.config)
    if args.rtol is not None:
        if not (0 < args.rtol < 1):
            raise ParameterError(f"rtol = {args.rtol!r} is invalid; valid range (0, 1)")
        cfg.rtol = args.rtol
    out = check_writable(args.out or cfg.output)
    if getattr(cfg, "dim", 1) != 1:
        from .cli_isotropic import run

        return run(args, cfg, out)
    check_memory(cfg.grid.nv)
    if cfg.phase_space and cfg.params.free_cooling and not cfg.walls:
        return _cmd_phase_cooling(args, cfg, out)
    if cfg.phase_space:
        return _cmd_phase_space(args, cfg, out)
    if not cfg.params.free_cooling:
        params_grid_check(cfg.params, cfg.grid)
    png_p = out.with_name(out.stem + "-P.png")
    png_t = out.with_name(out.stem + "-series.png")
    for p in (png_p, png_t):
        check_writable(p)
    solver = HomogeneousSolver(cfg.params, cfg.grid, dt=cfg.dt, rtol=cfg.rtol,
                               tail_tol=cfg.tail_tol, nv_max=cfg.nv_max)
    prev = None
    if args.resume and out.exists():
        try:
            prev = load(out)
        except (OSError, ValueError, KeyError) as exc:
            raise ConfigError(f"cannot resume from {out}: {exc}") from None
        if not hasattr(prev, "series"):
            raise ConfigError(f"cannot resume from {out}: it holds a steady state, not a run")
        if prev.params != cfg.params:
            raise ConfigError(f"cannot resume from {out}: it was made with other parameters "
                              f"({prev.params.to_dict()})")
        if prev.t >= cfg.t_end:
            print(f"kinetic: {out} already reached t = {prev.t:g} >= t_end", file=sys.stderr)
            return 0
    elif args.resume:
        print(f"kinetic: no checkpoint at {out}; starting from t = 0", file=sys.stderr)

    def checkpoint(partial) -> None:
        save_run(partial, out, cfg.text)

    progress = not args.no_progress and sys.stderr.isatty()
    if cfg.params.free_cooling:
        state = prev.checkpoint if prev is not None else \
            solver.cooling.initial_state(cfg.initial_temperature)
        result = solver.run(cfg.t_end, state, interval=cfg.interval, progress=progress,
                            on_output=checkpoint, resume=prev)
        c, f = result.scaled_snapshot(len(result.snapshots) - 1)
        save_run(result, out, cfg.text)
        plot_distribution(f, c, png_p, title=f"t = {result.t:g}: f(c), c = (v - u)/sqrt(T)")
    else:
        P0 = None if prev is not None else solver.initial_state(cfg.initial_temperature)
        result = solver.run(cfg.t_end, P0, interval=cfg.interval, progress=progress,
                            on_output=checkpoint, resume=prev)
        save_run(result, out, cfg.text)
        plot_distribution(result.P, result.grid.v, png_p, title=f"t = {result.t:g}")
    plot_series(result.series, png_t, title=f"r={cfg.params.r:g}, tau={cfg.params.tau:g}")
    summary = _clean(result.summary())
    summary.update(output=str(out))
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"run to t = {result.t:g}: {summary['steps']} steps ({summary['rejected_steps']} "
              f"rejected), T = {summary['temperature']:.8g}, kurtosis = "
              f"{summary['kurtosis']:.6g}; wrote {out}, {png_p.name}, {png_t.name}")
    return 0


def _cmd_phase_space(args: argparse.Namespace, cfg, out) -> int:
    from .io.hdf5 import check_writable
    from .spatial.run import run_phase_space
    from .spatial.steady_run import run_steady

    for p in (out.with_name(out.stem + "-density.png"), out.with_name(out.stem + "-P.png")):
        check_writable(p)
    run = run_phase_space if cfg.steady_tol is None else run_steady
    summary = _clean(run(cfg, out, args.resume, not args.no_progress and sys.stderr.isatty()))
    if args.json:
        print(json.dumps(summary))
    elif summary["boundary"]["left"] != "periodic":
        steady = summary.get("steady")
        state = "" if steady is None else (
            f" (steady state {'reached' if steady['reached'] else 'NOT reached'}: change "
            f"per unit time {steady['residual'] if steady['residual'] is not None else 'n/a'}"
            f", tolerance {steady['tolerance']:g})")
        errors = "" if "energy_error" not in summary else \
            f" ± {summary['energy_error']:.2g} (grid)"
        print(f"run between walls to t = {summary['t']:g}{state} on {summary['nx']} x "
              f"{summary['nv']} cells: E = {summary['energy']:.6g}{errors}, W = "
              f"{summary['dissipation']:.6g}, wall heat {summary['wall_heat_left']:.6g} "
              f"(x = 0) + {summary['wall_heat_right']:.6g} (x = L) per particle; heat balance "
              f"{summary['heat_balance']}; wrote {out} and PNGs")
    else:
        errors = (f" (grid error of the density field {summary['density_error']:.2g}, rms)"
                  if "density_error" in summary else
                  f" (no grid error estimate: {summary['grid_errors']})")
        choice = summary.get("transport_choice") or {}
        print(f"phase-space run to t = {summary['t']:g} on {summary['nx']} x {summary['nv']} "
              f"cells, {summary['transport']} transport ({choice.get('reason', 'asked for')}): "
              f"mode-1 density amplitude {summary['mode1_amplitude']}{errors}, energy balance "
              f"residual {summary['energy_balance_residual']:.3g}; wrote {out} and PNGs")
    steady = summary.get("steady")
    return 1 if steady is not None and not steady["reached"] else 0


def _cmd_phase_cooling(args: argparse.Namespace, cfg, out) -> int:
    from .io.hdf5 import check_writable
    from .spatial.cooling_run import run_phase_cooling

    for p in (out.with_name(out.stem + "-density.png"),
              out.with_name(out.stem + "-temperature.png")):
        check_writable(p)
    summary = _clean(run_phase_cooling(cfg, out, args.resume,
                                       not args.no_progress and sys.stderr.isatty()))
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"free cooling to s = {summary['s']:g} (t = {summary['t']:.4g}) on "
              f"{summary['nx']} x {summary['nv']} cells: T = {summary['temperature']:.4g} "
              f"({summary['temperature_over_haff']:.4g} x Haff's law), densest cell "
              f"{summary['max_density']:.3g} x the mean; wrote {out} and PNGs")
    return 1 if summary.get("stopped") else 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command == "steady":
            return _cmd_steady(args)
        if args.command == "modes":
            return _cmd_modes(args)
        if args.command == "snapshots":
            return _cmd_snapshots(args)
        return _cmd_run(args)
    except UsageError as exc:
        print(f"kinetic: error: {exc}", file=sys.stderr)
    except (ParameterError, ConfigError, OSError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"kinetic: error: {msg}", file=sys.stderr)
    except MemoryError:
        print("kinetic: error: out of memory; use a smaller grid (nv)", file=sys.stderr)
    except (FloatingPointError, RuntimeError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"kinetic: error: {msg}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("kinetic: interrupted; the output file holds the last checkpoint",
              file=sys.stderr)
        return 130
    return 2


if __name__ == "__main__":
    sys.exit(main())
