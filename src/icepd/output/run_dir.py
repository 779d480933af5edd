"""Run directories: writing HDF5, VTU, summary JSON and the resolved case, and reading them back.

A run directory is assembled under a hidden ``.NAME.partial-PID`` sibling and
renamed into place only when everything is written, so an interrupted or
failed run never leaves a directory that looks complete.  No matplotlib here:
figures come from the caller (:func:`write_run`'s ``figures``).  h5py and
meshio are imported when a file is written or read, not with this module (the
figure process imports the readers).
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from icepd import __version__

if TYPE_CHECKING:
    from icepd.output.result import Result


def quad_cells(exists: np.ndarray) -> np.ndarray:
    """(Q, 4) node indices (into the flattened existing nodes) of grid quads
    whose four corners exist, counter-clockwise."""
    index = np.full(exists.shape, -1, dtype=np.int64)
    index[exists] = np.arange(np.count_nonzero(exists))
    a, b = index[:-1, :-1], index[:-1, 1:]
    c, d = index[1:, 1:], index[1:, :-1]
    quads = np.stack([a, b, c, d], axis=-1).reshape(-1, 4)
    return quads[(quads >= 0).all(axis=1)]


def write_vtu(path: Path, result: Result) -> None:
    """Point data on the node grid as quads, for ParaView."""
    points = np.column_stack([result.x, np.zeros(len(result.x))])
    pad = lambda a: np.column_stack([a, np.zeros(len(a))])  # noqa: E731
    point_data = {
        "u": pad(result.u),
        "v": pad(result.v),
        "damage": result.damage,
        "region": result.region.astype(np.int32),
    }
    if result.grain is not None:
        point_data["grain"] = result.grain.astype(np.int32)
    import meshio

    mesh = meshio.Mesh(points, [("quad", quad_cells(result.model.lattice.exists))], point_data=point_data)
    mesh.write(path, file_format="vtu")


def write_h5(path: Path, result: Result) -> None:
    model = result.model
    import h5py

    with h5py.File(path, "w") as f:
        f.attrs["icepd_version"] = __version__
        f.attrs["kind"] = result.kind
        f.attrs["case"] = result.case.to_toml()
        f.attrs["units"] = "SI: m, s, kg, Pa, J"
        for name in ("x", "u", "v", "damage", "region", "grid_index"):
            f.create_dataset(name, data=getattr(result, name), compression="gzip", compression_opts=4)
        if result.grain is not None:
            f.create_dataset("grain", data=result.grain)
            f.create_dataset("grain_seeds", data=model.polycrystal.seeds)
            f.create_dataset("grain_theta", data=model.polycrystal.theta)
            f.create_dataset("grain_theta_snapped", data=model.grain_theta_snapped)
            for key, value in model.crystal_summary().items():  # which Q the bonds represent
                f.attrs[key] = value
        hist = f.create_group("history")
        for key, values in result.history.items():
            hist.create_dataset(key, data=np.asarray(values))
        if result.snapshots:
            snaps = f.create_group("snapshots")
            mask = model.lattice.exists
            for snap in result.snapshots:
                g = snaps.create_group(f"step_{snap['step']:08d}")
                g.attrs["time"] = snap["time"]
                g.create_dataset(
                    "u", data=np.stack([snap["u"][0][mask], snap["u"][1][mask]], axis=1), compression="gzip"
                )
                g.create_dataset("damage", data=snap["damage"][mask], compression="gzip")
        f.attrs["summary"] = json.dumps(result.summary)


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=2, default=_json_default) + "\n")


def atomic_directory(out: Path, build) -> Path:
    """Run ``build(tmp_dir)`` and move the finished directory to ``out``.

    An existing ``out`` is replaced only after the new one is complete.  On
    failure the partial directory is removed and the exception re-raised.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.partial-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    try:
        build(tmp)
        if out.exists():
            old = out.parent / f".{out.name}.old-{os.getpid()}"
            os.replace(out, old)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def write_run(out: Path, result: Result, figures: Callable[[Result, Path], Callable[[], None]] | None = None) -> Path:
    """Write ``result.h5``, ``fields.vtu``, ``summary.json``, ``case.toml`` and, with ``figures``, the figures.

    ``figures(result, tmp)`` starts drawing the figures into the unfinished
    directory ``tmp`` and returns a function that waits until they are drawn:
    it is called after the other files are written, so figures can be drawn
    in another process meanwhile (:func:`icepd.driver.background.figure_writer`).
    This stage draws nothing itself and imports no plotting library.
    """

    def build(tmp: Path):
        finish = figures(result, tmp) if figures is not None else None
        (tmp / "case.toml").write_text(result.case.to_toml())
        write_h5(tmp / "result.h5", result)
        if result.case.output.vtu:
            write_vtu(tmp / "fields.vtu", result)
        if finish is not None:
            finish()
        write_json(tmp / "summary.json", result.summary)

    out = atomic_directory(Path(out), build)
    result.out = out
    return out


def read_summary(run_dir: Path) -> dict:
    return json.loads((Path(run_dir) / "summary.json").read_text())


def load_run(run_dir: Path) -> dict:
    """Arrays of a run directory's ``result.h5`` as a dict (plus ``summary``)."""
    import h5py

    with h5py.File(Path(run_dir) / "result.h5", "r") as f:
        data = {k: f[k][()] for k in f if isinstance(f[k], h5py.Dataset)}
        data["history"] = {k: f["history"][k][()] for k in f["history"]}
        data["summary"] = json.loads(f.attrs["summary"])
        data["case_toml"] = f.attrs["case"]
        if "path_force" in data["history"]:
            from icepd.output.run_dir import read_snapshots

            data["snapshots"] = read_snapshots(f)
    return data


def load_snapshots(run_dir: Path) -> list[dict]:
    """Snapshots of a run directory: ``time`` (s), ``u`` (N, 2), ``damage`` (N,) each, in step order."""
    import h5py

    with h5py.File(Path(run_dir) / "result.h5", "r") as f:
        if "snapshots" not in f:
            return []
        return [
            {"time": float(g.attrs["time"]), "u": g["u"][()], "damage": g["damage"][()]}
            for _, g in sorted(f["snapshots"].items())
        ]


def read_snapshots(h5file) -> list[dict]:
    """The ``snapshots`` group of an open ``result.h5`` (empty list without one)."""
    if "snapshots" not in h5file:
        return []
    out = []
    for name in sorted(h5file["snapshots"]):
        g = h5file["snapshots"][name]
        out.append({"step": int(name.rsplit("_", 1)[1]), "time": float(g.attrs["time"]), "damage": g["damage"][()]})
    return out


OUTPUT_MARKERS = ("summary.json", "result.h5", "case.toml", "validation.json")  # files icepd writes


def default_out(name: str, suffix: str = "") -> Path:
    """``runs/NAME``: the run directory when no ``--out`` is given; NAME must be a plain name."""
    from icepd.case import CaseError

    if not name or name in (".", "..") or any(c in name for c in "/\\\0"):
        raise CaseError(
            f"name: {name!r} cannot name the run directory runs/NAME (no /, \\ or ..); "
            "choose another name or give --out"
        )
    return Path("runs") / f"{name}{suffix}"


def check_out_dir(out: Path, overwrite: bool, flag: str = "--out") -> None:
    """:class:`CaseError` unless a run can write the directory ``out``: an existing,
    non-empty ``out`` needs ``overwrite`` (it is then replaced only once the new
    one is complete); a file in the way or an unwritable parent is refused."""
    import os

    from icepd.case import CaseError

    out = Path(out)
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise CaseError(f"{flag} {out}: exists and is not a directory; choose another {flag}")
        if any(out.iterdir()):
            ours = any((out / name).is_file() for name in OUTPUT_MARKERS)
            if not ours:  # never replace a directory icepd did not write, even with --overwrite
                raise CaseError(
                    f"{flag} {out}: exists and is not an icepd output directory (no "
                    f"{', '.join(OUTPUT_MARKERS)}); choose another {flag}"
                )
            if not overwrite:
                raise CaseError(
                    f"{flag} {out}: exists (an earlier run's results); give --overwrite to "
                    f"replace it, or choose another {flag}"
                )
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise CaseError(f"{flag} {out}: {parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CaseError(f"{flag} {out}: cannot write in {parent} (permission denied)")
