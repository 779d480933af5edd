"""The shipped cases and sweeps: package data found by name, listed and copied (``icepd cases``).

The fast tests check the lookup rules (an existing file wins, a bare name finds the shipped file, an
unknown name is exit 2 listing the shipped names), the listing, the copy and its refusal to
overwrite.  The slow test builds the wheel, installs it into a fresh virtual environment outside the
repository and runs a shipped case by name there.
"""

import json
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
import tomli_w

from conftest import UNIAXIAL
from icepd.case import CaseError, load_case
from icepd.case.shipped import data_folder, referenced_files, resolve, shipped, shipped_names
from icepd.cli import main
from icepd.studies.sweep import load_sweep

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "src" / "icepd" / "data"


def _files(kind: str) -> list[Path]:
    return sorted((DATA / {"case": "cases", "sweep": "sweeps"}[kind]).glob("*.toml"))


def test_the_checkouts_folders_are_links_to_the_package_data():
    """One copy: ``cases/`` and ``sweeps/`` are symbolic links to the folders the package installs."""
    for kind, folder in (("case", "cases"), ("sweep", "sweeps")):
        assert (REPO / folder).is_symlink()
        assert (REPO / folder).resolve() == data_folder(kind).resolve() == (DATA / folder).resolve()
        assert len(_files(kind)) >= 4  # 11 cases, 4 sweeps when written


def test_listing_has_every_file_with_its_own_description_key():
    """The description shown is the file's ``description`` key, not a second copy of it."""
    entries = {(s.kind, s.name): s for s in shipped()}
    expected = {(kind, p.stem): p for kind in ("case", "sweep") for p in _files(kind)}
    assert set(entries) == set(expected)
    for key, path in expected.items():
        assert entries[key].description == tomllib.loads(path.read_text(encoding="utf-8"))["description"]
    assert not set(shipped_names("case")) & set(shipped_names("sweep"))  # so --copy NAME is unambiguous


def test_icepd_cases_prints_each_name_with_its_description(capsys):
    assert main(["cases"]) == 0
    lines = capsys.readouterr().out.splitlines()
    for s in shipped():
        assert any(line.split() == [s.name, *s.description.split()] for line in lines), s.name
    assert lines.index("cases (icepd run NAME):") < lines.index("sweeps (icepd sweep NAME):")


@pytest.mark.parametrize("arg", ["fracture", "fracture.toml"])
def test_a_bare_name_resolves_to_the_shipped_file(arg, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve(arg) == data_folder("case") / "fracture.toml"
    assert load_case(arg).name == "fracture"


def test_an_existing_file_wins_over_a_shipped_name(tmp_path, monkeypatch):
    """A local ``fracture.toml`` (or a file called ``fracture``) is read, not the shipped case."""
    monkeypatch.chdir(tmp_path)
    mine = dict(UNIAXIAL, name="mine")
    for local in ("fracture.toml", "fracture"):
        (tmp_path / local).write_text(tomli_w.dumps(mine))
        assert load_case(local).name == "mine"
        (tmp_path / local).unlink()
    (tmp_path / "fracture").mkdir()  # a directory is never a case: the shipped name still resolves
    assert load_case("fracture").name == "fracture"


def test_unknown_name_is_exit_2_listing_the_shipped_names(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["info", "fractur"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: fractur: ") and "icepd cases" in err
    assert all(name in err for name in shipped_names("case"))
    assert main(["run", "nosuch", "--quiet"]) == 2 and not (tmp_path / "runs").exists()
    assert main(["sweep", "fracture"]) == 2
    assert "'fracture' is a shipped case, not a sweep (icepd run fracture)" in capsys.readouterr().err
    with pytest.raises(CaseError, match=r"case file not found \(the shipped case of that name: fracture\)"):
        load_case("elsewhere/fracture.toml")


def test_a_shipped_sweep_by_name_writes_under_the_current_directory(tmp_path, monkeypatch):
    """Never into the installed package; and through the checkout's link ``sweeps/../runs`` is the
    checkout's ``runs/`` (lexical), as before the files moved."""
    monkeypatch.chdir(tmp_path)
    spec = load_sweep("paper_fig16")
    assert spec.out == tmp_path / "runs" / "paper_fig16"
    assert spec.case == (data_folder("case") / "fracture.toml").resolve()
    assert load_sweep(REPO / "sweeps" / "paper_fig16.toml").out == REPO / "runs" / "paper_fig16"


def test_a_sweep_may_name_its_base_case_by_its_shipped_name(tmp_path):
    sweep = tmp_path / "mine.toml"
    sweep.write_text('case = "fracture"\n[parameters]\n"material.gbc" = [0.5, 1.0]\n')
    assert load_sweep(sweep).case == (data_folder("case") / "fracture.toml").resolve()
    sweep.write_text('case = "fractur"\n[parameters]\n"material.gbc" = [0.5, 1.0]\n')
    with pytest.raises(CaseError, match="^case: fractur: .*shipped cases: "):
        load_sweep(sweep)


def test_copy_a_case_then_refuse_to_overwrite_it(tmp_path, capsys):
    out = tmp_path / "new" / "folder"  # created
    assert main(["cases", "--copy", "fracture", str(out)]) == 0
    assert capsys.readouterr().out.split() == [str(out / "fracture.toml")]
    shipped_bytes = (data_folder("case") / "fracture.toml").read_bytes()
    assert (out / "fracture.toml").read_bytes() == shipped_bytes  # comments and all
    (out / "fracture.toml").write_text("# edited\n")
    assert main(["cases", "--copy", "fracture.toml", str(out)]) == 2
    err = capsys.readouterr().err
    assert "exists; not overwritten" in err and str(out / "fracture.toml") in err
    assert (out / "fracture.toml").read_text() == "# edited\n"
    assert main(["cases", "--copy", "nosuch", str(out)]) == 2
    assert "not a shipped case or sweep" in capsys.readouterr().err
    (tmp_path / "file").write_text("")
    assert main(["cases", "--copy", "fracture", str(tmp_path / "file")]) == 2


def test_copy_a_sweep_brings_its_case_and_runs_from_its_folder(tmp_path, monkeypatch, capsys):
    """The copied sweep names the copied case beside it and writes ``runs/NAME`` beside it."""
    monkeypatch.chdir(tmp_path)
    assert main(["cases", "--copy", "paper_fig16", "mine"]) == 0
    assert capsys.readouterr().out.split() == ["mine/paper_fig16.toml", "mine/fracture.toml"]
    original = (data_folder("sweep") / "paper_fig16.toml").read_text(encoding="utf-8")
    copied = (tmp_path / "mine" / "paper_fig16.toml").read_text(encoding="utf-8")
    assert copied.splitlines()[0] == original.splitlines()[0]  # comments kept
    assert {k: v for k, v in tomllib.loads(copied).items() if k not in ("case", "out")} == {
        k: v for k, v in tomllib.loads(original).items() if k not in ("case", "out")
    }
    spec = load_sweep("mine/paper_fig16.toml")
    assert spec.case == (tmp_path / "mine" / "fracture.toml").resolve()
    assert spec.out == tmp_path / "mine" / "runs" / "paper_fig16"
    # a second copy into a folder that holds only the case: refused, and the sweep is not written either
    (tmp_path / "mine" / "paper_fig16.toml").unlink()
    assert main(["cases", "--copy", "paper_fig16", "mine"]) == 2
    assert not (tmp_path / "mine" / "paper_fig16.toml").exists()


def test_a_case_carries_its_relative_grains_file(tmp_path):
    """What ``--copy`` takes along for a case with ``grains.file`` (none is shipped today)."""
    case = tmp_path / "grains.toml"
    case.write_text('name = "g"\n[grains]\nfile = "seeds/g.csv"\n')
    assert referenced_files(case, "case") == {"grains.file": (tmp_path / "seeds" / "g.csv", "seeds/g.csv")}
    case.write_text('name = "g"\n[grains]\nfile = "../g.csv"\n')
    with pytest.raises(CaseError, match="grains.file: ../g.csv lies outside"):
        referenced_files(case, "case")


@pytest.mark.slow
def test_the_built_wheel_runs_a_shipped_case_by_name_outside_the_repository(tmp_path):
    """``pip wheel`` of this checkout, installed with ``--no-deps`` into a fresh venv that sees this
    environment's site-packages through a ``.pth`` line (so numpy and numba come without a
    network, and this checkout's own ``src`` is not on the path), then ``icepd cases`` and
    ``icepd run fracture`` (20 x 20 nodes, 30 steps) in a folder outside the repository."""
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", wheels, REPO], check=True)
    (wheel,) = wheels.glob("icepd-*.whl")
    data = sorted(n for n in zipfile.ZipFile(wheel).namelist() if n.startswith("icepd/data/"))
    tracked = subprocess.run(["git", "ls-files", "src/icepd/data"], cwd=REPO, capture_output=True, text=True)
    assert data == sorted(f"icepd/{p.removeprefix('src/icepd/')}" for p in tracked.stdout.split())

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", venv], check=True)
    py = venv / "bin" / "python"
    site = subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], capture_output=True)
    here = [p for p in sys.path if p.endswith("site-packages")]
    (Path(site.stdout.decode().strip()) / "outer.pth").write_text("\n".join(here) + "\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    subprocess.run([py, "-m", "pip", "install", "--no-deps", "--no-index", "-q", wheel], check=True, env=env)
    work = tmp_path / "work"
    work.mkdir()

    def icepd(*args):
        return subprocess.run([venv / "bin" / "icepd", *args], cwd=work, env=env, capture_output=True, text=True)

    where = subprocess.run([py, "-c", "import icepd; print(icepd.__file__)"], cwd=work, env=env, capture_output=True)
    assert Path(where.stdout.decode().strip()).is_relative_to(venv)  # the wheel's icepd, not this checkout's
    listing = icepd("cases")
    assert listing.returncode == 0 and "fracture" in listing.stdout and "paper_fig16" in listing.stdout
    tiny = [
        "--set",
        "grid.nx=20",
        "--set",
        "grid.ny=20",
        "--set",
        "solver.steps=30",
        "--set",
        "solver.history_every=10",
    ]
    run = icepd("run", "fracture", *tiny, "--quiet", "--no-figures")
    assert run.returncode == 0, run.stderr
    summary = json.loads((work / "runs" / "fracture" / "summary.json").read_text())
    assert summary["name"] == "fracture" and summary["steps"] == 30 and summary["nodes"] == 520  # icepd info: 520
    assert not list(venv.glob("lib/python*/site-packages/icepd/data/runs"))  # nothing written into the package
    copied = icepd("cases", "--copy", "fracture", "edit")
    assert copied.returncode == 0 and (work / "edit" / "fracture.toml").is_file()
