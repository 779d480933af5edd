"""The force kernel's cost with compressive failure and crushed bonds: ``python benchmarks/crushed_kernel.py``.

The driven sheet of ``cases/driven_sheet.toml`` (19,200 nodes) with the crushing study's ice
(softening bonds, f_t = 1 MPa, f_c = 10 MPa, f_r = 2 MPa; ``examples/crushing_study.py``) against
a 50 mm flat face at 0.5 m/s, run for ``--ms`` milliseconds (default 4) so that the bonds at the
face are crushed as in a crushing run; then the pair kernel (nonlinear kinematics, breaking, no
energy, as the Verlet loop calls it between history rows) is timed at that state, best of
``--repeats`` (default 5) processes of ``--rounds`` (default 10) rounds of ``--evals`` (default 20)
evaluations, the variants in alternation within each round (short rounds, many of them: on a
shared machine the best one is the least disturbed):

- ``tension``: the tension-only rule (the bonds as if neither key were given);
- ``compressive``: ``material.compressive_strength`` alone;
- ``crushed``: ``compressive_strength`` + ``crushed_strength``, the run's own kernel.

Every variant starts each round from a copy of the state (codes, largest and plastic stretches),
so what one variant breaks does not change the next one's work.  ``--threads N`` times on N threads.  ``--against SRC`` (the ``src``
folder of another checkout) also times that checkout's ``crushed`` kernel on the same saved
state, in a subprocess per repeat alternating with this one's (each subprocess loads its kernels
from numba's cache, compiled in a first untimed call), and compares the fields of one evaluation
bit for bit.  Prints a Markdown table (ms per evaluation, bond updates per second) and the
share of crushed bonds; ``--json PATH`` writes the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OVERRIDES = [
    "material.bond_law=trilinear",
    "material.tensile_strength=1e6",
    "material.Gc=1.0",
    "material.compressive_strength=10e6",
    "material.crushed_strength=2e6",
    "sheet.speed=[0.5,0.0]",
    "solver.history_every=100",
    "solver.snapshot_every=0",
    "output.figures=false",
    "output.vtu=false",
]
VARIANTS = ("tension", "compressive", "crushed")


def the_case(ms: float):
    from icepd.case import apply_overrides, case_from_dict, read_case_dict
    from icepd.case.shipped import resolve

    data = read_case_dict(resolve("driven_sheet", "case"))
    lx, dx = data["plate"]["lx"], data["plate"]["lx"] / data["grid"]["nx"]
    data["indenter"] = [{"shape": "flat", "center": [lx + 0.5 * dx, 0.15], "width": 0.05, "depth": 0.02}]
    steps = int(round(ms * 1e-3 / data["solver"]["dt"]))
    return case_from_dict(apply_overrides(data, [*OVERRIDES, f"solver.steps={steps}"]))


def base_codes(bonds) -> np.ndarray:
    """The bonds' class codes, a crushed bond's twin code (``BondSet.crush_instead``) as its class's."""
    n = getattr(bonds, "classes", len(bonds.c_table))
    return np.where(bonds.code >= n, bonds.code - n, bonds.code).astype(bonds.code.dtype)


def twin_codes(bonds, code: np.ndarray, plastic: np.ndarray) -> np.ndarray:
    """``code`` (class codes) as this checkout's kernel keeps them: crushed bonds with the twin code
    where the bonds have twins (an older checkout's kernel read the plastic stretch instead)."""
    n = getattr(bonds, "classes", len(bonds.c_table))
    if n == len(bonds.c_table):
        return code
    return np.where((plastic < 0.0) & (code != 0), code + n, code)


def make_state(ms: float, path: Path) -> None:
    """Run the crushing case for ``ms`` milliseconds; save u (2, NY, NX), the class codes, stretch_max,
    plastic and the run's history (``history_<key>``)."""
    from icepd.driver.runner import run
    from icepd.model import build_model

    case = the_case(ms)
    model = build_model(case)
    r = run(case, None, model=model, background=None)
    u = np.zeros((2, *model.lattice.shape))
    u[:, r.grid_index[:, 0], r.grid_index[:, 1]] = r.u.T
    b = model.bonds
    history = {f"history_{k}": np.asarray(v) for k, v in r.history.items()}
    np.savez(path, u=u, code=base_codes(b), stretch_max=b.stretch_max, plastic=b.plastic, **history)


def fields(state: Path):
    """The model at the saved state and one ForceField per variant (each on its own copy of the bonds)."""
    import copy

    from icepd.model import build_model
    from icepd.solvers.forces import ForceField

    saved = np.load(state)
    model = build_model(the_case(1.0))  # the steps do not matter here
    b = model.bonds
    b.code[...] = twin_codes(b, saved["code"], saved["plastic"])
    b.stretch_max[...], b.plastic[...] = saved["stretch_max"], saved["plastic"]
    out = {}
    for name in VARIANTS:
        m = copy.copy(model)
        m.bonds = copy.deepcopy(b)
        if name != "crushed":
            m.bonds.plastic = m.bonds.residual_table = None
        if name == "tension":
            m.bonds.compress_table = None
        out[name] = ForceField(m, linear=False, breaking=True)
    return model, saved["u"], saved, out


def restore(field, saved) -> None:
    b = field.model.bonds
    b.code[...] = twin_codes(b, saved["code"], saved["plastic"]) if b.plastic is not None else saved["code"]
    b.stretch_max[...] = saved["stretch_max"]
    if b.plastic is not None:
        b.plastic[...] = saved["plastic"]


def time_variant(field, saved, u, evals: int) -> float:
    """Seconds per evaluation (mean of ``evals``), from the saved state."""
    from icepd.kernels.bond_force import pair_forces
    from icepd.kernels.dispatch import numba_threads

    restore(field, saved)
    args = field.pair_arguments(u, False)
    with numba_threads(field.threads):
        t0 = time.perf_counter()
        for _ in range(evals):
            pair_forces(*args)
        return (time.perf_counter() - t0) / evals


def measure(state: Path, variants, repeats: int, evals: int, dump: Path | None = None, threads: int = 0) -> dict:
    """Best seconds per evaluation of each variant, alternating; ``dump``: save one crushed evaluation;
    ``threads`` > 0: on that many threads (else the solver's choice)."""
    model, u, saved, ff = fields(state)
    for f in ff.values():
        f.threads = threads or f.threads
    for name in variants:  # compile (or load) and warm up
        time_variant(ff[name], saved, u, 2)
    best = {name: float("inf") for name in variants}
    for _ in range(repeats):
        for name in variants:
            best[name] = min(best[name], time_variant(ff[name], saved, u, evals))
    if dump is not None:
        f = ff["crushed"]
        restore(f, saved)
        elastic, broken_energy, broken = f.evaluate(u, energy=True)
        b = f.model.bonds
        np.savez(
            dump,
            force=f.force,
            code=base_codes(b),
            plastic=b.plastic,
            stretch_max=b.stretch_max,
            scalars=np.array([elastic, broken_energy, broken]),
        )
    return {"best_s": best, "bond_updates": ff["crushed"].bond_updates, "threads": ff["crushed"].threads}


def crushed_share(state: Path) -> tuple[int, int]:
    saved = np.load(state)
    code, plastic = saved["code"], saved["plastic"]
    return int(np.count_nonzero((plastic < 0) & (code != 0))), int(np.count_nonzero(code))


def child(args) -> None:
    out = measure(
        Path(args.state),
        args.variants.split(","),
        args.rounds,
        args.evals,
        Path(args.dump) if args.dump else None,
        args.threads,
    )
    print(json.dumps(out))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ms", type=float, default=4.0, help="crushing run before the timing (ms)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--rounds", type=int, default=10)
    p.add_argument("--evals", type=int, default=20)
    p.add_argument("--threads", type=int, default=0, help="threads (default: the solver's choice, 2 here)")
    p.add_argument("--against", help="src folder of another checkout: time its crushed kernel too")
    p.add_argument("--state", help="saved state (.npz) to use or write")
    p.add_argument("--json", help="write the numbers here")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--variants", default=",".join(VARIANTS), help=argparse.SUPPRESS)
    p.add_argument("--dump", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        return child(args)
    tmp = Path(tempfile.mkdtemp())
    state = Path(args.state) if args.state else tmp / "state.npz"
    if not state.exists():
        make_state(args.ms, state)
    crushed, intact = crushed_share(state)
    trees = {"this": str(ROOT / "src")}
    if args.against:
        trees["against"] = str(Path(args.against).resolve())
    best: dict = {}
    info: dict = {}
    for r in range(args.repeats):  # one subprocess per tree and round, alternating
        for tree, src in trees.items():
            variants = VARIANTS if tree == "this" else ("crushed",)
            cmd = [
                sys.executable,
                __file__,
                "--child",
                "--state",
                str(state),
                "--rounds",
                str(args.rounds),
                "--evals",
                str(args.evals),
                "--variants",
                ",".join(variants),
                "--threads",
                str(args.threads),
            ]
            if r == 0:
                cmd += ["--dump", str(tmp / f"{tree}.npz")]
            env = {**os.environ, "PYTHONPATH": src}
            out = json.loads(subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout)
            info = out
            for name, sec in out["best_s"].items():
                key = name if tree == "this" else f"{name} ({tree})"
                best[key] = min(best.get(key, float("inf")), sec)
    updates = info["bond_updates"]
    print(
        f"crushed bonds: {crushed} of {intact} stored ({100 * crushed / intact:.2f} %), "
        f"{updates} bond updates per evaluation, {info['threads']} threads, CPU "
        f"{os.environ.get('NUMBA_CPU_NAME', 'host')}"
    )
    print("| bonds | ms per evaluation | bond updates per second |\n|---|---|---|")
    for key, sec in best.items():
        print(f"| {key} | {sec * 1e3:.3f} | {updates / sec / 1e9:.2f} × 10⁹ |")
    if args.against:
        a, b = np.load(tmp / "this.npz"), np.load(tmp / "against.npz")
        same = {k: bool(np.array_equal(a[k], b[k])) for k in a.files}
        diff = float(np.max(np.abs(a["force"] - b["force"]))) / float(np.max(np.abs(b["force"])))
        print(
            f"one crushed evaluation, bit for bit the same as the other tree's: {same}; force max rel diff {diff:.3g}"
        )
        info["same"] = same
    if args.json:
        Path(args.json).write_text(json.dumps({**info, "best_s": best, "crushed": crushed, "stored": intact}, indent=1))


if __name__ == "__main__":
    main()
