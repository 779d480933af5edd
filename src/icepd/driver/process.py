"""The second process's plumbing: start it, send jobs, read answers, stop it.

Frames of an 8-byte length and a pickle over the process's stdin and stdout;
the first frame the process sends, ``("ready", None)``, says its imports are
done.  What the process does (its jobs) is :mod:`icepd.driver.background`,
the module it runs; this one imports nothing from icepd, so the process
loads only what its jobs need.
"""

from __future__ import annotations

import os
import pickle
import select
import struct
import subprocess
import sys
from collections import deque
from typing import BinaryIO

_HEADER = struct.Struct("!Q")
ENV_SWITCH = "ICEPD_BACKGROUND"
#: the module the process runs (``python -m``): its jobs are there
SERVER_MODULE = "icepd.driver.background"
#: seconds a job may take (a hung process is killed and the run does the job itself)
JOB_TIMEOUT = 600.0


class BackgroundError(RuntimeError):
    """The background process could not do a job (it died, or the job raised)."""


def _write_frame(stream: BinaryIO, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_HEADER.pack(len(data)) + data)
    while view:  # an unbuffered pipe may take part of it
        written = stream.write(view)
        view = view[written if written is not None else 0 :]
    stream.flush()


def _read_exactly(stream: BinaryIO, size: int) -> bytes:
    """``size`` bytes (an unbuffered pipe returns what is there: read until all came)."""
    chunks, got = [], 0
    while got < size:
        chunk = stream.read(size - got)
        if not chunk:
            break
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def _read_frame(stream: BinaryIO):
    head = _read_exactly(stream, _HEADER.size)
    if len(head) < _HEADER.size:
        raise EOFError("the other process closed the pipe")
    (size,) = _HEADER.unpack(head)
    data = _read_exactly(stream, size)
    if len(data) < size:
        raise EOFError("the other process closed the pipe mid-frame")
    return pickle.loads(data)


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def enabled() -> bool:
    """True unless ``ICEPD_BACKGROUND=0`` or fewer than two usable cores."""
    return os.environ.get(ENV_SWITCH, "1").strip() not in ("0", "false", "no", "off") and usable_cores() >= 2


class BackgroundProcess:
    """The parent's handle: :meth:`submit` a job, later :meth:`result`; :meth:`close` at the end."""

    def __init__(self, proc: subprocess.Popen):
        self.proc = proc
        self._pending: deque[str] = deque()  # submitted jobs not yet answered, oldest first
        self.ready = False  # its imports are done (its first frame says so)
        self.failed: str | None = None  # why it stopped being usable

    @classmethod
    def start(cls, figures: bool = True) -> BackgroundProcess | None:
        """Launch the process (no waiting for it); None when :func:`enabled` is false or it cannot start.

        ``figures``: it imports the plotting libraries first, before any job.  (Not after
        the kernel warm-up: on a warm cache that put the imports into the run's first
        solver steps, and the solver's thread probe then chose one thread for 420 steps
        that two ran faster: solver 2.8-3.3 s instead of 2.4 s.)
        """
        if not enabled():
            return None
        flags = [] if figures else ["--no-figures"]
        try:
            # unbuffered replies: a waiting select() on the pipe then sees every frame
            proc = subprocess.Popen(
                [sys.executable, "-m", SERVER_MODULE, *flags],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                start_new_session=True,
                bufsize=0,
            )
        except OSError:
            return None
        return cls(proc)

    @property
    def pending(self) -> str | None:
        """The oldest job submitted and not yet answered (the one :meth:`result` answers), or None."""
        return self._pending[0] if self._pending else None

    def settle(self) -> None:
        """Read (and drop) the answers of all pending jobs."""
        while self._pending:
            try:
                self.result()
            except BackgroundError:
                pass

    @property
    def usable(self) -> bool:
        return self.failed is None and self.proc.poll() is None

    def submit(self, job: str, *args) -> bool:
        """Queue ``job(*args)``; False (nothing sent) when the process is not usable.
        Jobs run in the order sent; :meth:`result` answers them in that order."""
        if not self.usable:
            return False
        try:
            _write_frame(self.proc.stdin, (job, args))
        except (OSError, ValueError, pickle.PicklingError, TypeError, AttributeError) as exc:
            self.failed = f"could not send {job!r}: {exc}"
            return False
        self._pending.append(job)
        return True

    def _answered_within(self, timeout: float | None) -> bool:
        """Whether the process's next frame starts within ``timeout`` seconds (None: wait)."""
        if timeout is None or os.name == "nt":  # (no select on pipes there: wait)
            return True

        readable, _, _ = select.select([self.proc.stdout], [], [], timeout)
        return bool(readable)

    def _read(self, during: str, timeout: float | None = None):
        if not self._answered_within(timeout):
            self.failed = f"the background process did not answer within {timeout:g} s during {during}"
            self.proc.kill()
            raise BackgroundError(self.failed)
        try:
            return _read_frame(self.proc.stdout)
        except (EOFError, OSError, pickle.UnpicklingError) as exc:
            self.failed = f"the background process stopped during {during} ({exc})"
            raise BackgroundError(self.failed) from None

    def wait_ready(self, timeout: float | None) -> bool:
        """Wait, at most ``timeout`` seconds, until the process has done its imports (it is
        idle then, unless given a job); False when it is not ready by then or not usable."""
        if not self.ready and self.usable:
            if not self._answered_within(timeout):
                return False
            try:
                status, _ = self._read("its imports")
            except BackgroundError:
                return False
            self.ready = status == "ready"
        return self.ready

    def result(self):
        """The return value of the oldest pending job (waits); :class:`BackgroundError` if it failed."""
        if not self._pending:
            raise BackgroundError("no job was submitted")
        job = self._pending.popleft()
        if not self.wait_ready(timeout=JOB_TIMEOUT):
            self.failed = self.failed or f"the background process never became ready for {job!r}"
            self.proc.kill()
            raise BackgroundError(self.failed)
        status, value = self._read(repr(job), timeout=JOB_TIMEOUT)
        if status != "ok":
            raise BackgroundError(f"{job}: {value}")
        return value

    def close(self, wait: bool = False) -> None:
        """End the process: closing its stdin makes it exit once its job is done.
        With ``wait``, wait for that (killing it after 2 s); without, the run need
        not wait for the other interpreter's shutdown (0.1-0.3 s)."""
        try:
            if self.proc.stdin and not self.proc.stdin.closed:
                self.proc.stdin.close()
        except OSError:
            pass
        if wait:
            try:
                self.proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout:
            self.proc.stdout.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close(wait=True)
        return False
