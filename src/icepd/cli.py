"""Command line: ``icepd run | info | plot | validate | sweep | bench | cases``.

Thin: parses arguments, calls the library, prints.  Invalid input (case,
command line, files named in them) exits with status 2 and one message naming
the key or file, before any work starts and without creating a run
directory.  An existing run directory is never replaced without
``--overwrite``.  An internal error (a bug) prints one line and the file
holding its traceback, exit status 1.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

EXIT_BAD_INPUT = 2
OPTIONAL_MODULES = {"skfem": "icepd[fem]", "dask": "icepd[sweep]", "distributed": "icepd[sweep]"}
SHIPPED_HELP = (
    "{kind} file (TOML), or the name of a shipped {kind} (icepd cases lists them); "
    "an existing file of that name wins over the shipped one"
)


def _case_args(p: argparse.ArgumentParser, optional: bool = False) -> None:
    p.add_argument("case", help=SHIPPED_HELP.format(kind="case"), **({"nargs": "?"} if optional else {}))
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a case value, e.g. --set grid.nx=100 (repeatable)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="icepd", description="Peridynamic fracture of polycrystalline ice.")
    parser.add_argument("--version", action="version", version=f"icepd {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("run", help="run a case and write a run directory")
    _case_args(p, optional=True)
    p.add_argument("--out", help="run directory (default runs/CASE_NAME)")
    p.add_argument(
        "--resume",
        metavar="RUN_DIR",
        help="continue a stopped run from its checkpoint (the --out it was given; the case comes from the checkpoint)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="skip PNG figures")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run directory (atomically, once done)")

    p = sub.add_parser("info", help="size of a case without running it")
    _case_args(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--plot", metavar="PNG", help="draw the set-up (plate, layers, loads, notches, grains)")

    p = sub.add_parser("plot", help="redraw the figures of a run directory")
    p.add_argument("run_dir")

    p = sub.add_parser("animate", help="GIF of damage over time from a run's snapshots")
    p.add_argument("run_dir")
    p.add_argument("--out", help="GIF file (default RUN_DIR/damage.gif)")
    p.add_argument("--fps", type=int, default=8, help="frames per second (default 8)")
    p.add_argument("--frame", metavar="PNG", help="also write one frame (the last, or --frame-index) as a PNG")
    p.add_argument("--frame-index", type=int, default=-1, help="snapshot index of --frame (default -1: the last)")
    p.add_argument("--around", type=float, metavar="M", help="show only the ice within M metres of the indenters")

    p = sub.add_parser("validate", help="peridynamics (ADR) against FEM on the same case")
    _case_args(p)
    p.add_argument("--out", help="output directory (default runs/CASE_NAME-validation)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output directory")
    p.add_argument("--quiet", action="store_true")

    p = sub.add_parser("sweep", help="run a parameter sweep on Dask")
    p.add_argument("sweep", help=SHIPPED_HELP.format(kind="sweep"))
    p.add_argument("--out", help="sweep directory (default from the sweep file)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler")
    p.add_argument("--workers", type=int, help="local cluster: number of worker processes")
    p.add_argument("--quiet", action="store_true")

    p = sub.add_parser("bench", help="measure bond updates per second")
    p.add_argument("--quick", action="store_true", help="small sizes, few steps")
    p.add_argument("--json", action="store_true")
    p.add_argument("--sizes", type=int, nargs="+", help="grid sizes N (default 100 200 400)")
    p.add_argument(
        "--quasistatic",
        action="store_true",
        help="the quasi-static strength tests instead: centre crack (N x N, default 100 200) to complete "
        "failure and the three-point bending beam",
    )
    p.add_argument(
        "--cascade",
        choices=("global", "local"),
        default="global",
        help="--quasistatic: how snap-back rounds re-equilibrate (solver.cascade)",
    )
    p = sub.add_parser("cases", help="list the shipped cases and sweeps, or copy one out to edit")
    p.add_argument(
        "--copy",
        nargs=2,
        metavar=("NAME", "DIR"),
        help="write the shipped case or sweep NAME (and the files it refers to) into DIR; never overwrites",
    )
    return parser


def _version() -> str:
    from icepd import __version__

    return __version__


def _load(args):
    from icepd.case import load_case

    return load_case(args.case, args.overrides)


def _announce_compile(quiet: bool, case) -> None:
    """Say on stderr that the kernels of ``case`` compile (a cold cache), unless ``quiet``."""
    if quiet:
        return
    if case.solver.kind == "dynamic" and not case.indenter:
        from icepd.driver.warm_up import run_kernels
        from icepd.kernels.cache import has_current_entry

        cold = not all(has_current_entry(k) for k in run_kernels(case))
    else:
        from icepd.kernels.cache import kernels_cached

        cold = not kernels_cached()
    if cold:
        print("compiling numba kernels (first run only; cached afterwards) ...", file=sys.stderr, flush=True)


def cmd_run(args) -> int:
    from icepd.case import CaseError
    from icepd.driver.background import start_background
    from icepd.driver.report import run_report
    from icepd.driver.resume import refuse_stopped_run, resume_case
    from icepd.output.run_dir import check_out_dir, default_out
    from icepd.solvers import checkpoint

    if args.resume:
        out = Path(args.resume)
        if args.out and Path(args.out) != out:
            raise CaseError(f"--out {args.out}: --resume continues the run directory it names ({out}); leave out --out")
        case = resume_case(out, args.case, args.overrides)
    elif args.case is None:
        raise CaseError("case: a case file is required (or --resume RUN_DIR to continue a stopped run)")
    else:
        case = _load(args)
        out = Path(args.out) if args.out else default_out(case.name)
        refuse_stopped_run(out, getattr(args, "overwrite", False))
        check_out_dir(out, args.overwrite)
    args.background = start_background(case, figures=case.output.figures and not args.no_figures)
    from icepd.driver.runner import run
    from icepd.driver.warm_up import start_warm_up
    from icepd.model import build_model
    from icepd.solvers.explicit import check_time_step

    start_warm_up(case, args.background)  # a cold cache: the node kernels compile there meanwhile
    model = build_model(case)
    if case.solver.kind == "dynamic":
        check_time_step(model, case.solver.dt)
    _announce_compile(args.quiet, case)
    if args.resume and not args.quiet:
        meta = checkpoint.read_meta(checkpoint.checkpoint_path(out))
        unit = "load step" if case.solver.kind == "quasistatic" else "step"
        print(f"resuming {out} after {unit} {meta['step']} of {meta['steps']}", file=sys.stderr, flush=True)
    try:
        result = run(
            case,
            out,
            quiet=args.quiet,
            model=model,
            figures=not args.no_figures,
            resume=bool(args.resume),
            background=args.background,
        )
    except checkpoint.Interrupted as stop:
        print(f"icepd: {stop}\n  resume with: {stop.resume_command()}", file=sys.stderr, flush=True)
        return checkpoint.EXIT_INTERRUPTED
    for line in run_report(result.summary, out, pictures=case.output.figures and not args.no_figures):
        print(line)
    return 0


def cmd_info(args) -> int:
    from icepd.driver.runner import info
    from icepd.figures.draw import check_figure_path
    from icepd.model import build_model

    case = _load(args)
    if args.plot:
        check_figure_path(Path(args.plot), "--plot")
    model = build_model(case)
    data = info(case, model)
    if args.plot:
        from icepd.figures.run import plot_setup

        data["plot"] = str(plot_setup(model, Path(args.plot)))
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        classes = data.pop("bond_classes")
        for key, value in data.items():
            print(f"{key:>26}: {value:.6g}" if isinstance(value, float) else f"{key:>26}: {value}")
        print("bond classes (code, kind, c in N/m^6, critical stretch, bonds):")
        for c in classes:
            print(f"  {c['code']:>4}  {c['kind']:<16} {c['c']:.4e}  {c['s0']:.4g}  {c['bonds']}")
    return 0


def cmd_animate(args) -> int:
    from icepd.figures.animate import AnimateError, animate_run

    try:
        out = animate_run(
            Path(args.run_dir),
            Path(args.out) if args.out else None,
            fps=max(1, args.fps),
            frame_png=Path(args.frame) if args.frame else None,
            frame=args.frame_index,
            around=args.around,
        )
    except AnimateError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(out)
    if args.frame:
        print(args.frame)
    return 0


def cmd_plot(args) -> int:
    from icepd.case import CaseError
    from icepd.figures.run import plot_run_dir

    run_dir = Path(args.run_dir)
    if not (run_dir / "result.h5").is_file():
        raise CaseError(f"{run_dir}: not a run directory (no result.h5); give the directory a run wrote")
    try:
        import h5py

        with h5py.File(run_dir / "result.h5", "r") as f:
            _ = f.attrs["case"], f["x"]
    except (OSError, KeyError) as exc:
        raise CaseError(f"{run_dir / 'result.h5'}: not a readable icepd result file ({exc})") from None
    for path in plot_run_dir(run_dir):
        print(path)
    return 0


def cmd_validate(args) -> int:
    from icepd.output.run_dir import check_out_dir, default_out
    from icepd.studies.validate import validate

    case = _load(args)
    out = Path(args.out) if args.out else default_out(case.name, "-validation")
    check_out_dir(out, args.overwrite)
    _announce_compile(args.quiet, case)
    report = validate(case, out, quiet=args.quiet)
    for comp in ("u_x", "u_y"):
        r = report[comp]
        print(
            f"{comp}: rel. L2 error {r['rel_l2'] * 100:.2f}%, max abs error {r['max_abs_error']:.3g} m "
            f"(max |FEM| {r['max_abs_fem']:.3g} m)"
        )
    for law, r in report.get("real_ice", {}).get("laws", {}).items():
        print(
            f"against real-ice FEM (full Q, exact angles), {law} law: u_x {r['u_x']['rel_l2'] * 100:.2f}%, "
            f"u_y {r['u_y']['rel_l2'] * 100:.2f}%"
        )
    print(f"  results: {out}/ (validation.json, maps and profiles)")
    return 0


def cmd_sweep(args) -> int:
    from icepd.case import CaseError
    from icepd.studies.sweep import check_runs, load_sweep, run_sweep

    if args.workers is not None and args.workers < 1:
        raise CaseError(f"--workers: must be >= 1, got {args.workers}")
    spec = load_sweep(args.sweep)
    check_runs(spec)
    if args.out and Path(args.out).exists() and not Path(args.out).is_dir():
        raise CaseError(f"--out {args.out}: exists and is not a directory; a sweep directory is needed")
    table = run_sweep(spec, out=args.out, scheduler=args.scheduler, workers=args.workers, quiet=args.quiet)
    print(f"sweep: {table['done']} done, {table['failed']} failed, table {table['csv']}")
    return 0 if table["failed"] == 0 else 1


def cmd_cases(args) -> int:
    from icepd.case.shipped import COMMAND, KINDS, copy_shipped, shipped

    if args.copy:
        for path in copy_shipped(*args.copy):
            print(path)
        return 0
    entries = shipped()
    width = max(len(s.name) for s in entries)
    for kind, folder in KINDS.items():
        print(f"{folder} ({COMMAND[kind]} NAME):")
        for s in entries:
            if s.kind == kind:
                print(f"  {s.name:<{width}}  {s.description}")
    print("copy one to edit: icepd cases --copy NAME DIR")
    return 0


def cmd_bench(args) -> int:
    from icepd.studies.bench import main as bench_main

    if args.quasistatic:
        from icepd.studies.bench_cases import quasistatic_main

        return quasistatic_main(quick=args.quick, as_json=args.json, sizes=args.sizes, cascade=args.cascade)
    return bench_main(quick=args.quick, as_json=args.json, sizes=args.sizes)


COMMANDS = {
    "run": cmd_run,
    "info": cmd_info,
    "plot": cmd_plot,
    "validate": cmd_validate,
    "sweep": cmd_sweep,
    "bench": cmd_bench,
    "animate": cmd_animate,
    "cases": cmd_cases,
}


def main(argv=None) -> int:
    """Entry point; returns the exit status (2: bad input, 1: internal error or a failed sweep run)."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse printed the usage and the error (status 2), or --help (0)
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    args.background = None  # icepd run may start one (cmd_run); closed here whatever happens
    from icepd.case import CaseError

    try:
        return COMMANDS[args.command](args)
    except CaseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader of our output went away (icepd info CASE | head): not a bug
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so that the interpreter's final flush does not fail again
        return 1
    except MemoryError:
        print(
            "error: out of memory; choose smaller grid.nx and grid.ny (icepd info CASE gives the estimate)",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    except Exception as exc:  # a bug: one line for the user, the traceback in a file
        extra = OPTIONAL_MODULES.get((exc.name or "").split(".")[0]) if isinstance(exc, ModuleNotFoundError) else None
        if extra is not None:  # not a bug: an optional dependency is not installed
            print(
                f"error: icepd {args.command} needs {exc.name}, an optional dependency: pip install '{extra}'",
                file=sys.stderr,
            )
            return EXIT_BAD_INPUT
        where = _write_traceback(argv)
        text = (str(exc).strip().splitlines() or [""])[0]
        print(
            f"icepd: internal error (a bug, not your input): {type(exc).__name__}: {text}; full traceback in {where}",
            file=sys.stderr,
        )
        return 1
    finally:
        if args.background is not None:
            args.background.close()


def _write_traceback(argv) -> str:
    """Write the current exception's traceback to a temporary file; returns its path."""
    import tempfile
    import traceback

    fd, path = tempfile.mkstemp(prefix="icepd-traceback-", suffix=".txt")
    with open(fd, "w") as f:
        f.write(f"icepd {_version()}: {' '.join(sys.argv[:1] + list(sys.argv[1:] if argv is None else argv))}\n\n")
        traceback.print_exc(file=f)
    return path


def console() -> None:
    """The ``icepd`` command: :func:`main`, exit with its status.

    After ``icepd run`` the process ends at once (``os._exit``, streams
    flushed): every file is written and closed by then, and the interpreter's
    own shutdown (freeing numba's compiled code and the OpenMP threads) took
    0.25-0.4 s of the main job's 5 s.
    """
    status = main()
    if sys.argv[1:2] == ["run"]:
        import os

        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)


if __name__ == "__main__":
    console()
