"""A reader that closes the pipe early (``icepd info CASE | head``) is not an internal error."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

CASE = Path(__file__).resolve().parents[1] / "cases" / "fracture.toml"


def test_closed_pipe_is_quiet():
    """``icepd info`` into a reader that takes one line: no 'internal error', no traceback file named
    (it printed 'internal error: BrokenPipeError' and exited 1 before)."""
    cmd = f"'{sys.executable}' -c 'import sys; from icepd.cli import main; sys.exit(main())' info '{CASE}' | head -1"
    out = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0  # the pipeline's status is head's
    assert len(out.stdout.splitlines()) == 1
    assert "internal error" not in out.stderr and "Traceback" not in out.stderr, out.stderr
