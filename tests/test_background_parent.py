"""The background process (driver/background.py, driver/process.py) ends when the run that started
it dies without closing it: its stdin (the job pipe) closes with the run, and it exits on that EOF."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time

import pytest

# The run: start the background process, wait until its imports are done (it then waits for a job),
# print its pid, then wait to be killed (never closing the process).
PARENT = """
import sys, time
from icepd.driver.process import BackgroundProcess
proc = BackgroundProcess.start(figures=False)
if proc is None or not proc.wait_ready(timeout=120):
    print("unavailable", flush=True)
    sys.exit(0)
print(proc.proc.pid, flush=True)
time.sleep(600)
"""

#: generous bound on waits (s): only a failure waits this long, a pass takes well under a second
PATIENCE = 120.0


def _read_line(stream, timeout: float) -> str:
    readable, _, _ = select.select([stream], [], [], timeout)
    assert readable, f"no line from the run within {timeout:g} s"
    return stream.readline().decode().strip()


@pytest.mark.skipif(os.name != "posix", reason="SIGKILL and select on pipes: POSIX")
def test_background_process_exits_when_its_run_is_killed():
    """Kill the run with SIGKILL (no clean-up runs in it), then wait for the background process to end.
    The background process inherits the run's stderr; the test holds the only other copy's read end, so
    EOF there means every process holding the write end, the background one included, is exiting;
    then its pid is polled until it is gone.  Each wait is bounded by PATIENCE (a hung background process fails the test); no duration is asserted."""
    env = dict(os.environ, ICEPD_BACKGROUND="1")
    run = subprocess.Popen(
        [sys.executable, "-c", PARENT], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, bufsize=0
    )
    try:
        line = _read_line(run.stdout, PATIENCE)
        if line == "unavailable":
            pytest.skip("background process disabled here (ICEPD_BACKGROUND or fewer than two cores)")
        background_pid = int(line)
        assert _alive(background_pid)
        run.send_signal(signal.SIGKILL)
        assert run.wait(timeout=PATIENCE) == -signal.SIGKILL
        stderr = b""
        while True:  # until EOF: the background process has closed its copy of the run's stderr
            readable, _, _ = select.select([run.stderr], [], [], PATIENCE)
            assert readable, f"background process {background_pid} still running {PATIENCE:g} s after its run died"
            chunk = os.read(run.stderr.fileno(), 65536)
            if not chunk:
                break
            stderr += chunk
        assert b"Traceback" not in stderr, stderr.decode(errors="replace")
        deadline = time.monotonic() + PATIENCE  # its fds close a moment before it is gone
        while _alive(background_pid):
            assert time.monotonic() < deadline, f"background process {background_pid} did not exit"
            time.sleep(0.01)
    finally:
        if run.poll() is None:
            run.kill()
        run.wait()
        run.stdout.close()
        run.stderr.close()


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie waiting for its reaper counts as ended)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
    except OSError:  # no /proc: ask the kernel
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True
