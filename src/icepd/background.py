"""A second process that prepares and finishes what a run needs while it runs.

``icepd run`` works on one core between its big parallel parts: compiling
the kernels on a cold cache, importing numba, building the model, drawing
the figures.  On a machine with two or more cores,
:meth:`BackgroundProcess.start` launches a second Python process (``python
-m icepd.background``) once the case is read.  On a cold numba cache it
compiles the run's node and observer kernels while the run compiles its
force kernel (job ``"warm_up"``, :mod:`icepd.solvers.warm_up`; 2-3 s off a
cold start); it imports matplotlib and the plotting modules while the run
imports numba and builds its model (about 0.5 s), and draws the figures
while the run writes ``result.h5`` and ``fields.vtu`` (job ``"figures"``).

Jobs are plain functions of :data:`JOBS` (for example ``"figures"``:
:func:`icepd.plot.plot_arrays`), called with pickled arguments and answered
with their pickled return value, in the order sent, over the process's
stdin and stdout (frames of an 8-byte length and a pickle; the first frame
the process sends, ``("ready", None)``, says its imports are done).  Nothing
depends on it: when the process cannot be started, dies, or a job fails,
:meth:`BackgroundProcess.result` raises :class:`BackgroundError` and the
caller does the work itself (:func:`icepd.io.write_run` draws the figures in
its own process then), so the run directory is the same either way.

``ICEPD_BACKGROUND=0`` turns it off.  The process lives in its own session,
so a Ctrl-C at the terminal reaches the run only (which stops it through
:meth:`BackgroundProcess.close`); when the run dies, its stdin closes and the
process exits.
"""

from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys
from collections import deque
from typing import BinaryIO

_HEADER = struct.Struct("!Q")
ENV_SWITCH = "ICEPD_BACKGROUND"
#: seconds a job may take (a hung process is killed and the run does the job itself)
JOB_TIMEOUT = 600.0


class BackgroundError(RuntimeError):
    """The background process could not do a job (it died, or the job raised)."""


def _write_frame(stream: BinaryIO, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_HEADER.pack(len(data)) + data)
    while view:  # an unbuffered pipe may take part of it
        written = stream.write(view)
        view = view[written if written is not None else 0:]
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
    def start(cls, figures: bool = True) -> "BackgroundProcess | None":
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
            proc = subprocess.Popen([sys.executable, "-m", "icepd.background", *flags], stdin=subprocess.PIPE,
                                    stdout=subprocess.PIPE, start_new_session=True, bufsize=0)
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
        import select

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


#: a run estimated above this gets no background process (its model built twice, or its figure
#: arrays copied there, would cost memory the estimate of ``icepd info`` does not count; the
#: seconds saved are small beside such a run)
BUILD_TWICE_MAX_BYTES = 1 << 30


def start_background(case, figures: bool) -> BackgroundProcess | None:
    """The background process of an ``icepd run`` of ``case``: it imports the plotting libraries
    (when ``figures``) and is then ready for the kernel warm-up of a dynamic case on a cold
    cache (:func:`icepd.solvers.warm_up.start_warm_up`) and the figures.  None when there is
    nothing for it to do or it is not :func:`enabled`.

    (Tried and left out: computing the grains there while the run imports numba.  The run
    waited 0.35 s for them and was not faster: 4.07, 4.85, 4.27, 4.89 s against 3.77, 4.70,
    4.33, 4.00 s without, alternating.)"""
    from .memory import case_memory_bytes

    if case_memory_bytes(case) > BUILD_TWICE_MAX_BYTES:
        return None  # a large run: its second model, or a copy of its figure arrays, would cost memory
    warm_up = case.solver.kind == "dynamic" and not case.indenter
    if not (figures or warm_up):
        return None
    return BackgroundProcess.start(figures=figures)


def _figures(data, out, lx, ly, title):
    from .plot import plot_arrays

    return [str(p) for p in plot_arrays(data, out, lx, ly, title=title)]


def _warm_up(case):
    from .solvers.warm_up import needs_warm_up, warm_up

    return warm_up(case) if needs_warm_up(case) else "kernels already cached"


#: what the background process can do: job name -> function of the job's arguments
JOBS = {"figures": _figures, "warm_up": _warm_up}


def _prepare() -> None:
    """Imports the jobs need, done before the first job arrives (the reason for the process)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401
    import scipy.spatial  # noqa: F401  (grain boundaries of the damage figure)

    from . import plot, plot_contact, plot_strength  # noqa: F401


def serve(jobs_in: BinaryIO, replies_out: BinaryIO, figures: bool = True) -> None:
    """Answer jobs until ``jobs_in`` closes; the plotting imports (``figures``) come first,
    then the first frame, ``("ready", None)``."""
    if figures:
        _prepare()
    _write_frame(replies_out, ("ready", None))
    while True:
        try:
            job, args = _read_frame(jobs_in)
        except EOFError:
            return
        try:
            reply = ("ok", JOBS[job](*args))
        except Exception as exc:  # reported to the run, which then does the job itself
            reply = ("error", f"{type(exc).__name__}: {exc}")
        _write_frame(replies_out, reply)


def main() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the run handles Ctrl-C and closes us
    replies = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # a stray print cannot corrupt the replies
    try:
        serve(sys.stdin.buffer, replies, figures="--no-figures" not in sys.argv[1:])
    except (BrokenPipeError, KeyboardInterrupt):
        pass


if __name__ == "__main__":
    main()
