"""The checkpoint file of a run: everything a restart needs, written atomically.

``<out>/checkpoint.h5`` holds what :meth:`warpvofdp.simulation.Simulation.checkpoint_state`
returns (the device clock, the loop's state, every stage's device arrays and host state) and
the run's metadata (case file, overrides, the HDF5 file's lengths at that moment).  Layout::

    attrs: format = "warpvofdp-checkpoint", format_version, meta (JSON)
    /clock/<name>                       dt, dt_prev, time, step_count (one element each)
    /loop                 attrs: json   next output time, status at the checkpoint
    /stages/<stage>/arrays/<name>       the stage's checkpoint arrays (host copies, exact dtype)
    /stages/<stage>       attrs: host   the stage's host state (JSON; NumPy arrays tagged)

It is written to a temporary file in the same folder, flushed to disk and renamed over the
previous one, so a run killed while writing leaves the previous checkpoint whole.
"""
from __future__ import annotations

import json
import os
import pathlib
from typing import Any

import h5py
import numpy as np

FORMAT = "warpvofdp-checkpoint"
FORMAT_VERSION = 1
NAME = "checkpoint.h5"


class CheckpointError(ValueError):
    """A checkpoint that cannot be read (missing, not a checkpoint, another format version)."""


def _encode(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return {"__ndarray__": value.tolist(), "dtype": str(value.dtype)}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {str(k): _encode(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_encode(v) for v in value]
    return value


def _decode(value: Any) -> Any:
    if isinstance(value, dict):
        if "__ndarray__" in value:
            return np.asarray(value["__ndarray__"], dtype=value["dtype"])
        return {k: _decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_decode(v) for v in value]
    return value


def to_json(value: Any) -> str:
    """JSON text of plain values, lists, dicts and NumPy arrays (NaN kept: an internal file)."""
    return json.dumps(_encode(value))


def from_json(text: str) -> Any:
    return _decode(json.loads(text))


def checkpoint_path(location: pathlib.Path | str) -> pathlib.Path:
    """``location`` itself if it is a file, else ``<location>/checkpoint.h5``."""
    location = pathlib.Path(location)
    return location if location.suffix == ".h5" else location / NAME


def write_checkpoint(path: pathlib.Path, state: dict, meta: dict) -> pathlib.Path:
    """Write ``state`` (a :meth:`Simulation.checkpoint_state`) and ``meta`` to ``path`` atomically."""
    path = pathlib.Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["meta"] = to_json(meta)
            clock = f.create_group("clock")
            for name, a in state["clock"].items():
                clock.create_dataset(name, data=a)
            f.create_group("loop").attrs["json"] = to_json(state["loop"])
            stages = f.create_group("stages")
            for stage, saved in state["stages"].items():
                g = stages.create_group(stage)
                g.attrs["host"] = to_json(saved["host"])
                arrays = g.create_group("arrays")
                for name, a in saved["arrays"].items():
                    arrays.create_dataset(name, data=a)
            f.flush()
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise
    return path


def read_checkpoint(path: pathlib.Path) -> tuple[dict, dict]:
    """(state, meta) of a checkpoint file (CheckpointError if it is not one)."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise CheckpointError(f"--restart: no checkpoint at {path} (a run writes one with --checkpoint-every)")
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise CheckpointError(f"--restart: {path} is not a warpvofdp checkpoint")
            if int(f.attrs.get("format_version", 0)) != FORMAT_VERSION:
                raise CheckpointError(f"--restart: {path} has checkpoint format {f.attrs.get('format_version')}, "
                                      f"this version reads {FORMAT_VERSION}")
            meta = from_json(f.attrs["meta"])
            state = {"clock": {name: d[()] for name, d in f["clock"].items()},
                     "loop": from_json(f["loop"].attrs["json"]), "stages": {}}
            for stage, g in f["stages"].items():
                arrays = {}
                g["arrays"].visititems(lambda name, obj: arrays.__setitem__(name, obj[()])
                                       if isinstance(obj, h5py.Dataset) else None)
                state["stages"][stage] = {"arrays": arrays, "host": from_json(g.attrs["host"])}
    except OSError as exc:
        raise CheckpointError(f"--restart: cannot read {path} ({exc})") from None
    return state, meta
