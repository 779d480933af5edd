"""Parameter sweeps on Dask distributed.

A sweep file names a base case and the case keys to vary::

    case = "../cases/fracture.toml"     # relative to the sweep file, or a shipped case's name
    out = "../runs/paper_fig16"         # sweep directory (relative to the sweep file)

    [parameters]                        # the grid: every combination is one run
    "material.gbc" = [0.5, 1.0, 2.0]
    "grid.nx" = [75, 100, 200, 300, 400]

    [follow]                            # keys that take another key's value
    "grid.ny" = "grid.nx"

    [set]                               # fixed overrides for every run
    "solver.history_every" = 25

    [montage]                           # optional damage montage (rows x columns)
    rows = "grid.nx"
    cols = "material.gbc"

Each run gets its own directory ``OUT/runs/NAME``; a run whose directory
holds a ``summary.json`` is finished and is not redone, and a run stopped
with a checkpoint (``solver.checkpoint_every`` / ``checkpoint_seconds`` in
``[set]``) continues from it (:mod:`icepd.solvers.checkpoint`).  A failing run is
reported with its error and the others go on.  Runs execute on a local Dask
cluster by default, or on an existing scheduler (``scheduler=ADDRESS``; then
the case file and the sweep directory must be visible to the workers under
the same paths, e.g. a shared file system on SLURM via dask-jobqueue).
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass
from pathlib import Path

from icepd.case import CaseError
from icepd.studies.sweep_outputs import FRACTURE_MEASURES, MEASURES, SEED_KEY, write_outputs

__all__ = ["FRACTURE_MEASURES", "MEASURES", "SEED_KEY", "SweepSpec", "load_sweep", "check_runs", "run_one", "run_sweep"]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: base case, parameter grid, output directory."""

    case: Path
    out: Path
    parameters: dict  # dotted key -> list of values
    follow: dict  # dotted key -> dotted key it copies
    fixed: dict  # dotted key -> value
    montage: dict | None  # {"rows": key, "cols": key}

    def runs(self) -> list[dict]:
        """One dict per run: ``name``, ``values`` (swept keys) and ``overrides``."""
        keys = list(self.parameters)
        out = []
        for combo in itertools.product(*(self.parameters[k] for k in keys)):
            values = dict(zip(keys, combo))
            settings = {**self.fixed, **values}
            settings.update({k: values[src] for k, src in self.follow.items()})
            name = "_".join(f"{k.rsplit('.', 1)[-1]}-{_fmt(v)}" for k, v in values.items()) or "base"
            overrides = [f"{k}={_toml(v)}" for k, v in settings.items()]
            out.append({"name": name, "values": values, "overrides": overrides})
        return out


def _fmt(v) -> str:
    """A value as part of a run's folder name: lists as their items joined by ``_``."""
    if isinstance(v, (list, tuple)):
        return "_".join(_fmt(x) for x in v)
    return str(v).replace("/", "-").replace(" ", "")


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v + '"'
    return repr(v)


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep file; raises :class:`CaseError` naming the key."""
    from icepd.case.files import read_toml_file
    from icepd.case.shipped import resolve, within_package

    path = resolve(path, "sweep")
    data = read_toml_file(path, "sweep file (TOML)")
    allowed = {"case", "out", "parameters", "follow", "set", "montage", "description"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise CaseError(f"{unknown[0]}: unknown key in the sweep file; allowed are {', '.join(sorted(allowed))}")
    if "case" not in data or not isinstance(data["case"], str):
        raise CaseError("case: the sweep file must name its base case file (string)")
    try:
        case = resolve(data["case"], "case", base=path.parent).resolve()
    except CaseError as exc:
        raise CaseError(f"case: {exc}") from None
    if not case.is_file():
        raise CaseError(f"case: {case} not found")
    if not isinstance(data.get("out", ""), str):
        raise CaseError(f"out: expected a directory name (string), got {data['out']!r}")
    # lexically (sweeps/../runs is runs/ even where sweeps/ is a link); never inside the installed package
    out = Path(os.path.abspath(path.parent / data.get("out", f"runs/{path.stem}")))
    if within_package(out):  # a shipped sweep: runs/NAME in the current directory, as icepd run does
        out = Path.cwd() / "runs" / path.stem
    for table in ("parameters", "follow", "set", "montage"):
        if table in data and not isinstance(data[table], dict):
            raise CaseError(f"{table}: expected a table ([{table}]), got {data[table]!r}")
    params = data.get("parameters", {})
    if not isinstance(params, dict) or not params:
        raise CaseError("parameters: a table of KEY = [values, ...] with at least one key")
    for key, values in params.items():
        if not isinstance(values, list) or not values:
            raise CaseError(f"parameters.{key}: expected a non-empty list of values")
    follow = data.get("follow", {})
    for key, src in follow.items():
        if not isinstance(src, str) or src not in params:
            raise CaseError(f"follow.{key}: {src!r} is not a swept parameter")
    montage = data.get("montage")
    if montage is not None:
        for axis in ("rows", "cols"):
            if montage.get(axis) not in params:
                raise CaseError(f"montage.{axis}: must name a swept parameter ({', '.join(params)})")
    return SweepSpec(case=case, out=out, parameters=params, follow=follow, fixed=data.get("set", {}), montage=montage)


def check_runs(spec: SweepSpec) -> None:
    """Validate every run's case (:class:`CaseError` naming the key and the run).

    ``icepd sweep`` calls this before starting, so a bad swept value stops the
    sweep at once; :func:`run_sweep` itself still isolates a failing run."""
    from icepd.case import load_case

    for r in spec.runs():
        try:
            load_case(spec.case, r["overrides"])
        except CaseError as exc:
            raise CaseError(f"{exc} (sweep run {r['name']})") from None


def run_one(case_path: str, overrides: list[str], run_dir: str, threads: int | None = None) -> dict:
    """Run one case (on a Dask worker).  Never raises: failures come back as data."""
    try:
        if threads:
            import numba

            numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
        from icepd.case import load_case
        from icepd.driver.runner import run
        from icepd.solvers.checkpoint import has_checkpoint

        case = load_case(case_path, overrides)
        # an interrupted run (checkpoint, no summary.json) continues from its checkpoint
        resume = has_checkpoint(run_dir) and not (Path(run_dir) / "summary.json").is_file()
        result = run(case, run_dir, quiet=True, resume=resume)
        return {"status": "done", **result.summary}
    except Exception as exc:  # reported in the table; the sweep goes on
        return {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}


def _cached_summary(run_dir: Path) -> dict | None:
    import json

    path = run_dir / "summary.json"
    if path.is_file():
        return {"status": "cached", **json.loads(path.read_text())}
    return None


def _client(scheduler: str | None, workers: int | None, n_runs: int):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler)
        return client, None, None, max(1, len(client.scheduler_info().get("workers", {})))
    cores = os.cpu_count() or 1
    n = workers or max(1, min(cores, n_runs))
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
    return Client(cluster), cluster, max(1, cores // n), n


def run_sweep(
    spec: SweepSpec,
    out: str | Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    quiet: bool = False,
) -> dict:
    """Run every combination not yet finished; write ``table.csv`` (and ``stats.csv``,
    ``montage.png``).  Returns counts and paths."""
    from dask.distributed import as_completed
    from tqdm.auto import tqdm

    out = Path(out).resolve() if out else spec.out
    (out / "runs").mkdir(parents=True, exist_ok=True)
    runs = spec.runs()
    results: dict[str, dict] = {}
    todo = []
    for r in runs:
        r["run_dir"] = out / "runs" / r["name"]
        cached = _cached_summary(r["run_dir"])
        if cached is not None:
            results[r["name"]] = cached
        else:
            todo.append(r)
    if todo:
        client, cluster, threads, slots = _client(scheduler, workers, len(todo))
        try:
            futures = {
                client.submit(
                    run_one,
                    str(spec.case),
                    r["overrides"],
                    str(r["run_dir"]),
                    threads,
                    key=f"icepd-{r['name']}-{os.getpid()}",
                    pure=False,
                ): r
                for r in todo
            }
            bar = tqdm(total=len(runs), initial=len(results), desc="sweep", unit="run", disable=quiet)
            failed = 0
            for fut in as_completed(futures):
                r = futures[fut]
                res = fut.result()
                results[r["name"]] = res
                if res["status"] == "failed":
                    failed += 1
                    bar.write(f"failed: {r['name']}: {res['error']}")
                left = len(runs) - len(results)
                bar.set_postfix(
                    done=len(results) - failed,
                    running=min(slots, left),
                    queued=max(0, left - slots),
                    failed=failed,
                    refresh=False,
                )
                bar.update(1)
            bar.close()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    return write_outputs(out, runs, results, spec.parameters, spec.montage, redone=len(todo))
