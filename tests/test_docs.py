"""The documentation's commands and examples, run so that they cannot go stale.

Every fenced code block of ``README.md`` and ``docs/**/*.md`` is read.  In a
shell block (```bash, ```console, ```sh, ```shell) each line is a command:
comments (``# ...``) and a ``$ `` prompt are dropped, ``&&`` and ``;``
separate commands on one line, a trailing backslash continues one, and leading ``NAME=value`` assignments are the
command's environment.  A command is an **icepd command** when its program is
``icepd`` (also ``.venv/bin/icepd``) or ``python -m icepd.cli``.  The rules:

Fast set (``pytest``; the whole fast part takes a few seconds):

- ``icepd info``, ``icepd cases`` (the listing), ``icepd --help``, ``icepd CMD --help``,
  ``--version``: run for real, in-process (:func:`icepd.cli.main`); exit status 0.
- ``icepd run CASE [--set ...]`` and ``icepd validate CASE [--set ...]``:
  ``icepd info CASE [--set ...]`` with the same case and overrides, exit
  status 0: the case file exists (or is a shipped case's name) and every override names a valid key and
  value; a ``DIR/NAME.toml`` that an earlier ``icepd cases --copy NAME DIR`` of the same block writes
  is checked as the shipped ``NAME`` (the copy is not written in the fast set).  ``icepd sweep SWEEP``: the sweep file is read and every run's case
  validated (:func:`icepd.studies.sweep.check_runs`, what ``icepd sweep`` does
  before its first run).
- every icepd command's arguments parse (:func:`icepd.cli.build_parser`);
  this is all that is checked of ``icepd run --resume DIR`` (it needs a
  stopped run), ``icepd bench`` (a benchmark, not a check) and ``icepd plot``
  / ``icepd animate``, whose run directory must be one that an earlier
  ``icepd run`` of the same block writes (its ``--out``, or
  ``runs/CASE_NAME``).
- within one block no two ``run`` / ``validate`` commands write the same
  directory without ``--overwrite`` (the second would stop with exit status
  2: icepd never replaces a run silently).
- other commands (``pip``, ``pytest``, ``python benchmarks/run.py``, ...) are
  not run; every repository path they name (``tests/...``, ``examples/...``)
  must exist.
- a ```toml block must parse; a ```python block runs, in-process, in a
  temporary directory holding copies of ``cases/`` and ``sweeps/``, unless
  its first line is ``# slow`` (then it runs in the slow set).

Slow set (``pytest -m slow``): each shell block's icepd commands run for
real, in order, as subprocesses in a temporary directory holding copies of
``cases/`` and ``sweeps/`` (so ``runs/...`` and ``setup.png`` land there,
never in the repository), each with exit status 0 -- except ``--resume``
(needs a stopped run: ``tests/test_checkpoint.py`` stops and resumes runs by
SIGTERM) and ``icepd bench`` without ``--quick`` (minutes of benchmark).
All blocks take tens of minutes (the sweeps of the paper's study and of the
grain size, the validations at the paper's resolutions); select one with
``-k``, e.g. ``-k README``.

Placeholders: a command with ``...`` or a word of two or more capitals
(``CASE``, ``RUN_DIR``, ``HOST``, ``PID``; environment assignments aside) is
an example to adapt, not to run: it is skipped by this rule, in both sets,
and counted (:func:`test_placeholder_rule_skips_only_placeholders`).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DOC_FILES = [REPO / "README.md"] + sorted((REPO / "docs").rglob("*.md"))
SHELL = {"bash", "console", "sh", "shell"}
INPUT_DIRS = ("cases", "sweeps")  # what the commands read, copied into each temporary directory
PLACEHOLDER = re.compile(r"\.\.\.|[A-Z][A-Z0-9_]*[A-Z]")
ENV_ASSIGNMENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*=")
FENCE = re.compile(r"^(\s*)(```+|~~~+)\s*([\w+-]*)")


@dataclass
class Block:
    path: Path
    line: int  # of the opening fence, 1-based
    lang: str
    text: str

    @property
    def id(self) -> str:
        return f"{self.path.relative_to(REPO)}:{self.line}"


@dataclass
class Command:
    block: Block
    source: str  # the line as written
    env: dict = field(default_factory=dict)
    argv: list = field(default_factory=list)  # the program and its arguments
    icepd: list | None = None  # icepd's arguments, for an icepd command

    @property
    def placeholder(self) -> bool:
        return any(PLACEHOLDER.search(a) for a in self.argv[1:])


def code_blocks(path: Path) -> list[Block]:
    """The fenced code blocks of a Markdown file (indented fences, inside lists, included)."""
    blocks, lines, i = [], path.read_text(encoding="utf-8").split("\n"), 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, fence, lang = len(m.group(1)), m.group(2), m.group(3).lower()
        body, j = [], i + 1
        while j < len(lines) and not lines[j].strip().startswith(fence[:3]):
            body.append(lines[j][indent:] if lines[j][:indent].isspace() else lines[j])
            j += 1
        blocks.append(Block(path, i + 1, lang, "\n".join(body)))
        i = j + 1
    return blocks


ALL_BLOCKS = [b for p in DOC_FILES for b in code_blocks(p)]
SHELL_BLOCKS = [b for b in ALL_BLOCKS if b.lang in SHELL]


def _icepd_args(argv: list[str]) -> list[str] | None:
    prog = Path(argv[0]).name
    if prog == "icepd":
        return argv[1:]
    if re.fullmatch(r"python[0-9.]*", prog) and argv[1:3] in (["-m", "icepd.cli"], ["-m", "icepd"]):
        return argv[3:]
    return None


def commands(block: Block) -> list[Command]:
    """The commands of a shell block, in order."""
    out = []
    for raw in block.text.replace("\\\n", " ").split("\n"):  # a trailing backslash continues the line
        line = raw.strip()
        if line.startswith("$ "):
            line = line[2:]
        tokens = shlex.split(line, comments=True)
        segment: list[str] = []
        for tok in tokens + ["&&"]:
            if tok not in ("&&", ";"):
                segment.append(tok)
                continue
            if segment:
                env = {}
                while segment and ENV_ASSIGNMENT.match(segment[0]):
                    key, value = segment.pop(0).split("=", 1)
                    env[key] = value
                out.append(Command(block, line, env, segment, _icepd_args(segment)))
            segment = []
    return out


ALL_COMMANDS = [c for b in SHELL_BLOCKS for c in commands(b)]
ICEPD_COMMANDS = [c for c in ALL_COMMANDS if c.icepd is not None and not c.placeholder]


def _parse(args: list[str]):
    from icepd.cli import build_parser

    try:
        return build_parser().parse_args(args)
    except SystemExit as exc:
        raise AssertionError(f"icepd {' '.join(args)}: arguments do not parse (exit {exc.code})") from None


def _main(args: list[str]) -> tuple[int, str]:
    from icepd.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(args)
    return status, out.getvalue() + err.getvalue()


def _workdir(tmp: Path) -> Path:
    """A directory holding copies of the inputs the commands read."""
    for name in INPUT_DIRS:
        shutil.copytree(REPO / name, tmp / name)
    return tmp


def _writes(args) -> Path | None:
    """The directory an ``icepd run`` / ``validate`` writes (``--out`` or the default from the case name)."""
    if args.command not in ("run", "validate") or getattr(args, "resume", None):
        return None
    if args.out:
        return Path(args.out)
    from icepd.case import load_case

    case = REPO / args.case
    name = load_case(case if case.is_file() else args.case, args.overrides).name  # else a shipped case's name
    return Path("runs") / (name + ("-validation" if args.command == "validate" else ""))


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return _workdir(tmp_path_factory.mktemp("docs-commands"))


# --------------------------------------------------------------------------- fast set


def test_the_documentation_has_commands_to_check():
    """The extraction finds the blocks (a broken parser would pass every test below vacuously)."""
    readme = [c for c in ICEPD_COMMANDS if c.block.path.name == "README.md"]
    assert len(readme) >= 5, [c.source for c in readme]
    assert {c.icepd[0] for c in ICEPD_COMMANDS} >= {"run", "info", "validate", "sweep", "plot", "animate", "bench"}
    # the Quick start's first line ends in an icepd command after two install steps
    quick = [c for c in ALL_COMMANDS if c.block.path.name == "README.md" and c.block.line == SHELL_BLOCKS[0].line]
    assert [c.icepd for c in quick][2] == ["run", "cases/fracture.toml"]


@pytest.mark.parametrize("cmd", ICEPD_COMMANDS, ids=lambda c: f"{c.block.id} {' '.join(c.icepd)[:60]}")
def test_icepd_command(cmd, workdir, monkeypatch):
    """Each icepd command of the documentation: its fast check (module docstring)."""
    monkeypatch.chdir(workdir)
    for key, value in cmd.env.items():
        monkeypatch.setenv(key, value)
    args = cmd.icepd
    if "--help" in args or "-h" in args or args == ["--version"]:
        status, text = _main(args)
        assert status == 0 and ("usage:" in text or "icepd" in text), text
        return
    parsed = _parse(args)
    if parsed.command == "info" or (parsed.command == "cases" and not parsed.copy):
        status, text = _main(args)
        assert status == 0, text
        assert "nodes" in text or "fracture" in text
    elif parsed.command in ("run", "validate") and parsed.case is not None:
        case = _copied(cmd).get(Path(parsed.case), parsed.case)
        info = ["info", case] + [x for o in parsed.overrides for x in ("--set", o)]
        status, text = _main(info)
        assert status == 0, f"{cmd.source}: icepd {' '.join(info)}\n{text}"
    elif parsed.command == "sweep":
        from icepd.studies.sweep import check_runs, load_sweep

        spec = load_sweep(parsed.sweep)
        check_runs(spec)
        assert spec.runs()
    elif parsed.command in ("plot", "animate"):
        earlier = commands(cmd.block)
        earlier = [c for c in earlier[: earlier.index(cmd)] if c.icepd and not c.placeholder]
        written = {_writes(_parse(c.icepd)) for c in earlier}
        assert Path(parsed.run_dir) in written, (
            f"{cmd.source}: no earlier icepd run of this block writes {parsed.run_dir} (writes {written})"
        )


def _copied(cmd: Command) -> dict[Path, str]:
    """{DIR/NAME.toml: NAME} for each ``icepd cases --copy NAME DIR`` before ``cmd`` in its block."""
    earlier = commands(cmd.block)
    copies = [
        getattr(_parse(c.icepd), "copy", None) for c in earlier[: earlier.index(cmd)] if c.icepd and not c.placeholder
    ]
    return {Path(folder) / f"{name.removesuffix('.toml')}.toml": name for name, folder in filter(None, copies)}


@pytest.mark.parametrize("block", [b for b in SHELL_BLOCKS if any(c.icepd for c in commands(b))], ids=lambda b: b.id)
def test_a_block_never_writes_one_directory_twice(block):
    """Following a block line by line works: no run meets the overwrite refusal of an earlier one."""
    seen = {}
    for c in commands(block):
        if c.icepd is None or c.placeholder:
            continue
        args = _parse(c.icepd)
        out = _writes(args)
        if out is None or getattr(args, "overwrite", False):
            continue
        assert out not in seen, f"{block.id}: {c.source!r} writes {out}, as {seen.get(out)!r} did before it"
        seen[out] = c.source


REPO_PATH = re.compile(r"^(?:cases|sweeps|tests|examples|benchmarks|docs|src)/[\w./-]+$")


@pytest.mark.parametrize("cmd", [c for c in ALL_COMMANDS if c.icepd is None], ids=lambda c: c.block.id)
def test_other_commands_name_existing_files(cmd):
    """Commands that are not icepd's (pip, pytest, python scripts) are not run; the repository paths they
    name exist, and a Python script they run is a file."""
    paths = [a for a in cmd.argv if REPO_PATH.match(a)]
    for p in paths:
        assert (REPO / p).exists(), f"{cmd.block.id}: {cmd.source!r} names {p}, which does not exist"
    if Path(cmd.argv[0]).name.startswith("python") and len(cmd.argv) > 1 and cmd.argv[1].endswith(".py"):
        assert cmd.argv[1] in paths


def test_placeholder_rule_skips_only_placeholders():
    """The placeholder rule is explicit: it skips the commands with CAPITALS or ``...`` and no other."""
    skipped = [c for c in ALL_COMMANDS if c.icepd is not None and c.placeholder]
    for c in skipped:
        assert any(PLACEHOLDER.search(a) for a in c.argv[1:])
    assert not any(c.placeholder for c in ICEPD_COMMANDS)
    # the rule itself: a cluster address and a run directory are placeholders, a case file is not
    assert PLACEHOLDER.search("tcp://HOST:8786") and PLACEHOLDER.search("RUN_DIR/case.toml")
    assert not PLACEHOLDER.search("cases/fracture.toml") and not PLACEHOLDER.search("material.E=9e9")


@pytest.mark.parametrize("block", [b for b in ALL_BLOCKS if b.lang == "toml"], ids=lambda b: b.id)
def test_toml_blocks_parse(block):
    tomllib.loads(block.text)


PYTHON_BLOCKS = [b for b in ALL_BLOCKS if b.lang == "python"]


def _run_python(block: Block, where: Path, monkeypatch) -> float:
    """Run ``block`` in ``where``; returns the CPU seconds this process spent on it (all its threads:
    the work the example costs, which other jobs on the machine do not inflate as they do wall time)."""
    monkeypatch.chdir(where)
    start = time.process_time()
    exec(compile(block.text, block.id, "exec"), {"__name__": "__docs__"})
    return time.process_time() - start


@pytest.mark.parametrize("block", [b for b in PYTHON_BLOCKS if not b.text.startswith("# slow")], ids=lambda b: b.id)
def test_python_block(block, tmp_path, monkeypatch):
    """A short Python example runs in a temporary directory (copies of the inputs; its outputs land there),
    in under 5 CPU seconds of this process once numba's cache holds the kernels (a cold cache times the
    compile, not the example; CPU time, not wall time, so a loaded machine does not fail it: the
    README's example measured 9.0 s of wall time at load 7-9 and passed at 3-4 s when quiet)."""
    from icepd.kernels.cache import kernels_cached

    warm = kernels_cached()
    seconds = _run_python(block, _workdir(tmp_path), monkeypatch)
    if warm:
        assert seconds < 5, f"{block.id} took {seconds:.1f} s of CPU: mark it '# slow' on its first line"


LINK = re.compile(r"\]\(([^)\s]+)\)")


@pytest.mark.parametrize("path", DOC_FILES, ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_resolve(path):
    """Every relative link of a page names a file that exists (on GitHub as on the site)."""
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)
    for target in LINK.findall(text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        file = target.split("#", 1)[0]
        assert (path.parent / file).exists(), f"{path.name}: link {target} names no file"


def _hook(name: str):
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"docs_hook_{name}", REPO / "docs" / "hooks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_case_reference_lists_every_key_of_the_schema():
    """The reference page's tables are the schema: a row per field of every table, with its default."""
    import dataclasses

    from icepd.case import ARRAYS, TABLES, TOP_SCALARS

    text = _hook("case_reference").reference_markdown()
    for name, cls in list(TABLES.items()) + list(ARRAYS.items()):
        heading = f"## `[{name}]`" if name in TABLES else f"## `[[{name}]]`"
        assert heading in text
        section = text.split(heading, 1)[1].split("\n## ", 1)[0]
        for f in dataclasses.fields(cls):
            assert f"| `{f.name}` |" in section, f"{name}.{f.name}"
    for key in TOP_SCALARS:
        assert f"| `{key}` | string |" in text
    grid = text.split("## `[grid]`", 1)[1].split("\n## ", 1)[0]
    assert "| `nx` | integer | **required** | must be &gt;= 2 |" in grid
    assert "| `virtual_layers` | integer | `3` |" in grid
    material = text.split("## `[material]`", 1)[1].split("\n## ", 1)[0]
    assert '| `model` | string | `"isotropic"` | one of `"isotropic"`, `"ice"` |' in material
    assert "| `density` | number | `917.0` | must be &gt; 0 | kg/m^3 |" in material


def test_case_reference_page_gets_the_tables():
    """The hook fills the reference page: the marker and the note for unbuilt readers give way to the tables."""
    hook = _hook("case_reference")
    page = (REPO / "docs" / "case-files.md").read_text(encoding="utf-8")
    assert page.count(hook.MARKER) == 1
    built = hook.fill(page)
    assert hook.MARKER not in built and hook.END not in built and "generated when the site is built" not in built
    assert "## `[solver]`" in built and "## Shapes and regions" in built


def test_case_reference_units_come_from_the_doc_strings():
    hook = _hook("case_reference")
    assert hook.units("velocity (m/s), traction (Pa), displacement (m, final) or total force (N)") == "m/s, Pa, m, N"
    assert hook.units("penalty k (N/m^4: force density per metre of overlap)") == "N/m^4"
    assert hook.units("c-axis angle(s) in degrees") == ""  # "(s)" after a word is no unit


def test_importing_the_case_schema_loads_no_numba():
    code = "import sys, icepd.case; assert 'numba' not in sys.modules, 'numba loaded'"
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=REPO)


def test_api_pages_cover_every_top_level_module():
    hook = _hook("api_pages")
    found = dict(hook.api_modules(REPO / "src" / "icepd"))
    on_disk = {p.stem for p in (REPO / "src" / "icepd").glob("*.py") if not p.stem.startswith("_")}
    on_disk |= {p.parent.name for p in (REPO / "src" / "icepd").glob("*/__init__.py")}
    assert set(found) == on_disk
    assert "::: icepd.case\n" in hook.page_markdown("case", False)
    packages = [name for name, is_pkg in found.items() if is_pkg]
    assert packages and all("show_submodules: true" in hook.page_markdown(p, True) for p in packages)


def test_readme_home_page_links_into_docs():
    hook = _hook("readme_home")
    assert (
        hook.home_markdown("[a](docs/strength.md) ![f](docs/figures/x.png) [c](cases/x)")
        == "[a](strength.md) ![f](figures/x.png) [c](cases/x)"
    )


# --------------------------------------------------------------------------- slow set


def _slow_commands(block: Block) -> list[Command]:
    keep = []
    for c in commands(block):
        if c.icepd is None or c.placeholder or "--resume" in c.icepd:
            continue
        if c.icepd[0] == "bench" and "--quick" not in c.icepd:
            continue
        keep.append(c)
    return keep


@pytest.mark.slow
@pytest.mark.parametrize("block", [b for b in SHELL_BLOCKS if _slow_commands(b)], ids=lambda b: b.id)
def test_block_runs_for_real(block, tmp_path):
    """The block's icepd commands, run in order as a user would, in a temporary directory."""
    work = _workdir(tmp_path)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO / "src"), os.environ.get("PYTHONPATH", "")])}
    before = _repo_runs()
    for c in _slow_commands(block):
        proc = subprocess.run(
            [sys.executable, "-m", "icepd.cli", *c.icepd],
            cwd=work,
            env={**env, **c.env},
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0, f"{c.source}\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
        if c.icepd[0] in ("run", "validate"):
            out = _writes(_parse(c.icepd))
            assert (work / out).is_dir() and any((work / out).iterdir()), f"{c.source}: {out} not written"
    assert _repo_runs() == before, "a documented command wrote into the repository's runs/"


def _repo_runs() -> dict:
    """The repository's runs/ directory: entry name -> modification time."""
    runs = REPO / "runs"
    return {p.name: p.stat().st_mtime_ns for p in runs.iterdir()} if runs.is_dir() else {}


@pytest.mark.slow
@pytest.mark.parametrize("block", [b for b in PYTHON_BLOCKS if b.text.startswith("# slow")], ids=lambda b: b.id)
def test_slow_python_block(block, tmp_path, monkeypatch):
    _run_python(block, _workdir(tmp_path), monkeypatch)
