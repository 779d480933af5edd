"""Checkpoints: restart files of a running solve, where they live, and the solver protocol.

A checkpoint is one HDF5 file with everything a solver needs to continue a
run bit for bit:

- ``arrays``: the state arrays (for the explicit solver u, v, the bond codes,
  the float32 copy of u, the driven layers' last force);
- ``scalars``: numbers (the step, energy accumulators ...);
- ``history``: the history lists recorded so far (a list of numbers per key);
- ``snapshots``: the snapshots taken so far (a list of dicts of arrays);
- ``parts``: the state of every *participant* of the solve, an object with
  ``checkpoint_state() -> dict`` and ``restore_state(dict)`` (an observer
  that keeps state between calls, a contact model ...), under its name;
- ``meta``: the resolved case (TOML text), the solver, the step.

Any solver can use :func:`save` / :func:`load` directly, or a
:class:`Checkpointer`, which decides when a checkpoint is due (every
``solver.checkpoint_every`` steps, every ``solver.checkpoint_seconds`` of wall
time, or when SIGTERM / SIGINT asked the run to stop), writes it and raises
:class:`Interrupted` after writing when a stop was asked for.

Where: the checkpoint of the run directory ``D`` is ``.D.checkpoint/checkpoint.h5``
beside ``D`` (:func:`checkpoint_path`).  The name is stable (no process id),
so a later process finds it from the run directory the user gave with
``--out``; it is hidden and is not ``D``, so an unfinished run never looks
like a run directory (``D`` itself appears only when the run is complete,
see :func:`icepd.output.run_dir.atomic_directory`), and it is removed once ``D`` is
written.  Each write goes to a temporary name in the same folder, is
fsynced and then renamed over the previous checkpoint (``os.replace``), so
a run killed while writing keeps the previous checkpoint whole.

For a solver author (the explicit solver, ``solvers/explicit.py``, and the
quasi-static one, ``solvers/quasistatic.py``, which checkpoints after load
steps, are the examples): take ``checkpoint`` (a :class:`Checkpointer` or None) as an
argument; at the start, if ``checkpoint.state`` is set, call
:meth:`Checkpointer.restore` with the arrays to fill in place and the
participants (:func:`named_participants`), then take the scalars, history
and snapshots from the returned :class:`Checkpoint` and continue after its
step instead of initialising; after each completed step, where the state is
whole, ``if checkpoint.due(step): checkpoint.write(step, steps, ...)``.
Everything that changes the result must be in the state (including
decisions such as a factorisation schedule), and nothing that depends on
wall time may change the arithmetic.  The runner (:func:`icepd.driver.runner.run`)
makes the :class:`Checkpointer` (:func:`icepd.driver.resume.for_run`, with the
``--resume`` policy) and installs the signal
handlers (:meth:`Checkpointer.signals`).

The file format (HDF5, written atomically) is :mod:`icepd.solvers.checkpoint_file`;
:func:`save`, :func:`load` and :func:`read_meta` are re-exported here.
"""

from __future__ import annotations

import shutil
import signal
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from icepd.solvers.checkpoint_file import Checkpoint, CheckpointError, load, read_meta, save

FILE_NAME = "checkpoint.h5"
#: exit status of ``icepd run`` stopped by SIGTERM / SIGINT after writing a checkpoint
EXIT_INTERRUPTED = 3
#: case keys that may differ between a checkpoint and its resumption (they do not change the result)
_SIGNALS = (signal.SIGTERM, signal.SIGINT)


def checkpoint_dir(run_dir: str | Path) -> Path:
    """The hidden folder beside run directory ``run_dir`` that holds its checkpoint."""
    run_dir = Path(run_dir)
    return run_dir.parent / f".{run_dir.name}.checkpoint"


def checkpoint_path(run_dir: str | Path) -> Path:
    """The checkpoint file of run directory ``run_dir`` (it may not exist)."""
    return checkpoint_dir(run_dir) / FILE_NAME


def has_checkpoint(run_dir: str | Path) -> bool:
    return checkpoint_path(run_dir).is_file()


def discard(run_dir: str | Path) -> None:
    """Remove the checkpoint of ``run_dir`` (after the run directory is complete)."""
    shutil.rmtree(checkpoint_dir(run_dir), ignore_errors=True)


# --------------------------------------------------------------------------- participants


def named_participants(objects) -> dict:
    """Name the stateful objects among ``objects`` (those with ``checkpoint_state``) for a
    checkpoint: ``obj.checkpoint_name`` if set, else the class name, with ``.1``, ``.2`` ...
    for repeats.  Objects without state do not count, so adding a stateless observer does
    not rename the others."""
    named: dict = {}
    for obj in objects:
        if not hasattr(obj, "checkpoint_state"):
            continue
        base = getattr(obj, "checkpoint_name", None) or type(obj).__name__
        name, i = base, 0
        while name in named:
            i += 1
            name = f"{base}.{i}"
        named[name] = obj
    return named


def participant_states(parts: dict) -> dict:
    """``{name: obj.checkpoint_state()}`` for the objects of ``parts`` that keep state."""
    return {name: obj.checkpoint_state() for name, obj in parts.items() if hasattr(obj, "checkpoint_state")}


def restore_participants(parts: dict, states: dict) -> None:
    """Call ``restore_state`` of each stateful object of ``parts`` with its saved state."""
    for name, obj in parts.items():
        if not hasattr(obj, "checkpoint_state"):
            continue
        if name not in states:
            raise ValueError(f"checkpoint: no saved state for {name!r} (the checkpoint was written by another set-up)")
        obj.restore_state(states[name])


# --------------------------------------------------------------------------- stopping and resuming


class Interrupted(Exception):
    """The run stopped on a signal after writing a checkpoint at ``step``."""

    def __init__(self, signal_name: str, step: int, steps: int, path: Path, run_dir: Path | None):
        self.signal_name, self.step, self.steps, self.path, self.run_dir = signal_name, step, steps, path, run_dir
        super().__init__(f"stopped by {signal_name} after step {step} of {steps}; checkpoint written to {path}")

    def resume_command(self) -> str:
        import shlex

        return f"icepd run --resume {shlex.quote(str(self.run_dir))}" if self.run_dir is not None else ""


class Checkpointer:
    """When and where one run writes its checkpoints, and what it resumes from.

    A solver calls :meth:`due` after each completed step and, when it is
    true, :meth:`write` with its state; :meth:`write` raises
    :class:`Interrupted` after writing when a stop was requested (by a signal
    inside :meth:`signals`, or :meth:`request_stop`).  ``state`` is the
    :class:`Checkpoint` to continue from, or None for a fresh run; a solver
    applies it with :meth:`restore`.

    Args:
        path: the checkpoint file
        every: write every ``every`` steps (0: not by steps)
        seconds: write when ``seconds`` of wall time passed since the last one (0: not by time)
        meta: put into every checkpoint's meta (e.g. the case TOML)
        state: the checkpoint to continue from, or None
        run_dir: the run directory, for the resume command in messages
        clock: the wall clock of ``seconds`` (s; ``time.monotonic``, a fake one in tests)
    """

    def __init__(
        self,
        path: str | Path,
        *,
        every: int = 0,
        seconds: float = 0.0,
        meta: dict | None = None,
        state: Checkpoint | None = None,
        run_dir: str | Path | None = None,
        clock=time.monotonic,
    ):
        self.path = Path(path)
        self.clock = clock
        self.every = int(every)
        self.seconds = float(seconds)
        self.meta = dict(meta or {})
        self.state = state
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.stop_signal: str | None = None
        self.written = 0
        self._last = clock()

    def request_stop(self, reason: str = "request") -> None:
        """Stop after the current step, with a checkpoint (what SIGTERM / SIGINT do)."""
        self.stop_signal = reason

    def due(self, step: int) -> bool:
        """True when a checkpoint should be written after ``step``."""
        return (
            self.stop_signal is not None
            or (self.every > 0 and step % self.every == 0)
            or (self.seconds > 0 and self.clock() - self._last >= self.seconds)
        )

    def write(
        self,
        step: int,
        steps: int,
        *,
        arrays: dict,
        scalars: dict,
        history: dict,
        snapshots: list | None = None,
        parts: dict | None = None,
        meta: dict | None = None,
    ) -> None:
        """Save the state after ``step`` of ``steps``; raise :class:`Interrupted` if asked to stop."""
        full_meta = {**self.meta, **(meta or {}), "step": int(step), "steps": int(steps), "written_at": time.time()}
        save(self.path, arrays, scalars, history, full_meta, parts=participant_states(parts or {}), snapshots=snapshots)
        self.written += 1
        self._last = self.clock()
        if self.stop_signal is not None:
            raise Interrupted(self.stop_signal, step, steps, self.path, self.run_dir)

    def restore(self, arrays: dict, parts: dict | None = None) -> Checkpoint:
        """Copy the saved arrays into ``arrays`` (name -> target array, same shape and
        dtype), restore the participants, and return the checkpoint."""
        state = self.state
        if state is None:
            raise ValueError("restore: nothing to resume from")
        for name, target in arrays.items():
            saved = state.arrays.get(name)
            if saved is None or saved.shape != target.shape or saved.dtype != target.dtype:
                got = "missing" if saved is None else f"{saved.dtype}{list(saved.shape)}"
                raise ValueError(
                    f"checkpoint {self.path}: array {name!r} is {got}, "
                    f"this run needs {target.dtype}{list(target.shape)}"
                )
            target[...] = saved
        restore_participants(parts or {}, state.parts)
        return state

    @contextmanager
    def signals(self):
        """Within this block SIGTERM and SIGINT request a stop instead of ending the
        process; a second one ends it as before (KeyboardInterrupt).  Only in the
        main thread (elsewhere, e.g. on a Dask worker, signals are left alone)."""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return

        def handler(signum, frame):
            if self.stop_signal is not None:
                raise KeyboardInterrupt
            self.stop_signal = signal.Signals(signum).name

        previous = {s: signal.signal(s, handler) for s in _SIGNALS}
        try:
            yield self
        finally:
            for s, h in previous.items():
                signal.signal(s, h)


__all__ = [
    "Checkpoint",
    "CheckpointError",
    "Checkpointer",
    "Interrupted",
    "EXIT_INTERRUPTED",
    "checkpoint_path",
    "checkpoint_dir",
    "has_checkpoint",
    "discard",
    "save",
    "load",
    "read_meta",
    "named_participants",
    "participant_states",
    "restore_participants",
]
