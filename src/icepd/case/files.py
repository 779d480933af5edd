"""The file side of case handling: reading case files, ``--set`` overrides, TOML out.

:mod:`icepd.case.schema` holds the schema (dataclasses), :mod:`icepd.case.checks` its validation; this
module turns files and command-line overrides into the raw dict that
:func:`icepd.case.case_from_dict` validates, and writes a resolved case back
as TOML (with ``tomli_w``, so every string, including multi-line text,
quotes and non-ASCII, round-trips).  Every problem with a file or an
override raises :class:`~icepd.case.CaseError` naming the file or the key.

The public names are re-exported by :mod:`icepd.case` (``icepd.load_case``).
"""

from __future__ import annotations

import copy
import dataclasses
import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import tomli_w

from icepd.case.checks import case_from_dict
from icepd.case.schema import ARRAYS, Case, CaseError
from icepd.case.shipped import resolve


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"grid.nx=100"`` -> (["grid", "nx"], 100).  Values are read as TOML;
    a value that is not TOML (a bare word) is taken as a string."""
    if "=" not in text:
        raise CaseError(f"--set {text!r}: expected KEY=VALUE, e.g. grid.nx=100")
    key, raw = text.split("=", 1)
    path = [p.strip() for p in key.strip().split(".")]
    if not key.strip() or any(not p for p in path):
        raise CaseError(f"--set {text!r}: the key must be dotted names, e.g. grid.nx or bc.0.value")
    raw = raw.strip()
    if not raw:
        raise CaseError(f"--set {text!r}: no value after '='")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # bare word: a string
    return path, value


def apply_overrides(data: dict, overrides: Iterable[str]) -> dict:
    """Return a copy of ``data`` with each ``KEY=VALUE`` override applied."""
    data = copy.deepcopy(data)
    for text in overrides:
        path, value = parse_override(text)
        node: Any = data
        for i, part in enumerate(path[:-1]):
            where = ".".join(path[: i + 1])
            if isinstance(node, list):
                node = _list_item(node, part, where)
            elif isinstance(node, dict):
                if part not in node:
                    if part in ARRAYS and node is data:
                        raise CaseError(f"--set {text}: {where} has no entries to override")
                    node[part] = {}
                node = node[part]
            else:
                raise CaseError(f"--set {text}: {'.'.join(path[:i])} is a value, not a table")
        last = path[-1]
        if isinstance(node, list):
            idx = _index(last, ".".join(path))
            if idx >= len(node):
                raise CaseError(f"--set {text}: index {idx} out of range ({len(node)} entries)")
            node[idx] = value
        elif isinstance(node, dict):
            node[last] = value
        else:
            raise CaseError(f"--set {text}: {'.'.join(path[:-1])} is a value, not a table")
    return data


def _index(part: str, where: str) -> int:
    try:
        idx = int(part)
    except ValueError:
        raise CaseError(f"{where}: list entries are addressed by index, e.g. bc.0.value") from None
    if idx < 0:
        raise CaseError(f"{where}: list index must be >= 0, got {idx}")
    return idx


def _list_item(node: list, part: str, where: str):
    idx = _index(part, where)
    if idx >= len(node):
        raise CaseError(f"{where}: index {idx} out of range ({len(node)} entries)")
    return node[idx]


def read_text_file(path: str | Path, what: str = "case file") -> str:
    """The text of ``path`` (UTF-8); :class:`CaseError` naming the file when it is
    missing, a directory, unreadable or not UTF-8 text."""
    path = Path(path)
    if path.is_dir():
        raise CaseError(f"{path}: is a directory, expected a {what}")
    if not path.is_file():
        raise CaseError(f"{path}: {what} not found")
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CaseError(f"{path}: not a UTF-8 text file (byte {exc.start}: {exc.reason}); expected a {what}") from None
    except OSError as exc:
        raise CaseError(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None


def read_toml_file(path: str | Path, what: str = "case file") -> dict:
    """Parse a TOML file; :class:`CaseError` naming the file on any problem."""
    text = read_text_file(path, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"{path}: not valid TOML: {exc}") from None


def read_case_dict(path: str | Path) -> dict:
    """The raw dict of a case file (not validated)."""
    return read_toml_file(path, "case file (TOML)")


def load_case(path: str | Path, overrides: Iterable[str] = ()) -> Case:
    """Read, override and validate a case file.  Raises :class:`CaseError`.

    ``path`` is a case file, or the name of a shipped case (``"fracture"``, ``"fracture.toml"``;
    :func:`icepd.case.shipped.resolve`: an existing file of that name wins)."""
    path = resolve(path, "case")
    data = apply_overrides(read_case_dict(path), overrides)
    case = case_from_dict(data, source=str(path))
    if case.grains is not None and case.grains.file is not None:
        grains_file = Path(case.grains.file)
        if not grains_file.is_absolute():
            grains_file = Path(path).parent / grains_file
        if not grains_file.is_file():
            raise CaseError(f"grains.file: {grains_file} not found")
        try:
            read_text_file(grains_file, "grains file (CSV x,y,theta)")
        except CaseError as exc:
            raise CaseError(f"grains.file: {exc}") from None
        case = dataclasses.replace(case, grains=dataclasses.replace(case.grains, file=str(grains_file)))
    return case


def dump_toml(data: dict) -> str:
    """TOML text of a case dict (``Case.to_dict()``), written by ``tomli_w``."""
    return tomli_w.dumps(data)
