"""Every user mistake: one message naming the key or file, exit status 2, no run
directory, no traceback.  An internal error: one line and a traceback file, exit 1.

Most cases run the CLI in-process (``icepd.cli.main``); a few run it as a
subprocess to see exactly what a user sees.  Nothing here builds more than a
12 x 12 model.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from icepd.cli import main
from test_case_cli import TINY_DYNAMIC

ROOT = Path(__file__).resolve().parents[1]

# the 12 x 12 dynamic plate of the case/CLI tests, with fewer steps and a description
TINY = 'description = "12 x 12 isotropic plate pulled apart, one notch"\n' + TINY_DYNAMIC.lstrip("\n").replace(
    "steps = 40", "steps = 20"
)

ICE = TINY.replace('model = "isotropic"', 'model = "ice"') + "[grains]\ncount = 3\nseed = 1\n"


PIN = '[[bc]]\ntype = "pin"\nat = {at}\ncomponents = ["y"]\n'
REGION = '[[bc]]\ntype = "fixed"\nregion = {{ box = {box} }}\ncomponents = ["y"]\n'


def edit(old, new, base=TINY):
    assert old in base, old
    return base.replace(old, new, 1)


# (id, case text, extra CLI arguments, text the message must contain)
CASE_ERRORS = [
    ("missing-key", edit("ly = 1.0e-3\n", ""), [], "plate.ly"),
    ("missing-table", "[plate]\nlx = 1.0\nly = 1.0\n", [], "[grid]"),
    ("unknown-key", edit("nx = 12", "nx = 12\nnz = 4"), [], "grid.nz"),
    ("unknown-top-level", TINY + "\n[mesh]\nsize = 1\n", [], "mesh"),
    ("wrong-type", edit("nx = 12", 'nx = "twelve"'), [], "grid.nx"),
    ("float-for-int", edit("nx = 12", "nx = 12.5"), [], "grid.nx"),
    ("negative-size", edit("lx = 1.0e-3", "lx = -1.0e-3"), [], "plate.lx"),
    ("nan", edit("lx = 1.0e-3", "lx = nan"), [], "plate.lx"),
    ("name-not-string", edit('name = "tiny"', "name = 3"), [], "name"),
    ("horizon-below-dx", edit("[grid]", "[grid]\nhorizon_factor = 0.5"), [], "grid.horizon_factor"),
    ("horizon-too-large", edit("[grid]", "[grid]\nhorizon_factor = 9.0"), [], "grid.horizon"),
    ("horizon-twice", edit("[grid]", "[grid]\nhorizon_factor = 3.0\nhorizon = 2.5e-4"), [], "grid.horizon"),
    ("non-square", edit("ny = 12", "ny = 13"), [], "grid.ny"),
    ("gbc-zero", edit('model = "isotropic"', 'model = "isotropic"\ngbc = 0.0'), [], "material.gbc"),
    ("model-not-allowed", edit('model = "isotropic"', 'model = "glass"'), [], "material.model"),
    ("kind-not-allowed", edit('kind = "dynamic"', 'kind = "quasi"'), [], "solver.kind"),
    ("dt-missing", edit("dt = 2.0e-9\n", ""), [], "solver.dt"),
    ("dt-unstable", edit("dt = 2.0e-9", "dt = 1.0e-6"), [], "solver.dt"),
    ("steps-zero", edit("steps = 20", "steps = 0"), [], "solver.steps"),
    ("bc-edge", edit('edge = "left"', 'edge = "west"'), [], "bc.0.edge"),
    ("bc-type", edit('type = "velocity"', 'type = "spring"'), [], "bc.0.type"),
    ("bc-value-missing", edit("value = -1.0\n", ""), [], "bc.0.value"),
    ("bc-twice", edit('edge = "right"', 'edge = "left"'), [], "bc"),
    (
        "ramp-on-traction",
        TINY + '[[bc]]\ntype = "traction"\nedge = "top"\ncomponent = "y"\nvalue = 1.0\nramp = 1e-6\n',
        [],
        "bc.2.ramp",
    ),
    ("grains-without-ice", TINY + "\n[grains]\ncount = 3\n", [], "grains"),
    ("ice-without-grains", edit('model = "isotropic"', 'model = "ice"'), [], "grains"),
    ("grains-two-sources", edit("count = 3", "count = 3\nmean_size = 1e-4", ICE), [], "grains"),
    ("theta-count", edit("count = 3", "count = 3\ntheta_deg = [0.0, 10.0]", ICE), [], "grains.theta_deg"),
    (
        "theta-nan",
        edit("count = 3", "count = 2\ntheta_deg = [0.0, nan]", ICE),
        [],
        "grains.theta_deg",
    ),  # found by hypothesis
    ("q11-below-q22", edit('model = "ice"', 'model = "ice"\nq11 = 1.0e9', ICE), [], "material.q11"),
    ("grains-file-missing", edit("count = 3", 'file = "nowhere.csv"', ICE), [], "grains.file"),
    ("precrack-point", edit("end = [0.5e-3, 0.8e-3]", "end = [0.5e-3, 0.8e-3, 1.0]"), [], "precrack.0.end"),
    ("precrack-degenerate", edit("end = [0.5e-3, 0.8e-3]", "end = [0.5e-3, 1.0e-3]"), [], "precrack.0"),
    (
        "precrack-outside-plate",
        edit("start = [0.5e-3, 1.0e-3]\nend = [0.5e-3, 0.8e-3]", "start = [2.0e-3, 1.0e-3]\nend = [2.0e-3, 0.8e-3]"),
        [],
        "precrack.0",
    ),
    # inside the plate, but 1e-10 m long away from every bond: cuts nothing
    (
        "precrack-cuts-no-bond",
        edit(
            "start = [0.5e-3, 1.0e-3]\nend = [0.5e-3, 0.8e-3]",
            "start = [0.40123e-3, 0.53071e-3]\nend = [0.40123e-3, 0.5307101e-3]",
        ),
        [],
        "precrack.0",
    ),
    ("precrack-not-array", "precrack = 3\n" + TINY.split("[[precrack]]")[0], [], "precrack: expected an array"),
    ("no-fail-inverted", TINY + "[[no_fail]]\nxmin = 1e-3\nxmax = 0.0\nymin = 0.0\nymax = 1e-3\n", [], "no_fail.0"),
    ("no-fail-outside", TINY + "[[no_fail]]\nxmin = 5e-3\nxmax = 6e-3\nymin = 0.0\nymax = 1e-3\n", [], "no_fail.0"),
    # a box smaller than a cell, between node centres: holds no node
    (
        "no-fail-between-nodes",
        TINY + "[[no_fail]]\nxmin = 0.40e-3\nxmax = 0.401e-3\nymin = 0.40e-3\nymax = 0.401e-3\n",
        [],
        "no_fail.0",
    ),
    # points and regions against the plate (icepd.case.geometry_checks): a slip of units or a box into the layers
    ("pin-outside", TINY + PIN.format(at="[0.5, 0.5]"), [], "bc.2.at"),  # m for mm
    ("pin-in-layer", TINY + PIN.format(at="[-0.2e-3, 0.5e-3]"), [], "bc.2.at"),  # in the left virtual layers
    ("region-in-layer", TINY + REGION.format(box="[-0.2e-3, 0.1e-3, 0.4e-3, 0.6e-3]"), [], "bc.2.region"),
    ("region-outside", TINY + REGION.format(box="[0.4, 0.6, 0.4, 0.6]"), [], "bc.2.region"),
    (
        "no-fail-in-layer",
        TINY + "[[no_fail]]\nxmin = -0.1e-3\nxmax = 0.1e-3\nymin = 0.0\nymax = 1e-3\n",
        [],
        "no_fail.0",
    ),
    ("precrack-end-far", edit("start = [0.5e-3, 1.0e-3]", "start = [0.5, 1.0]"), [], "precrack.0.start"),
    ("seed-outside", edit("count = 3", "seeds = [[0.5e-3, 0.5e-3], [0.5, 0.5]]", ICE), [], "grains.seeds.1"),
    (
        "indenter-far",
        TINY + '[[indenter]]\nshape = "circle"\ncenter = [0.5, 0.5e-3]\nradius = 1e-4\n',
        [],
        "indenter.0",
    ),
    ("static-without-load", edit('kind = "dynamic"', 'kind = "static"'), [], "bc"),
    ("not-toml", "[plate\nlx = 1", [], "not valid TOML"),
    ("name-escapes-runs", edit('name = "tiny"', 'name = "../../escape"'), [], "name"),  # the default runs/NAME
    # --set overrides
    ("set-no-equals", TINY, ["--set", "grid.nx"], "grid.nx"),
    ("set-empty-key", TINY, ["--set", "=5"], "--set"),
    ("set-empty-value", TINY, ["--set", "grid.nx="], "grid.nx"),
    ("set-double-dot", TINY, ["--set", "grid..nx=3"], "grid..nx"),
    ("set-bad-value", TINY, ["--set", "grid.nx=-3"], "grid.nx"),
    ("set-index-range", TINY, ["--set", "bc.9.value=1"], "bc.9"),
    ("set-index-word", TINY, ["--set", "bc.first.value=1"], "bc.first"),
    ("set-into-value", TINY, ["--set", "plate.lx.a.b=1"], "plate.lx"),
    ("set-no-entries", TINY, ["--set", "no_fail.0.xmin=1"], "no_fail"),
    ("set-unknown-key", TINY, ["--set", "solver.stepz=10"], "solver.stepz"),
    ("set-memory", TINY, ["--set", "grid.nx=200000", "--set", "grid.ny=200000"], "grid.nx"),
]


RUN_ONLY = {
    "dt-unstable": "icepd info reports the stable time step instead of refusing",
    "name-escapes-runs": "icepd info writes no run directory",
}


def write(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def no_outputs(tmp_path, before):
    """Nothing new in tmp_path but what the test wrote: no run directory, no partial one."""
    return sorted(p.name for p in tmp_path.iterdir()) == before


def check(capsys, code, key):
    captured = capsys.readouterr()
    err = captured.err
    assert code == 2, err
    assert key in err, err
    assert "Traceback" not in err + captured.out
    assert err.startswith("error:") or "usage:" in err, err
    return err


@pytest.mark.parametrize("name,text,extra,key", CASE_ERRORS, ids=[c[0] for c in CASE_ERRORS])
@pytest.mark.parametrize("command", ["run", "info"])
def test_bad_case(tmp_path, capsys, monkeypatch, name, text, extra, key, command):
    if command == "info" and name in RUN_ONLY:
        pytest.skip(RUN_ONLY[name])
    monkeypatch.chdir(tmp_path)
    case = write(tmp_path, text)
    before = sorted(p.name for p in tmp_path.iterdir())
    args = [command, str(case), *extra] + (["--quiet"] if command == "run" else [])
    check(capsys, main(args), key)
    assert no_outputs(tmp_path, before)  # also: no runs/ made for the default --out


def test_memory_refusal_gives_the_estimate(tmp_path, capsys):
    case = write(tmp_path, TINY)
    code = main(["info", str(case), "--set", "grid.nx=200000", "--set", "grid.ny=200000"])
    err = check(capsys, code, "grid.ny")
    assert "needs about" in err and "TB" in err and "available" in err


def test_memory_estimate_matches_the_model(tmp_path):
    from icepd.case import load_case
    from icepd.model import build_model
    from icepd.model.memory import case_memory_bytes

    case = load_case(write(tmp_path, TINY))
    assert case_memory_bytes(case) == build_model(case).memory_bytes()


# ---------------------------------------------------------------- files named on the command line


def file_cases(tmp_path):
    """(id, args, key) for bad files and arguments; made inside tmp_path."""
    good = write(tmp_path, TINY, "good.toml")
    (tmp_path / "binary.toml").write_bytes(b'name = "x"\n\xff\xfe\x00garbage\x81\n')
    (tmp_path / "adir.toml").mkdir()
    (tmp_path / "afile").write_text("not a directory\n")
    done = tmp_path / "done"
    done.mkdir()
    (done / "summary.json").write_text("{}\n")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine\n")
    fake = tmp_path / "fake_run"
    fake.mkdir()
    (fake / "result.h5").write_text("not HDF5\n")
    (tmp_path / "grains.csv").write_bytes(b"x,y,theta\n\xff\xfe\n")
    grains_case = write(tmp_path, edit("count = 3", 'file = "grains.csv"', ICE), "grains_case.toml")
    (tmp_path / "far.csv").write_text("x,y,theta\n0.5e-3,0.5e-3,0.0\n0.5,0.5,1.0\n")  # the second seed: m for mm
    far_case = write(tmp_path, edit("count = 3", 'file = "far.csv"', ICE), "far_case.toml")
    sweep = tmp_path / "sweeps"
    sweep.mkdir()
    (sweep / "binary.toml").write_bytes(b"\xff\xfe\xfa")
    sweeps = {
        "unknown": 'case = "../good.toml"\nfoo = 1\n[parameters]\n"grid.nx" = [12]\n',
        "no-case": '[parameters]\n"grid.nx" = [12]\n',
        "empty-params": 'case = "../good.toml"\n[parameters]\n',
        "follow": 'case = "../good.toml"\n[parameters]\n"grid.nx" = [12]\n[follow]\n"grid.ny" = "grid.nz"\n',
        "follow-type": 'case = "../good.toml"\nfollow = 3\n[parameters]\n"grid.nx" = [12]\n',
        "bad-run-key": 'case = "../good.toml"\n[parameters]\n"grid.nz" = [12, 24]\n',
        "bad-run-value": 'case = "../good.toml"\n[parameters]\n"grid.nx" = [12, -1]\n[follow]\n"grid.ny" = "grid.nx"\n',
        "ok": 'case = "../good.toml"\n[parameters]\n"material.gbc" = [1.0]\n',
    }
    for stem, text in sweeps.items():
        (sweep / f"{stem}.toml").write_text(text)
    rows = [
        ("case-missing", ["run", str(tmp_path / "nope.toml")], "nope.toml"),
        ("case-directory", ["run", str(tmp_path / "adir.toml")], "adir.toml"),
        ("case-not-utf8", ["run", str(tmp_path / "binary.toml")], "binary.toml"),
        ("out-exists", ["run", str(good), "--out", str(done)], "--overwrite"),
        ("out-is-file", ["run", str(good), "--out", str(tmp_path / "afile")], "afile"),
        ("out-under-file", ["run", str(good), "--out", str(tmp_path / "afile" / "run")], "afile"),
        ("out-foreign-dir", ["run", str(good), "--out", str(foreign), "--overwrite"], "foreign"),
        ("validate-out-exists", ["validate", str(good), "--out", str(done)], "--overwrite"),
        ("plot-not-run-dir", ["plot", str(tmp_path / "adir.toml")], "adir.toml"),
        ("plot-bad-h5", ["plot", str(fake)], "result.h5"),
        ("sweep-missing", ["sweep", str(sweep / "nope.toml")], "nope.toml"),
        ("sweep-not-utf8", ["sweep", str(sweep / "binary.toml")], "binary.toml"),
        ("sweep-workers", ["sweep", str(sweep / "unknown.toml"), "--workers", "0"], "--workers"),
        ("unknown-command", ["simulate", str(good)], "simulate"),
        ("unknown-option", ["run", str(good), "--fast"], "--fast"),
        ("bench-sizes", ["bench", "--sizes", "4"], "--sizes"),
        ("info-plot-format", ["info", str(good), "--plot", str(tmp_path / "setup.xyz")], ".xyz"),
        ("info-plot-folder", ["info", str(good), "--plot", str(tmp_path / "nowhere" / "setup.png")], "nowhere"),
        ("info-plot-directory", ["info", str(good), "--plot", str(tmp_path / "adir.toml")], "adir.toml"),
        ("sweep-out-file", ["sweep", str(sweep / "ok.toml"), "--out", str(tmp_path / "afile")], "afile"),
        ("grains-file-not-utf8", ["run", str(grains_case), "--out", str(tmp_path / "g")], "grains.file"),
        (
            "grains-file-seed-outside",
            ["run", str(far_case), "--out", str(tmp_path / "g")],
            "error: grains.file: data row 2",
        ),
    ]
    rows += [
        (f"sweep-{stem}", ["sweep", str(sweep / f"{stem}.toml")], key)
        for stem, key in [
            ("unknown", "foo"),
            ("no-case", "case"),
            ("empty-params", "parameters"),
            ("follow", "follow.grid.ny"),
            ("follow-type", "follow"),
            ("bad-run-key", "grid.nz"),
            ("bad-run-value", "grid.nx"),
        ]
    ]
    return rows


FILE_IDS = [  # the ids of file_cases (checked there)
    "case-missing",
    "case-directory",
    "case-not-utf8",
    "out-exists",
    "out-is-file",
    "out-under-file",
    "out-foreign-dir",
    "validate-out-exists",
    "plot-not-run-dir",
    "plot-bad-h5",
    "sweep-missing",
    "sweep-not-utf8",
    "sweep-workers",
    "unknown-command",
    "unknown-option",
    "bench-sizes",
    "sweep-unknown",
    "sweep-no-case",
    "sweep-empty-params",
    "sweep-follow",
    "sweep-follow-type",
    "sweep-bad-run-key",
    "sweep-bad-run-value",
    "info-plot-format",
    "info-plot-folder",
    "info-plot-directory",
    "sweep-out-file",
    "grains-file-not-utf8",
    "grains-file-seed-outside",
]


@pytest.mark.parametrize("which", FILE_IDS)
def test_bad_files_and_arguments(tmp_path, capsys, monkeypatch, which):
    monkeypatch.chdir(tmp_path)
    rows = {r[0]: r for r in file_cases(tmp_path)}
    assert sorted(rows) == sorted(FILE_IDS)
    _, args, key = rows[which]
    before = sorted(p.name for p in tmp_path.iterdir())
    check(capsys, main(args), key)
    assert no_outputs(tmp_path, before)
    assert (tmp_path / "done" / "summary.json").read_text() == "{}\n"  # nothing replaced
    assert (tmp_path / "foreign" / "notes.txt").is_file()


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root reads any file")
def test_unreadable_case_file(tmp_path, capsys):
    case = write(tmp_path, TINY)
    case.chmod(0)
    try:
        check(capsys, main(["run", str(case), "--out", str(tmp_path / "r")]), "case.toml")
    finally:
        case.chmod(0o644)
    assert not (tmp_path / "r").exists()


def test_unreadable_case_file_any_user(tmp_path, capsys, monkeypatch):
    """An OS error while reading (e.g. permission denied) names the file."""
    case = write(tmp_path, TINY)
    original = Path.read_bytes

    def deny(self):
        if self == case:
            raise PermissionError(13, "Permission denied", str(self))
        return original(self)

    monkeypatch.setattr(Path, "read_bytes", deny)
    err = check(capsys, main(["run", str(case), "--out", str(tmp_path / "r")]), "case.toml")
    assert "Permission denied" in err and not (tmp_path / "r").exists()


def test_missing_optional_dependency_is_no_bug(tmp_path, capsys, monkeypatch):
    import icepd.cli as cli

    def needs_fem(args):
        raise ModuleNotFoundError("No module named 'skfem'", name="skfem")

    monkeypatch.setitem(cli.COMMANDS, "validate", needs_fem)
    err = check(capsys, main(["validate", str(write(tmp_path, TINY))]), "icepd[fem]")
    assert "internal error" not in err


def test_each_bad_case_gets_its_own_message(tmp_path, capsys):
    """The bad cases above are told apart: ``icepd info`` gives each its own message (no two
    mistakes share a generic one), and the message names the key the case gets wrong."""
    messages = {}
    for name, text, extra, key in CASE_ERRORS:
        if name in RUN_ONLY:
            continue
        case = write(tmp_path, text, f"{name}.toml")
        messages[name] = check(capsys, main(["info", str(case), *extra]), key).replace(str(tmp_path), "DIR")
    shared = {m: [n for n in messages if messages[n] == m] for m in messages.values()}
    assert not {m: n for m, n in shared.items() if len(n) > 1}
    assert len(messages) >= 40


# ---------------------------------------------------------------- as a user sees it


def icepd(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "icepd.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=120
    )


def test_subprocess_not_utf8_and_memory(tmp_path):
    (tmp_path / "binary.toml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    r = icepd("run", "binary.toml", cwd=tmp_path)
    assert r.returncode == 2 and "binary.toml" in r.stderr and "UTF-8" in r.stderr
    assert "Traceback" not in r.stderr and r.stderr.count("\n") == 1
    write(tmp_path, TINY)
    r = icepd("run", "case.toml", "--set", "grid.nx=200000", "--set", "grid.ny=200000", cwd=tmp_path)
    assert r.returncode == 2 and "grid.nx" in r.stderr and "Traceback" not in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["binary.toml", "case.toml"]


def test_subprocess_argparse_error(tmp_path):
    r = icepd("run", "--no-such-flag", cwd=tmp_path)
    assert r.returncode == 2 and "--no-such-flag" in r.stderr and "Traceback" not in r.stderr


def test_internal_error_is_one_line_and_a_traceback_file(tmp_path, capsys, monkeypatch):
    import icepd.cli as cli

    def broken(args):
        raise ZeroDivisionError("a bug\nsecond line")

    monkeypatch.setitem(cli.COMMANDS, "info", broken)
    assert main(["info", str(write(tmp_path, TINY))]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "ZeroDivisionError: a bug" in err
    path = Path(err.rsplit("full traceback in ", 1)[1].strip())
    try:
        text = path.read_text()
        assert "Traceback" in text and "ZeroDivisionError" in text and "broken" in text
    finally:
        path.unlink()


# ---------------------------------------------------------------- never overwrite silently


def test_overwrite_replaces_only_when_asked(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    case = write(tmp_path, TINY)
    small = ["--quiet", "--no-figures"]
    assert main(["run", str(case), *small]) == 0  # default runs/tiny
    first = (tmp_path / "runs" / "tiny" / "summary.json").read_text()
    check(capsys, main(["run", str(case), *small]), "--overwrite")  # the default directory too
    out = tmp_path / "runs" / "tiny"
    assert (out / "summary.json").read_text() == first
    assert main(["run", str(case), "--set", "solver.steps=30", "--overwrite", *small]) == 0
    assert '"steps": 30' in (out / "summary.json").read_text()
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["tiny"]  # no old or partial copies
    capsys.readouterr()


def test_summary_has_compile_and_solver_time(tmp_path, capsys):
    import json

    case = write(tmp_path, TINY)
    assert main(["run", str(case), "--out", str(tmp_path / "r"), "--no-figures", "--quiet"]) == 0
    out = capsys.readouterr().out
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["compile_seconds"] >= 0 and 0 < s["solver_seconds"] <= s["wall_seconds"]
    assert s["bond_updates_per_second"] > 0
    assert "compile:" in out and "solver work" in out
