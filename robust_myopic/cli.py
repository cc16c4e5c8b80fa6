"""The ``robust-myopic`` command line (argument parsing only; the work is in ``jobs``)."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .errors import RobustMyopicError
from .sim.observation import ERROR_MODELS
from .solvers import available_formulations

#: The shipped cases of ``scenario NAME`` (the same as ``jobs.SCENARIOS``; kept here so that
#: parsing imports no job).
CASE_NAMES = ("unicycle", "vanderpol", "aircraft", "quadrotor")

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``robust-myopic``."""
    parser = argparse.ArgumentParser(
        prog="robust-myopic",
        description="Robust myopic control with exact and conic solvers "
        "(Ge, Ornik & Topcu, AAS 18-253).",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"robust-myopic {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    _scenario_commands(sub)
    _case_command(sub)
    _study_commands(sub)
    _compare_command(sub)
    return parser


def _command(sub: Any, name: str, help: str,
             out_help: str = "output folder (default ./results)") -> argparse.ArgumentParser:
    """A subcommand with its ``--out`` folder (every subcommand writes its files there)."""
    command: argparse.ArgumentParser = sub.add_parser(name, help=help)
    command.add_argument("--out", type=Path, default=Path("results"), help=out_help)
    return command


def _formulation_option(command: Any, default: Any, several: bool = True,
                        default_text: str | None = None) -> None:
    """The one spelling of a formulation choice: ``--formulation NAME [NAME ...]`` (one name
    where the command runs one), ``box-socp`` by default and the exact reference by name
    (``sampling``); ``--formulations`` stays a hidden alias."""
    shown = default_text or (default if isinstance(default, str) else " ".join(default))
    many = " ... (several, or 'all')" if several else ""
    help_ = (f"formulation{many}: one of {available_formulations()} (default {shown}; the "
             "exact reference is 'sampling')")
    if several:
        command.add_argument("--formulation", nargs="+", default=default, metavar="NAME",
                             help=help_)
        command.add_argument("--formulations", dest="formulation", nargs="+",
                             help=argparse.SUPPRESS)
    else:
        command.add_argument("--formulation", default=default, metavar="NAME", help=help_)


def _memory_options(parser: Any, memory_default: str) -> None:
    """``--memory`` / ``--no-memory`` and ``--model-window`` of the robust controller."""
    parser.add_argument("--memory", action=argparse.BooleanOptionalAction, default=None,
                        help="the robust controller carries its consistent set across cycles "
                        f"({memory_default})")
    parser.add_argument("--model-window", type=int, default=1, metavar="W",
                        help="the robust controller identifies its model from the last W "
                        "cycles (default 1: one cycle, the paper)")


def _scenario_commands(sub: Any) -> None:
    """``demo``, ``example1`` and ``asteroid``."""
    _command(sub, "demo", help="run the main job (Example 1 and a short Bennu landing, "
                          "nominal vs robust)")

    ex1 = _command(sub, "example1", help="the paper's Example 1 (Figs. s1, s2)")
    ex1.add_argument("--errors", type=float, nargs="*", default=[], metavar="E",
                     help="observation errors e on x2 (m); each runs nominal and robust")
    ex1.add_argument("--delta-ratio", type=float, default=1.5,
                     help="robust bound Δ = ratio × e (default 1.5, as in the paper)")
    ex1.add_argument("--error-model", choices=list(ERROR_MODELS), default="constant",
                     help="observation-error model (default constant, as in the paper)")
    _formulation_option(ex1, "box-socp", several=False)
    ex1.add_argument("--solver", default=None, help="numerical solver of a conic formulation")
    ex1.add_argument("--seed", type=int, default=0, help="seed of random error models")
    ex1.add_argument("--codegen-dir", type=Path, nargs="+", default=None, metavar="DIR",
                     help="with --solver CODEGEN: export directories (robust-myopic export), "
                     "one per controller (nominal, robust) run")
    _memory_options(ex1, "adds example1_memory.png; default off, the paper")
    ast = _command(sub, "asteroid", help="the paper's Bennu landing (polyhedral gravity)")
    ast.add_argument("--errors", type=float, nargs="*", default=[1.0, 2.0, 3.0, 4.0],
                     metavar="E", help="observation errors e on z (m); default 1 2 3 4")
    ast.add_argument("--delta-ratio", type=float, default=2.0,
                     help="robust bound Δ = ratio × e (default 2, as in the paper)")
    _formulation_option(ast, ["box-socp"])
    ast.add_argument("--shape", default=None, metavar="PATH",
                     help="OBJ shape model (default: the generated Bennu-sized ellipsoid)")
    ast.add_argument("--shape-units", choices=["km", "m"], default="km",
                     help="units of the OBJ coordinates (default km)")
    ast.add_argument("--approach-ring", type=float, nargs=3, default=None,
                     metavar=("DISTANCE", "RADIUS", "COUNT"),
                     help="approach guard: a ring of COUNT balls of RADIUS m centred DISTANCE m "
                     "from the site, seen by the controller only (default off)")
    guard = ast.add_mutually_exclusive_group()
    guard.add_argument("--approach-guard", type=float, nargs=3, default=None,
                       metavar=("APEX", "SLOPE", "HEIGHT"),
                       help="the robust controller's glideslope guard about the site: apex "
                       "radius (m), slope, height (m) (default 2 1 4)")
    guard.add_argument("--no-approach-guard", action="store_true",
                       help="no glideslope guard (the paper's robust controller)")
    ast.add_argument("--error-model", choices=list(ERROR_MODELS), default="constant",
                     help="observation-error model (default constant, as in the paper)")
    ast.add_argument("--aim-depth", type=float, default=None, metavar="RATIO",
                     help="the robust controller aims RATIO x delta below the site along the "
                     "aim axis (default 1: drives every consistent trajectory into the "
                     "surface; 0: at the site, the paper's aim)")
    ast.add_argument("--aim-axis", choices=("error", "normal"), default=None,
                     help="the robust controller's aim axis and landing-error frame: 'error' "
                     "(default) the observation error's axis, the landing error measured in "
                     "the oblique frame of it and the site's plane; 'normal' the site's "
                     "normal and the Euclidean error (the aim before)")
    ast.add_argument("--no-side-information", dest="side_information", action="store_false",
                     help="the robust lander without its side information: the certificate "
                     "covers observation error on an exactly control-affine model only")
    _memory_options(ast, "adds asteroid_<formulation>_memory.png; default on with side "
                    "information")


def _case_command(sub: Any) -> None:
    """``scenario NAME``: a shipped standard case."""
    case = _command(sub, "scenario", help="a shipped standard case (unicycle: the reach-avoid "
                    "scene; vanderpol, aircraft: the cases of Ornik, Israel & Topcu; quadrotor: "
                    "DaTaControl's planar quadrotor under a ceiling): robust "
                    "(and without memory), nominal, perfect observations")
    case.add_argument("name", choices=list(CASE_NAMES), help="the case")
    case.add_argument("--errors", type=float, nargs="+", default=[0.3, 0.6, 1.0], metavar="E",
                      help="error bounds e in the case's units; the robust bound is Δ = e "
                      "(default 0.3 0.6 1.0)")
    case.add_argument("--error-model", choices=list(ERROR_MODELS), nargs="+",
                      default=None, help="observation-error models (default: the case's; "
                      "unicycle uniform, the others constant uniform adversarial)")
    _formulation_option(case, "box-socp", several=False)
    case.add_argument("--solver", default=None, help="numerical solver of a conic formulation")
    case.add_argument("--seed", type=int, default=0, help="first seed of random error models")
    case.add_argument("--seeds", type=int, default=1,
                      help="seeds per error and error model (default 1)")
    case.add_argument("--cycles", type=int, default=None,
                      help="cycles per run (default: the case's; unicycle 50, quadrotor 200, "
                      "others 40)")
    case.add_argument("--no-memory-off", dest="memory_off", action="store_false", default=None,
                      help="skip the robust runs with memory off (made by default for the "
                      "unicycle only)")
    case.add_argument("--memory-off", dest="memory_off", action="store_true",
                      help="also run the robust controller with memory off")
    case.add_argument("--no-nominal", dest="nominal", action="store_false",
                      help="skip the nominal runs")


def _study_commands(sub: Any) -> None:
    """``bench``, ``campaign``, ``validate`` and ``export``."""
    bench = _command(sub, "bench", help="solver-timing benchmarks")
    bench.add_argument("--quick", action="store_true",
                       help="small configuration (under a minute on 2 cores)")
    _formulation_option(bench, None,
                        default_text="the exact reference and every conic formulation")
    bench.add_argument("--codegen", type=Path, default=None, metavar="DIR",
                       help="also time the generated C solver (needs the [codegen] extra) on "
                       "every cycle of a robust Example 1 run and a robust landing; the "
                       "exports are read from DIR/example1 and DIR/asteroid, generated there "
                       "when missing")
    bench.add_argument("--only-codegen", action="store_true",
                       help="with --codegen: run only the generated-solver section")

    export = _command(sub, "export", help="generate the conic decision as library-free C "
                      "(cvxpygen + QOCO; needs the [codegen] extra)",
                      out_help="export directory (default ./results)")
    export.add_argument("--scenario", choices=["example1", "asteroid"], required=True)
    export.add_argument("--formulation", required=True,
                        help="an SOCP formulation: box-socp, ellipsoid-socp or cutting-set")
    export.add_argument("--controller", choices=["robust", "nominal"], default="robust")
    export.add_argument("--delta", type=float, default=None,
                        help="robust bound Δ (default 2 for example1, 4 for asteroid; any "
                        "Δ > 0 gives the same solver)")
    export.add_argument("--slots", type=int, default=None,
                        help="robust half-space slots of the generated problem (default: "
                        "every row, so every cycle fits)")
    export.add_argument("--march", choices=["portable", "native"], default="portable",
                        help="instruction set of the C library: portable (default; the same "
                        "results on every machine of the architecture) or native (the build "
                        "machine's vector instructions)")

    _campaign_command(sub)

    val = _command(sub, "validate", help="validate conic formulations against the exact solver")
    val.add_argument("--instances", type=int, default=200,
                     help="number of seeded random instances (default 200)")
    val.add_argument("--seed", type=int, default=0, help="seed of the first instance")
    _formulation_option(val, None, default_text="every conic formulation")
    val.add_argument("--example1-errors", type=float, nargs="*",
                     default=[0.0, 0.5, 1.0, 1.5, 2.0, 2.5], metavar="E",
                     help="Example 1 runs whose every cycle is validated (0 = perfect)")
    val.add_argument("--example1-cycles", type=int, default=None,
                     help="cycles of each Example 1 run (default: the scenario's 40)")
    val.add_argument("--landing-errors", type=float, nargs="*", default=[2.0, 4.0],
                     metavar="E", help="robust default-body landings (Δ = 2e) whose every "
                     "cycle is validated (default 2 4)")
    val.add_argument("--landing-instances", type=int, default=20,
                     help="seeded random landing instances (default 20)")
    val.add_argument("--model-error-instances", type=int, default=50,
                     help="seeded random instances with side information, the check points "
                          "inflated by the model-error radius (default 50)")
    val.add_argument("--squashed-instances", type=int, default=50,
                     help="seeded random instances whose probes are a simplex squashed to "
                          "condition number 10 or 30 and rotated (default 50)")
    val.add_argument("--solver", default=None, help="numerical solver (default CLARABEL)")
    val.add_argument("--codegen-dir", type=Path, default=None, metavar="DIR",
                     help="with --solver CODEGEN: the export directory of the validated "
                     "formulation (every validated problem must have its structure)")


def _campaign_command(sub: Any) -> None:
    """``campaign``."""
    camp = _command(sub, "campaign", help="Monte Carlo safety campaign (resumable)",
                    out_help="output folder (default ./results); rerun to resume")
    camp.add_argument("--scenario", choices=["example1", "asteroid"], required=True)
    camp.add_argument("--runs", type=int, required=True, help="number of campaign runs")
    camp.add_argument("--seed", type=int, default=0, help="campaign seed")
    _formulation_option(camp, ["box-socp"])
    camp.add_argument("--executor", choices=["serial", "process", "dask"], default="process",
                      help="where runs execute (default a local process pool)")
    camp.add_argument("--scheduler", default=None, metavar="ADDRESS",
                      help="Dask scheduler address (default: a LocalCluster)")
    camp.add_argument("--workers", type=int, default=None, help="worker processes")
    camp.add_argument("--cycles", type=int, default=None,
                      help="cycles per run (default: the scenario's)")
    camp.add_argument("--sampling-options", type=json.loads, default=None, metavar="JSON",
                      help='options of the exact sampling solver, e.g. \'{"grid_budget": 400}\'')
    camp.add_argument("--no-side-information", dest="side_information", action="store_false",
                      help="run the robust lander without its side information (the "
                           "certificate then covers observation error only)")
    _memory_options(camp, "default: the scenario's, Example 1 off, the lander on with its "
                    "side information")
    camp.add_argument("--controllers", type=lambda s: s.split(","), default=["nominal", "robust"],
                      metavar="LIST", help="controllers to run, comma separated (default "
                      "nominal,robust)")
    camp.add_argument("--theorem1-runs", type=int, default=0,
                      help="Example 1 runs of the Theorem 1 check (default 0)")


def _compare_command(sub: Any) -> None:
    """``compare``: robust-myopic against do-mpc's robust multi-stage NMPC."""
    cmp = _command(sub, "compare", help="robust-myopic (learning on the fly) against do-mpc's "
                   "robust multi-stage NMPC given the true model, on Example 1 and the unicycle "
                   "scene, the same observation errors (the NMPC needs the [compare] extra)")
    cmp.add_argument("--quick", action="store_true",
                     help="CI size: one error per scene, one seed, 16 / 8 cycles")
    cmp.add_argument("--scenes", nargs="+", default=None, metavar="NAME",
                     help="scenes: example1, unicycle (default both)")
    cmp.add_argument("--example1-errors", type=float, nargs="+", default=None, metavar="E",
                     help="Example 1's error bounds e on x2 (m; 0: perfect observations; "
                     "default 0.5 1.5, --quick 0.5)")
    cmp.add_argument("--unicycle-errors", type=float, nargs="+", default=None, metavar="E",
                     help="the unicycle's error bounds e per position component (m; default "
                     "0.3 0.6 1.0, --quick 0.6)")
    cmp.add_argument("--error-model", choices=list(ERROR_MODELS), nargs="+",
                     default=["constant", "uniform"],
                     help="observation-error models (default constant uniform)")
    cmp.add_argument("--seed", type=int, default=0, help="first seed of random error models")
    cmp.add_argument("--seeds", type=int, default=None,
                     help="seeds per error of a random error model (default 3, --quick 1)")
    cmp.add_argument("--cycles", type=int, default=None,
                     help="cycles per run (default: the scene's, 40 and 50; --quick 16 and 8)")
    cmp.add_argument("--controllers", nargs="+", default=None, metavar="NAME",
                     help="robust-myopic and / or do-mpc (default both)")
    _formulation_option(cmp, "box-socp", several=False)


def _compare(jobs: Any, args: argparse.Namespace, argv: Sequence[str]) -> None:
    """Call the compare job with the parsed arguments."""
    errors = {name: values for name, values in (("example1", args.example1_errors),
                                                ("unicycle", args.unicycle_errors))
              if values is not None}
    optional = {k: tuple(v) for k, v in (("scenes", args.scenes),
                                         ("controllers", args.controllers)) if v is not None}
    jobs.compare_job(args.out, errors=errors, error_models=args.error_model, seed=args.seed,
                     seeds=args.seeds, cycles=args.cycles, formulation=args.formulation,
                     quick=args.quick, command_line=f"robust-myopic {shlex.join(argv)}",
                     **optional)


def _names(chosen: list[str] | None) -> list[str] | None:
    """The formulations of ``--formulation`` (``all``: every registered one)."""
    return available_formulations() if chosen == ["all"] else chosen


def _run(jobs: Any, args: argparse.Namespace, argv: list[str]) -> int:
    """Dispatch the parsed command to its job."""
    if args.command == "demo":
        jobs.demo_job(args.out)
    elif args.command == "example1":
        jobs.example1_job(
            args.out, errors=args.errors, delta_ratio=args.delta_ratio,
            error_model=args.error_model, formulation=args.formulation,
            solver=args.solver, seed=args.seed, codegen_dirs=args.codegen_dir,
            memory=args.memory, model_window=args.model_window,
        )
    elif args.command == "asteroid":
        jobs.asteroid_job(
            args.out, errors=args.errors, delta_ratio=args.delta_ratio,
            formulations=_names(args.formulation) or ["box-socp"],
            shape=args.shape, shape_units=args.shape_units, error_model=args.error_model,
            approach_ring=args.approach_ring,
            approach_guard="off" if args.no_approach_guard else args.approach_guard,
            aim_depth=args.aim_depth, aim_axis=args.aim_axis,
            side_information=args.side_information, memory=args.memory,
            model_window=args.model_window,
        )
    elif args.command == "scenario":
        jobs.scenario_job(
            args.out, args.name, errors=args.errors, error_models=args.error_model,
            formulation=args.formulation, solver=args.solver, seed=args.seed,
            seeds=args.seeds, cycles=args.cycles, memory_off=args.memory_off,
            nominal=args.nominal,
        )
    elif args.command == "bench":
        jobs.bench_job(args.out, quick=args.quick,
                       formulations=_names(args.formulation) or jobs.BENCH_FORMULATIONS,
                       codegen=args.codegen, only_codegen=args.only_codegen)
    elif args.command == "campaign":
        jobs.campaign_job(
            args.out, scenario=args.scenario, runs=args.runs, seed=args.seed,
            formulations=_names(args.formulation) or ["box-socp"], executor=args.executor,
            scheduler=args.scheduler,
            workers=args.workers, cycles=args.cycles, theorem1_runs=args.theorem1_runs,
            sampling_options=args.sampling_options,
            side_information=args.side_information, memory=args.memory,
            model_window=args.model_window, controllers=args.controllers,
        )
    elif args.command == "validate":
        jobs.validate_job(
            args.out, instances=args.instances, seed=args.seed,
            formulations=_names(args.formulation) or jobs.CONIC,
            example1_errors=args.example1_errors, example1_cycles=args.example1_cycles,
            landing_errors=args.landing_errors, landing_instances=args.landing_instances,
            solver=args.solver, codegen_dir=args.codegen_dir,
            model_error_instances=args.model_error_instances,
            squashed_instances=args.squashed_instances,
        )
    elif args.command == "compare":
        _compare(jobs, args, argv)
    elif args.command == "export":
        jobs.export_job(args.out, scenario=args.scenario, formulation=args.formulation,
                        controller=args.controller, delta=args.delta, slots=args.slots,
                        march=args.march)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point. Returns the process exit code."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    from . import jobs
    from .jobs.provenance import command_line

    try:
        with command_line(argv):
            return _run(jobs, args, argv)
    except RobustMyopicError as exc:
        print(f"robust-myopic {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        note = ""
        if args.command == "campaign":
            kept = len(list((Path(args.out) / "runs").glob(f"{args.scenario}-*.json")))
            note = (f"; {kept} finished runs are kept in {Path(args.out) / 'runs'}: run the same "
                    "command again to resume")
        print(f"robust-myopic {args.command}: interrupted{note}", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
