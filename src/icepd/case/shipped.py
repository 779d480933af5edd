"""The cases and sweeps shipped with icepd: package data, found by name wherever icepd is installed.

The TOML files live in the package (``icepd/data/cases/*.toml``, ``icepd/data/sweeps/*.toml``; a
source checkout's ``cases/`` and ``sweeps/`` are links to these folders, so there is one copy).
A case or sweep is named by its file's stem (``fracture``, or ``fracture.toml``); its one-line
description is the file's own ``description`` key.

:func:`resolve` is the rule every command and :func:`icepd.case.load_case` follow: an argument that
is an existing file is that file; otherwise a bare name (no directory part) is looked up among the
shipped files; anything else is an error naming the argument and the shipped names.  So a local
file always wins over a shipped one of the same name.  :func:`copy_shipped` writes a shipped file
(and the files it refers to) into a folder to edit.
"""

from __future__ import annotations

import os
import re
import tomllib
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

from icepd.case.schema import CaseError

KINDS = {"case": "cases", "sweep": "sweeps"}  # kind -> its folder under icepd/data
COMMAND = {"case": "icepd run", "sweep": "icepd sweep"}  # how each kind is run by name


@dataclass(frozen=True)
class Shipped:
    """One shipped file: its name (the file stem), kind (``case`` or ``sweep``), path and description."""

    name: str
    kind: str
    path: Path
    description: str


def data_folder(kind: str) -> Path:
    """The installed folder of the shipped files of ``kind`` (``case`` or ``sweep``)."""
    if kind not in KINDS:
        raise ValueError(f"kind: {kind!r}; allowed are {', '.join(KINDS)}")
    return Path(str(files("icepd") / "data" / KINDS[kind]))


def _description(path: Path) -> str:
    """The file's ``description`` key, or its first comment line when it has none."""
    text = path.read_text(encoding="utf-8")
    description = tomllib.loads(text).get("description")
    if isinstance(description, str) and description.strip():
        return description.strip()
    comment = next((line for line in text.splitlines() if line.startswith("#")), "#")
    return comment.lstrip("#").strip()


def shipped(kind: str | None = None) -> list[Shipped]:
    """Every shipped file of ``kind`` (both kinds when None), cases first, each sorted by name."""
    kinds = KINDS if kind is None else [kind]
    return [
        Shipped(path.stem, k, path, _description(path)) for k in kinds for path in sorted(data_folder(k).glob("*.toml"))
    ]


def shipped_names(kind: str) -> list[str]:
    """The names (file stems) of the shipped files of ``kind``."""
    return sorted(path.stem for path in data_folder(kind).glob("*.toml"))


def find(name: str, kind: str) -> Path | None:
    """The shipped file of ``kind`` called ``name`` (``fracture`` or ``fracture.toml``), or None."""
    stem = name.removesuffix(".toml")
    if not stem or Path(name).name != name:
        return None
    path = data_folder(kind) / f"{stem}.toml"
    return path if path.is_file() else None


def within_package(path: str | Path) -> bool:
    """Whether ``path`` lies inside the installed icepd package (where no run may write)."""
    package = Path(str(files("icepd")))
    return any(Path(p).is_relative_to(package.resolve()) for p in (os.path.abspath(path), Path(path).resolve()))


def unknown_name_message(arg: str, kind: str) -> str:
    """The error for ``arg``, neither an existing file nor a shipped name: what is shipped instead."""
    others = [k for k in KINDS if k != kind and find(arg, k) is not None]
    if others:
        return f"{arg}: no such file, and {arg!r} is a shipped {others[0]}, not a {kind} ({COMMAND[others[0]]} {arg})"
    return (
        f"{arg}: no such {kind} file, and not the name of a shipped {kind}; shipped {KINDS[kind]}: "
        f"{', '.join(shipped_names(kind))} (icepd cases lists them)"
    )


def resolve(arg: str | Path, kind: str = "case", base: Path | None = None) -> Path:
    """The file that ``arg`` names: an existing file wins; else a bare name of a shipped file.

    A relative ``arg`` is taken relative to ``base`` (default: the current directory).  A
    directory is never a case, so a shipped name is found even beside a directory of that name.
    An argument with a directory part that does not exist is returned as it is (the reader then
    says the file is not found; the error names the shipped file when its file name is one).
    A bare name that is neither raises :class:`CaseError` listing the shipped names."""
    path = Path(arg) if base is None else base / arg
    if path.is_file():
        return path
    found = find(str(arg), kind)
    if found is not None:
        return found
    if path.exists():
        return path
    if Path(arg).name != str(arg):  # a path, not a name
        if find(path.name, kind) is not None:
            raise CaseError(f"{arg}: {kind} file not found (the shipped {kind} of that name: {path.stem})")
        return path
    raise CaseError(unknown_name_message(str(arg), kind))


def referenced_files(path: Path, kind: str) -> dict[str, tuple[Path, str]]:
    """The files ``path`` refers to, which a copy must carry: {key: (source file, name in the copy)}.

    A case refers to its ``grains.file`` (when relative, kept at its relative path); a sweep to its
    ``case`` (copied beside the sweep under its own file name)."""
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    if kind == "sweep":
        case = (path.parent / data["case"]).resolve()
        return {"case": (case, case.name)}
    grains_file = (data.get("grains") or {}).get("file")
    if isinstance(grains_file, str) and not Path(grains_file).is_absolute():
        if ".." in Path(grains_file).parts:
            raise CaseError(f"grains.file: {grains_file} lies outside the case's folder; cannot copy it")
        return {"grains.file": (path.parent / grains_file, grains_file)}
    return {}


def _set_string(text: str, key: str, value: str) -> str:
    """``text`` with the top-level string ``key = "..."`` set to ``value`` (comments kept)."""
    new, count = re.subn(rf'^({key}\s*=\s*)(["\']).*?\2', lambda m: f'{m[1]}"{value}"', text, count=1, flags=re.M)
    if count != 1 or tomllib.loads(new).get(key) != value:
        raise RuntimeError(f"cannot set {key} = {value!r} in a shipped file")  # a shipped file's layout changed
    return new


def _case_plan(path: Path, folder: Path) -> list[tuple[Path, bytes]]:
    """A case file and the files it refers to, as (target in ``folder``, contents)."""
    plan = [(folder / path.name, path.read_bytes())]
    for source, target in referenced_files(path, "case").values():
        plan.append((folder / target, source.read_bytes()))
    return plan


def copy_plan(name: str, folder: Path) -> list[tuple[Path, bytes]]:
    """What ``icepd cases --copy NAME FOLDER`` writes: [(target path, contents)], the shipped file first.

    A sweep's ``case`` is set to the copied case beside it and its ``out`` to ``runs/NAME`` beside
    it, so the copy runs from its folder as the shipped one does.  Raises :class:`CaseError` for an
    unknown name or when any target exists (nothing is written then)."""
    hits = [(kind, path) for kind in KINDS if (path := find(name, kind)) is not None]
    if not hits:
        every = ", ".join(s.name for s in shipped())
        raise CaseError(f"--copy {name}: not a shipped case or sweep; shipped: {every} (icepd cases lists them)")
    kind, path = hits[0]
    if kind == "case":
        plan = _case_plan(path, folder)
    else:
        case, target = referenced_files(path, "sweep")["case"]
        text = _set_string(path.read_text(encoding="utf-8"), "case", target)
        text = _set_string(text, "out", f"runs/{path.stem}")
        plan = [(folder / path.name, text.encode("utf-8")), *_case_plan(case, folder)]
    if folder.exists() and not folder.is_dir():
        raise CaseError(f"--copy {name} {folder}: {folder} exists and is not a directory")
    taken = [str(target) for target, _ in plan if target.exists()]
    if taken:
        raise CaseError(
            f"--copy {name} {folder}: {', '.join(taken)} exists; not overwritten (remove it or copy elsewhere)"
        )
    return plan


def copy_shipped(name: str, folder: str | Path) -> list[Path]:
    """Write the shipped case or sweep ``name`` (and the files it refers to) into ``folder``.

    ``folder`` is created if needed; an existing file is never overwritten (:class:`CaseError`
    before anything is written).  Returns the paths written, the shipped file first."""
    plan = copy_plan(name, Path(folder))
    for target, contents in plan:
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(contents)
    return [target for target, _ in plan]
