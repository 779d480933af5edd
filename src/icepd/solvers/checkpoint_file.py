"""The checkpoint file: one HDF5 file with a solve's arrays, scalars, history, snapshots and participants.

Every value is an HDF5 member; a dict is a group, an array a dataset (with a
Fletcher-32 checksum), a list of numbers a 1-D dataset, any other list a
group of members ``0, 1, ...``, a number / string / None a 0-d dataset; the
attribute ``t`` says which, so :func:`load` gives back the same Python types
(a list of Python floats comes back as Python floats, an array with its
dtype).  A SHA-256 digest of every member's name, type and bytes and of the
meta (the attribute ``digest``) is checked on :func:`load`, so a damaged file
(flipped bytes anywhere in the stored values, also in the 0-d datasets that
HDF5's checksum cannot cover) is refused rather than resumed: every failure
to read one back (damaged, truncated, not a checkpoint, another format
version) is a :class:`CheckpointError` naming the file.  Each write goes to a temporary name in the same folder, is fsynced
and then renamed over the previous file (``os.replace``), so a run killed
while writing keeps the previous checkpoint whole.  Where the file lives and
when it is written: :mod:`icepd.solvers.checkpoint`.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FORMAT = "icepd-checkpoint"
#: 2: the digest attribute (version 1 had none)
FORMAT_VERSION = 2


class CheckpointError(ValueError):
    """A checkpoint file that cannot be read back: damaged, truncated, not a checkpoint, or of another
    format version; the message names the file and what is wrong with it."""


@dataclass
class Checkpoint:
    """A loaded checkpoint (see the module docstring for the parts)."""

    arrays: dict
    scalars: dict
    history: dict
    meta: dict
    parts: dict = field(default_factory=dict)
    snapshots: list = field(default_factory=list)

    @property
    def step(self) -> int:
        return int(self.meta["step"])


def save(
    path: str | Path,
    arrays: dict,
    scalars: dict,
    history: dict,
    meta: dict,
    *,
    parts: dict | None = None,
    snapshots: list | None = None,
) -> Path:
    """Write a checkpoint to ``path`` atomically (temporary name, fsync, rename).

    ``meta`` must hold ``step`` (int); its other values are numbers or strings.
    """
    import h5py

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if "step" not in meta:
        raise ValueError("checkpoint meta needs 'step'")
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            from icepd import __version__

            f.attrs["icepd_version"] = __version__
            f.attrs["meta"] = json.dumps(meta)
            tree = {
                "arrays": dict(arrays),
                "scalars": dict(scalars),
                "history": dict(history),
                "parts": dict(parts or {}),
                "snapshots": list(snapshots or []),
            }
            for name, value in tree.items():
                _write(f, name, value)
            f.attrs["digest"] = _digest(f)
        _fsync(tmp)
        os.replace(tmp, path)
        _fsync(path.parent)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def read_meta(path: str | Path) -> dict:
    """The ``meta`` of a checkpoint without reading its arrays (its digest is checked by :func:`load`);
    raises :class:`CheckpointError` when the file cannot be read as a checkpoint."""
    with _open(path) as f:
        try:
            return json.loads(f.attrs["meta"])
        except (KeyError, OSError, ValueError) as exc:
            raise CheckpointError(f"{path}: damaged checkpoint (its meta cannot be read: {exc})") from None


def verified_meta(path: str | Path) -> dict:
    """The ``meta`` of a checkpoint whose digest matches its contents (reads every member once, keeps
    none); raises :class:`CheckpointError` otherwise."""
    with _open(path) as f:
        try:
            same = _digest(f) == f.attrs["digest"]
            meta = json.loads(f.attrs["meta"])
        except (KeyError, OSError, ValueError, TypeError) as exc:
            raise CheckpointError(f"{path}: damaged checkpoint ({type(exc).__name__}: {exc})") from None
    if not same:
        raise CheckpointError(f"{path}: damaged checkpoint (its contents do not match their digest)")
    return meta


def load(path: str | Path) -> Checkpoint:
    """Read a checkpoint written by :func:`save`, its digest checked; raises :class:`CheckpointError`
    for a damaged, truncated or foreign file or another format version."""
    with _open(path) as f:
        try:
            stored = f.attrs["digest"]
            if _digest(f) != stored:
                raise CheckpointError(f"{path}: damaged checkpoint (its contents do not match their digest)")
            parts = {name: _read(f[name]) for name in ("arrays", "scalars", "history", "parts", "snapshots")}
            return Checkpoint(meta=json.loads(f.attrs["meta"]), **parts)
        except CheckpointError:
            raise
        except (KeyError, OSError, ValueError, TypeError) as exc:  # h5py: a checksum or structure failure
            raise CheckpointError(f"{path}: damaged checkpoint ({type(exc).__name__}: {exc})") from None


class _open:
    """``with _open(path) as f``: the checkpoint file open for reading, its format and version checked."""

    def __init__(self, path):
        self.path = path

    def __enter__(self):
        import h5py

        try:
            self.file = h5py.File(self.path, "r")
        except OSError as exc:  # truncated, not HDF5, unreadable
            raise CheckpointError(f"{self.path}: not a readable checkpoint (damaged or truncated: {exc})") from None
        try:
            _check_format(self.file, self.path)
        except BaseException:
            self.file.close()
            raise
        return self.file

    def __exit__(self, *exc):
        self.file.close()
        return False


def _check_format(f, path) -> None:
    if f.attrs.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not an icepd checkpoint")
    version = f.attrs.get("format_version")
    if version is None or int(version) != FORMAT_VERSION:
        written = f.attrs.get("icepd_version", "an unknown version")
        raise CheckpointError(
            f"{path}: checkpoint format {version} (written by icepd {written}); this icepd reads format "
            f"{FORMAT_VERSION}"
        )


def _digest(f) -> str:
    """SHA-256 of the meta and of every member of the open file ``f``: its path, its attributes
    (sorted) and, for a dataset, its dtype, shape and bytes."""
    h = hashlib.sha256()
    h.update(str(f.attrs["meta"]).encode())

    def visit(name, node):
        h.update(f"\0{name}\0".encode())
        for key in sorted(node.attrs):
            h.update(f"{key}={node.attrs[key]!r};".encode())
        if hasattr(node, "dtype"):
            data = node[()]
            h.update(f"{node.dtype.str}{node.shape}".encode())
            h.update(data if isinstance(data, bytes) else np.ascontiguousarray(data).tobytes())

    f.visititems(visit)
    return h.hexdigest()


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


_NUMBER = (bool, int, float, np.bool_, np.integer, np.floating)


def _write(group, name: str, value) -> None:
    """Store ``value`` as member ``name`` of ``group`` (types in the module docstring)."""
    if "/" in name or name in (".", ""):
        raise ValueError(f"checkpoint: {name!r} cannot be a member name")
    if isinstance(value, dict):
        g = group.create_group(name)
        g.attrs["t"] = "dict"
        g.attrs["keys"] = json.dumps(list(value))  # HDF5 lists members by name; keep the insertion order
        for key, item in value.items():
            if not isinstance(key, str):
                raise ValueError(f"checkpoint: dict keys must be strings, got {key!r}")
            _write(g, key, item)
    elif isinstance(value, np.ndarray):
        if value.dtype == object:
            raise ValueError(f"checkpoint: {name}: object arrays cannot be stored")
        kw = {"fletcher32": True} if value.ndim and value.size else {}
        d = group.create_dataset(name, data=value, **kw)
        d.attrs["t"] = "array"
    elif isinstance(value, (list, tuple)) and all(isinstance(v, _NUMBER) for v in value):
        d = group.create_dataset(name, data=np.asarray(value) if value else np.zeros(0))
        d.attrs["t"] = "numbers"
        # Python numbers come back as Python numbers; NumPy scalars as NumPy scalars of the dtype
        d.attrs["python"] = all(type(v) in (bool, int, float) for v in value)
    elif isinstance(value, (list, tuple)):
        g = group.create_group(name)
        g.attrs["t"] = "list"
        g.attrs["n"] = len(value)
        for i, item in enumerate(value):
            _write(g, str(i), item)
    elif value is None:
        group.create_dataset(name, data=0).attrs["t"] = "none"
    elif isinstance(value, str):
        group.create_dataset(name, data=value).attrs["t"] = "str"
    elif type(value) in (bool, int, float):
        group.create_dataset(name, data=value).attrs["t"] = type(value).__name__
    elif isinstance(value, np.generic):
        group.create_dataset(name, data=value).attrs["t"] = "numpy"
    else:
        raise ValueError(f"checkpoint: {name}: cannot store a {type(value).__name__}")


def _read(node):
    t = node.attrs["t"]
    if t == "dict":
        return {key: _read(node[key]) for key in json.loads(node.attrs["keys"])}
    if t == "list":
        return [_read(node[str(i)]) for i in range(int(node.attrs["n"]))]
    if t == "array":
        return node[()]
    if t == "numbers":
        arr = node[()]
        return arr.tolist() if bool(node.attrs["python"]) else list(arr)
    if t == "none":
        return None
    if t == "str":
        return node.asstr()[()]
    if t in ("bool", "int", "float"):
        return {"bool": bool, "int": int, "float": float}[t](node[()])
    if t == "numpy":
        return node[()]
    raise ValueError(f"checkpoint: unknown member type {t!r}")
