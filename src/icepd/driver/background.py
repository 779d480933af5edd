"""A second process that prepares and finishes what a run needs while it runs.

``icepd run`` works on one core between its big parallel parts: compiling
the kernels on a cold cache, importing numba, building the model, drawing
the figures.  On a machine with two or more cores,
:meth:`BackgroundProcess.start` launches a second Python process (``python
-m icepd.driver.background``) once the case is read.  On a cold numba cache it
compiles the run's node and observer kernels while the run compiles its
force kernel (job ``"warm_up"``, :mod:`icepd.driver.warm_up`; 2-3 s off a
cold start); it imports matplotlib and the plotting modules while the run
imports numba and builds its model (about 0.5 s), and draws the figures
while the run writes ``result.h5`` and ``fields.vtu`` (job ``"figures"``).

Jobs are plain functions of :data:`JOBS` (for example ``"figures"``:
:func:`icepd.figures.run.plot_arrays`), called with pickled arguments and answered
with their pickled return value, in the order sent, over the process's
stdin and stdout (frames of an 8-byte length and a pickle; the first frame
the process sends, ``("ready", None)``, says its imports are done).  Nothing
depends on it: when the process cannot be started, dies, or a job fails,
:meth:`BackgroundProcess.result` raises :class:`BackgroundError` and the
caller does the work itself (:func:`figure_writer` draws the figures in
the run's own process then), so the run directory is the same either way.

``ICEPD_BACKGROUND=0`` turns it off.  The process lives in its own session,
so a Ctrl-C at the terminal reaches the run only (which stops it through
:meth:`BackgroundProcess.close`); when the run dies, its stdin closes and the
process exits.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from icepd.driver.process import BackgroundError, BackgroundProcess, _read_frame, _write_frame


def start_background(case, figures: bool) -> BackgroundProcess | None:
    """The background process of an ``icepd run`` of ``case``: it imports the plotting libraries
    (when ``figures``) and is then ready for the kernel warm-up of a dynamic case on a cold
    cache (:func:`icepd.driver.warm_up.start_warm_up`) and the figures.  None when there is
    nothing for it to do or it is not :func:`enabled`.

    (Tried and left out: computing the grains there while the run imports numba.  The run
    waited 0.35 s for them and was not faster: 4.07, 4.85, 4.27, 4.89 s against 3.77, 4.70,
    4.33, 4.00 s without, alternating.)"""
    from icepd.model.memory import BUILD_TWICE_MAX_BYTES, case_memory_bytes

    if case_memory_bytes(case) > BUILD_TWICE_MAX_BYTES:
        return None  # a large run: its second model, or a copy of its figure arrays, would cost memory
    warm_up = case.solver.kind == "dynamic" and not case.indenter
    if not (figures or warm_up):
        return None
    return BackgroundProcess.start(figures=figures)


def start_for_run(case, figures: bool) -> BackgroundProcess | None:
    """The background process :func:`icepd.driver.runner.run` starts for itself when its caller gave
    none (``icepd.run()`` from Python): as :func:`start_background`, but only when there is work
    for it in this run, the figures (``figures``) or the warm-up of a cold cache (given to it at
    once, :func:`icepd.driver.warm_up.start_warm_up`).  The caller closes it."""
    from icepd.driver.warm_up import needs_warm_up, start_warm_up

    if not (figures or needs_warm_up(case)):
        return None
    background = start_background(case, figures)
    start_warm_up(case, background)
    return background


def figure_writer(background: BackgroundProcess | None) -> Callable:
    """The ``figures`` callback of :func:`icepd.output.run_dir.write_run`: the figures are drawn
    by ``background`` while the run writes its other files, or by this process when there is
    no background process or it cannot draw them (it died, or the job failed)."""

    def start(result, tmp: Path) -> Callable[[], None]:
        submitted = False
        if background is not None:
            from icepd.figures.run import figure_data

            data, lx, ly, title = figure_data(result)
            background.settle()  # earlier jobs' answers first
            submitted = background.submit("figures", data, str(tmp), lx, ly, title)

        def finish() -> None:
            if submitted:
                try:
                    background.result()
                    return
                except BackgroundError:
                    pass
            from icepd.figures.run import plot_result

            plot_result(result, tmp)

        return finish

    return start


def _figures(data, out, lx, ly, title):
    from icepd.figures.run import plot_arrays

    return [str(p) for p in plot_arrays(data, out, lx, ly, title=title)]


def _warm_up(case):
    from icepd.driver.warm_up import needs_warm_up, warm_up

    return warm_up(case) if needs_warm_up(case) else "kernels already cached"


#: what the background process can do: job name -> function of the job's arguments
JOBS = {"figures": _figures, "warm_up": _warm_up}


def _prepare() -> None:
    """Imports the jobs need, done before the first job arrives (the reason for the process)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401
    import scipy.spatial  # noqa: F401  (grain boundaries of the damage figure)

    import icepd.figures.contact  # noqa: F401  (indenter runs)
    import icepd.figures.run  # noqa: F401
    import icepd.figures.strength  # noqa: F401  (quasi-static runs)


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
