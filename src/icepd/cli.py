"""Command line: ``icepd run | info | plot | validate | sweep | bench``.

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
import sys
from pathlib import Path

EXIT_BAD_INPUT = 2
OUTPUT_MARKERS = ("summary.json", "result.h5", "case.toml", "validation.json")  # files icepd writes
OPTIONAL_MODULES = {"skfem": "icepd[fem]", "dask": "icepd[sweep]", "distributed": "icepd[sweep]"}


def _case_args(p: argparse.ArgumentParser, optional: bool = False) -> None:
    p.add_argument("case", help="case file (TOML)", **({"nargs": "?"} if optional else {}))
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

    p = sub.add_parser("validate", help="peridynamics (ADR) against FEM on the same case")
    _case_args(p)
    p.add_argument("--out", help="output directory (default runs/CASE_NAME-validation)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output directory")
    p.add_argument("--quiet", action="store_true")

    p = sub.add_parser("sweep", help="run a parameter sweep on Dask")
    p.add_argument("sweep", help="sweep file (TOML)")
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
    from icepd.driver.resume import resume_case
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
        _refuse_stopped_run(out, getattr(args, "overwrite", False))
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
        step = checkpoint.read_meta(checkpoint.checkpoint_path(out))["step"]
        print(f"resuming {out} after step {step} of {case.solver.steps}", file=sys.stderr, flush=True)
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
    s = result.summary
    print(f"{case.name}: {s['kind']} run, {s['nodes']} nodes, {s['bonds']} bonds")
    if s["kind"] == "static":
        state = "converged" if s["converged"] else "NOT converged"
        print(f"  ADR {state} in {s['iterations']} iterations, residual {s['residual']:.2e}")
    elif s["kind"] == "quasistatic":
        for line in report_lines(s):
            print(f"  {line}")
    else:
        print(
            f"  {s['steps']} steps of {s['dt']:.3g} s, {s['broken_bonds']} bonds broken, "
            f"energy balance error {s['energy_balance_error']:.2e}"
        )
        for key in ("intergranular_fraction", "damaged_area_fraction", "gb_bond_share"):
            if key in s and s[key] is not None:
                print(f"  {key.replace('_', ' ')}: {s[key]:.4g}")
        _print_crack_speeds(s)
    if "compile_seconds" in s:
        print(f"  compile: {s['compile_seconds']:.1f} s (numba kernels compiled, or loaded from numba's cache)")
    print(
        f"  {s['bond_updates_per_second'] / 1e6:.0f} million bond updates per second over "
        f"{s['solver_seconds']:.1f} s of solver work, {s['wall_seconds']:.1f} s wall"
    )
    print(f"  results: {out}/ (result.h5, fields.vtu, summary.json)")
    if case.output.figures and not args.no_figures:
        pngs = ", ".join(sorted(p.name for p in out.glob("*.png")))
        print(f"  pictures: {out}/ ({pngs})")
    return 0


def _print_crack_speeds(s: dict) -> None:
    """Crack speeds with their uncertainty and window; coalescence jumps apart (metrics.py)."""
    if s.get("max_crack_speed") is not None:
        mean = (
            ""
            if s.get("mean_crack_speed") is None
            else (f", mean {s['mean_crack_speed']:.0f} +- {s['mean_crack_speed_error']:.0f}")
        )
        print(
            f"  crack speed: max {s['max_crack_speed']:.0f} +- {s['max_crack_speed_error']:.0f} m/s{mean} "
            f"(fits over {s['crack_speed_window'] * 1e6:.2g} us; Rayleigh speed {s['rayleigh_speed']:.0f} m/s)"
        )
    jumps = s.get("coalescence") or []
    if jumps:
        big = max(jumps, key=lambda ev: ev["length"])
        print(
            f"  coalescence: {len(jumps)} jump(s) of the crack tip (damage ahead linking up, not a speed); "
            f"largest {big['length'] * 1e3:.2f} mm at {big['time'] * 1e6:.2f} us"
        )


def default_out(name: str, suffix: str = "") -> Path:
    """``runs/NAME``: the run directory when no ``--out`` is given; NAME must be a plain name."""
    from icepd.case import CaseError

    if not name or name in (".", "..") or any(c in name for c in "/\\\0"):
        raise CaseError(
            f"name: {name!r} cannot name the run directory runs/NAME (no /, \\ or ..); "
            "choose another name or give --out"
        )
    return Path("runs") / f"{name}{suffix}"


def check_figure_path(path: Path, flag: str) -> None:
    """:class:`CaseError` unless a figure can be written to ``path`` (format, folder)."""
    from matplotlib.backend_bases import FigureCanvasBase

    from icepd.case import CaseError

    formats = FigureCanvasBase.get_supported_filetypes()
    if path.suffix.lstrip(".").lower() not in formats:
        raise CaseError(
            f"{flag} {path}: unknown figure format {path.suffix or '(none)'!r}; "
            f"use one of {', '.join('.' + f for f in sorted(formats))}"
        )
    if path.is_dir():
        raise CaseError(f"{flag} {path}: is a directory; give a file name, e.g. setup.png")
    if not path.absolute().parent.is_dir():
        raise CaseError(f"{flag} {path}: the folder {path.absolute().parent} does not exist")


def check_out_dir(out: Path, overwrite: bool, flag: str = "--out") -> None:
    """:class:`CaseError` unless a run can write the directory ``out``: an existing,
    non-empty ``out`` needs ``overwrite`` (it is then replaced only once the new
    one is complete); a file in the way or an unwritable parent is refused."""
    import os

    from icepd.case import CaseError

    out = Path(out)
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise CaseError(f"{flag} {out}: exists and is not a directory; choose another {flag}")
        if any(out.iterdir()):
            ours = any((out / name).is_file() for name in OUTPUT_MARKERS)
            if not ours:  # never replace a directory icepd did not write, even with --overwrite
                raise CaseError(
                    f"{flag} {out}: exists and is not an icepd output directory (no "
                    f"{', '.join(OUTPUT_MARKERS)}); choose another {flag}"
                )
            if not overwrite:
                raise CaseError(
                    f"{flag} {out}: exists (an earlier run's results); give --overwrite to "
                    f"replace it, or choose another {flag}"
                )
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise CaseError(f"{flag} {out}: {parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CaseError(f"{flag} {out}: cannot write in {parent} (permission denied)")


def _refuse_stopped_run(out: Path, overwrite: bool) -> None:
    """A fresh run into ``out`` whose stopped run has a checkpoint: refused unless ``overwrite``
    (then the checkpoint is dropped)."""
    from icepd.case import CaseError
    from icepd.solvers import checkpoint

    if not checkpoint.has_checkpoint(out):
        return
    if overwrite:
        checkpoint.discard(out)
        return
    try:
        where = f" (checkpoint after step {checkpoint.read_meta(checkpoint.checkpoint_path(out))['step']})"
    except (OSError, ValueError, KeyError):
        where = ""
    raise CaseError(
        f"--out {out}: a stopped run of this directory can be continued{where}: "
        f"icepd run --resume {out}; to start over instead, give --overwrite (or remove "
        f"{checkpoint.checkpoint_dir(out)})"
    )


def cmd_info(args) -> int:
    from icepd.driver.runner import info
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


def cmd_bench(args) -> int:
    from icepd.studies.bench import main as bench_main

    if args.quasistatic:
        from icepd.studies.bench import quasistatic_main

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


def report_lines(s: dict) -> list[str]:
    """The command line's lines for a quasi-static summary ``s``."""
    lines = [
        f"{s['steps_done']} of {s['load_steps']} load steps to {s['final_displacement']:.4g} m on "
        f"'{s['control_condition']}' ({s['control_component']}); {s['solves']} solves "
        f"({s['solves_per_step']:.1f} per step), {s['cg_iterations']} CG iterations, "
        f"{s['factorisations']} factorisations"
    ]
    if s["peak_force"] is not None:
        lines.append(
            f"peak force {s['peak_force']:.5g} N at {s['displacement_at_peak']:.4g} m; "
            f"fracture work {s['fracture_work']:.4g} J"
        )
    if s.get("strength") is not None:
        lines.append(f"strength ({s['strength_measure'].replace('_', ' ')}): {s['strength'] / 1e6:.4g} MPa")
    lines.append(
        f"{s['broken_bonds']} bonds broken (intergranular fraction "
        + (f"{s['intergranular_fraction']:.3g})" if s["intergranular_fraction"] is not None else "-)")
    )
    if s["unstable_steps"]:
        steps = ", ".join(str(v) for v in s["unstable_steps"][:10]) + (" ..." if len(s["unstable_steps"]) > 10 else "")
        lines.append(
            f"UNSTABLE crack growth (snap-back: bonds broke at a fixed displacement and the force "
            f"dropped) in steps {steps}"
        )
    if s["complete_failure"]:
        lines.append(
            f"complete failure in step {s['failure_step']} (force below "
            f"{100 * s.get('stop_force_fraction', 0.01):.3g}% of the peak)"
        )
    if s["stopped"]:
        lines.append(f"STOPPED: {s['stopped']}")
    return lines
