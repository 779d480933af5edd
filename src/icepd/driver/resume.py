"""Resuming a run: which case a checkpoint may continue, and the :class:`Checkpointer` of a run.

A run resumes with the case it started with; only the checkpoint keys
(:data:`RESUME_MAY_CHANGE`) may differ.  The checkpoint file format and the
solver protocol are :mod:`icepd.solvers.checkpoint`.
"""

from __future__ import annotations

from pathlib import Path

from icepd.solvers.checkpoint import Checkpointer, checkpoint_dir, checkpoint_path
from icepd.solvers.checkpoint_file import CheckpointError, load, verified_meta

#: the case keys a resumed run may change
RESUME_MAY_CHANGE = ("solver.checkpoint_every", "solver.checkpoint_seconds")


def case_difference(a, b, ignore=RESUME_MAY_CHANGE) -> tuple[str, object, object] | None:
    """The first dotted key whose value differs between cases ``a`` and ``b``:
    (key, value in a, value in b), or None when they are the same."""
    fa, fb = _flatten(_absolute_files(a).to_dict()), _flatten(_absolute_files(b).to_dict())
    for key in list(dict.fromkeys([*fa, *fb])):
        if key in ignore:
            continue
        if fa.get(key) != fb.get(key):
            return key, fa.get(key), fb.get(key)
    return None


def _absolute_files(case):
    """``case`` with a relative ``grains.file`` made absolute (against the working directory), so that
    a checkpoint names the same file from any directory a run is resumed in."""
    import dataclasses

    if case.grains is None or case.grains.file is None or Path(case.grains.file).is_absolute():
        return case
    return dataclasses.replace(
        case, grains=dataclasses.replace(case.grains, file=str(Path(case.grains.file).resolve()))
    )


def _flatten(obj, prefix: str = "") -> dict:
    out = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}{k}."))
    elif isinstance(obj, list) and obj and all(isinstance(v, dict) for v in obj):
        for i, v in enumerate(obj):
            out.update(_flatten(v, f"{prefix}{i}."))
    else:
        out[prefix[:-1]] = obj
    return out


def saved_case(meta: dict, overrides=()):
    """The case stored in a checkpoint's meta, with ``--set`` overrides applied."""
    import tomllib

    from icepd.case import apply_overrides, case_from_dict

    return case_from_dict(apply_overrides(tomllib.loads(meta["case_toml"]), overrides), source=meta.get("case_source"))


def resume_case(run_dir: str | Path, case_file: str | Path | None = None, overrides=()):
    """The case to resume run directory ``run_dir`` with.

    Without ``case_file`` it is the checkpoint's own case (``overrides`` applied);
    with one it is that file's case, which must equal the checkpoint's.  Only
    the checkpoint keys (:data:`RESUME_MAY_CHANGE`) may differ.  Raises
    :class:`~icepd.case.CaseError` when there is nothing to resume or the case differs.
    """
    from icepd.case import CaseError

    run_dir = Path(run_dir)
    path = checkpoint_path(run_dir)
    if not path.is_file():
        if (run_dir / "summary.json").is_file():
            raise CaseError(f"--resume {run_dir}: this run is complete (summary.json exists); nothing to resume")
        raise CaseError(
            f"--resume {run_dir}: no checkpoint of this run directory ({path} not found); give the "
            "directory that was passed to --out"
        )
    try:
        meta = verified_meta(path)  # a damaged file is refused here, before the model is built
    except CheckpointError as exc:
        raise unusable(run_dir, exc) from None
    stored = saved_case(meta)
    if case_file is None:
        given, where = saved_case(meta, overrides), "with --set"
    else:
        from icepd.case import load_case

        given, where = load_case(case_file, overrides), f"in {case_file}"
    diff = case_difference(given, stored)
    if diff is not None:
        key, mine, theirs = diff
        raise CaseError(
            f"{key}: {mine!r} {where}, but the checkpoint of {run_dir} was written with {theirs!r}; "
            f"a run resumes with the case it started with (only {', '.join(RESUME_MAY_CHANGE)} may "
            f"change): icepd run --resume {run_dir}"
        )
    return given


def for_run(run_dir: str | Path, case, resume: bool = False) -> Checkpointer:
    """The :class:`Checkpointer` of a run of ``case`` writing ``run_dir``; with
    ``resume`` it loads the checkpoint there (which must be of the same case)."""
    from icepd.case import CaseError

    path = checkpoint_path(run_dir)
    s = case.solver
    source = str(Path(case.source).resolve()) if case.source else None
    meta = {"case_toml": _absolute_files(case).to_toml(), "case_source": source, "solver": s.kind}
    state = None
    if resume:
        if not path.is_file():
            raise CaseError(f"resume: no checkpoint of {run_dir} ({path} not found)")
        try:
            state = load(path)
        except CheckpointError as exc:
            raise unusable(run_dir, exc) from None
        diff = case_difference(case, saved_case(state.meta))
        if diff is not None:
            raise CaseError(f"{diff[0]}: {diff[1]!r} here, but the checkpoint was written with {diff[2]!r}")
    return Checkpointer(
        path, every=s.checkpoint_every, seconds=s.checkpoint_seconds, meta=meta, state=state, run_dir=run_dir
    )


def unusable(run_dir: str | Path, error: CheckpointError):
    """The :class:`~icepd.case.CaseError` for a checkpoint of ``run_dir`` that cannot be resumed: what
    is wrong with the file (``error`` names it) and what to do."""
    from icepd.case import CaseError

    return CaseError(
        f"--resume {run_dir}: {error}; it cannot be resumed. Start the run over: remove "
        f"{checkpoint_dir(run_dir)} and run the case without --resume, or give --overwrite "
        f"(icepd run CASE --out {run_dir} --overwrite)"
    )


def refuse_stopped_run(out: Path, overwrite: bool) -> None:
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
    except (CheckpointError, KeyError):
        where = ""
    raise CaseError(
        f"--out {out}: a stopped run of this directory can be continued{where}: "
        f"icepd run --resume {out}; to start over instead, give --overwrite (or remove "
        f"{checkpoint.checkpoint_dir(out)})"
    )
