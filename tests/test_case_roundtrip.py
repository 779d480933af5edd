"""The resolved case written beside the results reads back to the same case."""

import dataclasses
import tomllib
from pathlib import Path

import pytest

from icepd.case import case_from_dict, load_case
from icepd.cli import main

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "cases").glob("*.toml"))  # whatever cases are shipped today


def same_case(a, b):
    """Cases equal apart from the file they were read from."""
    return dataclasses.replace(a, source=None) == dataclasses.replace(b, source=None)


def test_there_are_shipped_cases():
    assert len(SHIPPED) >= 6


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_case_round_trips(tmp_path, path):
    case = load_case(path)
    text = case.to_toml()
    copy = tmp_path / "case.toml"
    copy.write_text(text, encoding="utf-8")
    again = load_case(copy)
    assert same_case(case, again)
    assert again.to_toml() == text  # a fixed point: writing the copy changes nothing


TRICKY = [
    "line one\nline two\n\tindented, with a trailing newline\n",
    'quotes " and \' and """ triple and \\ backslash',
    "Eis, Grenzfläche, 冰, λ = 2π/k, emoji 🧊",
    "",
    "#not a comment = [x]",
]


@pytest.mark.parametrize("text", TRICKY)
def test_strings_with_newlines_quotes_and_non_ascii(tmp_path, text):
    data = tomllib.loads((ROOT / "cases" / "uniaxial.toml").read_text(encoding="utf-8"))
    data["description"] = text
    data["name"] = "plaque d'essai «ü» " + text.splitlines()[0] if text.strip() else "x"
    case = case_from_dict(data)
    assert case.description == text
    again = case_from_dict(tomllib.loads(case.to_toml()))
    assert same_case(case, again)
    path = tmp_path / "c.toml"
    path.write_text(case.to_toml(), encoding="utf-8")
    assert same_case(load_case(path), case)


def test_run_dir_case_reruns(tmp_path, capsys):
    """``icepd run RUN_DIR/case.toml`` reads the run's own record (multi-line description)."""
    src = tmp_path / "multi.toml"
    base = (ROOT / "cases" / "uniaxial.toml").read_text(encoding="utf-8")
    src.write_text(
        'description = """\nfirst line\nsecond "quoted" line, naïve\n"""\n'
        + "\n".join(line for line in base.splitlines() if not line.startswith("description")),
        encoding="utf-8",
    )
    small = ["--set", "grid.nx=12", "--set", "grid.ny=12", "--quiet", "--no-figures"]
    assert main(["run", str(src), "--out", str(tmp_path / "a"), *small]) == 0
    record = tmp_path / "a" / "case.toml"
    first = load_case(src, ["grid.nx=12", "grid.ny=12"])
    assert same_case(load_case(record), first)
    assert 'second "quoted" line, naïve' in load_case(record).description
    assert main(["run", str(record), "--out", str(tmp_path / "b"), "--quiet", "--no-figures"]) == 0
    assert same_case(load_case(tmp_path / "b" / "case.toml"), first)
    capsys.readouterr()
