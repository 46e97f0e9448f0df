"""HDF5 output of a run, its XDMF sidecar, and the run's ``summary.json``.

One run writes ``<out_dir>/<case>.h5`` and ``<out_dir>/<case>.xdmf``.
ParaView and VisIt open the ``.xdmf`` (reader "XDMF Reader", Xdmf 3); any
HDF5 tool opens the ``.h5``.  Layout (``format_version`` 1)::

    /                       attrs: case, format_version, created (ISO 8601, UTC),
                            plus every key of the run's ``attrs``; values that
                            are dict/list/tuple are stored as JSON strings
                            (e.g. the scene under "scene")
    /grid                   attrs: cells (nx, ny, nz), lengths [m], spacing [m],
                            origin [m]
    /grid/x_centres  (nx,)  cell-centre coordinates [m], attr units="m"
    /grid/y_centres  (ny,)    "
    /grid/z_centres  (nz,)    "
    /grid/x_faces    (nx+1,) face coordinates [m], attr units="m"
    /grid/y_faces    (ny+1,)   "
    /grid/z_faces    (nz+1,)   "
    /diagnostics/<name> (n,) float64 time series, one per diagnostic (no units),
                            grown by every append_diagnostics call
    /fields/times    (m,)   time of each snapshot [s]
    /fields/NNNNNN          snapshot NNNNNN (6-digit counter from 000000),
                            attrs: time [s], step
    /fields/NNNNNN/<name> (nz, ny, nx)  one cell-centred field, stored
                            TRANSPOSED (x fastest, the XDMF/VTK order): the
                            value of cell (i, j, k) is at [k, j, i]; attr
                            units where known (velocity_* "m/s", pressure "Pa",
                            density "kg/m^3", viscosity "Pa s")

The file is flushed after every diagnostics append and every snapshot, so a
run that is killed leaves a file h5py opens, holding everything flushed.

Point sets (particles), written by :meth:`RunWriter.write_points`::

    /<set>/times     (m,)   time of each point snapshot [s]
    /<set>/NNNNNN           attrs: time [s], step, plus the caller's
    /<set>/NNNNNN/positions (n, 3) [m], then the caller's per-point arrays,
                            (n,) or (n, 3), e.g. velocities, diameters

The sidecar is an Xdmf 3 temporal collection of 3DCoRectMesh grids (points
``nz+1 ny+1 nx+1``, ORIGIN_DXDYDZ geometry in z y x order); each field is a
Cell-centred scalar Attribute pointing into ``<case>.h5`` by relative name.
Each point set is one more temporal collection, of Polyvertex grids (XYZ
geometry from ``positions``; (n,) arrays are Scalar, (n, 3) Vector Node
attributes), so ParaView shows the particles beside the fields.  It is
rewritten atomically (temporary file + rename) after every snapshot.
"""
from __future__ import annotations

import datetime
import json
import math
import logging
import os
import pathlib
import tempfile
import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

if TYPE_CHECKING:
    from warpvofdp.grid import Grid

logger = logging.getLogger(__name__)

FORMAT_VERSION = 1
_RESERVED_ATTRS = ("case", "format_version", "created")
_FIELD_UNITS = {
    "velocity_x": "m/s",
    "velocity_y": "m/s",
    "velocity_z": "m/s",
    "pressure": "Pa",
    "density": "kg/m^3",
    "viscosity": "Pa s",
    "liquid_fraction": "-",
}
_CHUNK = 1024  # rows per chunk of the growing 1-D datasets


def _json_default(obj: Any) -> Any:
    """Make numpy scalars/arrays and paths JSON-serialisable."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, pathlib.PurePath):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def _attr_value(value: Any) -> Any:
    """An HDF5-storable attribute value: containers and None become JSON strings."""
    if value is None or isinstance(value, (dict, list, tuple)):
        return json.dumps(value, default=_json_default)
    if isinstance(value, pathlib.PurePath):
        return str(value)
    return value


def atomic_write_text(path: pathlib.Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file in the same folder + rename:
    a crash mid-write never leaves a truncated file behind."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        os.chmod(tmp, 0o644)  # mkstemp makes it private; the results are for everyone who may read the folder
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def _growing(group: h5py.Group, name: str) -> h5py.Dataset:
    return group.create_dataset(name, shape=(0,), maxshape=(None,), chunks=(_CHUNK,), dtype="f8")


def _append(dset: h5py.Dataset, values: np.ndarray) -> None:
    n = dset.shape[0]
    dset.resize((n + len(values),))
    dset[n:] = values


class RunWriter:
    """HDF5 output of one run: <out_dir>/<case>.h5 plus <out_dir>/<case>.xdmf sidecar.

    ``out_dir`` is created if missing; an existing ``<case>.h5`` is overwritten.
    ``attrs`` become root attributes (see the module docstring); ``diagnostic_names``
    fixes the columns of :meth:`append_diagnostics`.  Usable as a context manager.
    """

    def __init__(self, out_dir: pathlib.Path, case: str, grid: Grid,
                 attrs: dict, diagnostic_names: list[str]):
        if not case or case in (".", "..") or pathlib.Path(case).name != case:
            raise ValueError(f"case name {case!r} is not a plain file name")
        if len(set(diagnostic_names)) != len(diagnostic_names):
            raise ValueError(f"duplicate diagnostic names in {diagnostic_names}")
        reserved = set(attrs) & set(_RESERVED_ATTRS)
        if reserved:
            raise ValueError(f"attrs may not set the reserved keys {sorted(reserved)}")

        self.out_dir = pathlib.Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.case = case
        self.grid = grid
        self.path = self.out_dir / f"{case}.h5"
        self.xdmf_path = self.out_dir / f"{case}.xdmf"
        self.diagnostic_names = list(diagnostic_names)
        self._snapshots: list[tuple[str, float, dict[str, np.dtype]]] = []
        #: the step of the last field snapshot written (None before the first)
        self.last_snapshot_step: int | None = None
        # point sets: name -> [(label, time, count, {array: (dtype, components)})]
        self._point_sets: dict[str, list[tuple[str, float, int, dict[str, tuple[np.dtype, int]]]]] = {}

        self._file = h5py.File(self.path, "w")
        try:
            self._write_header(attrs)
        except BaseException:
            self._file.close()
            raise
        logger.info("writing %s", self.path)

    def _write_header(self, attrs: dict) -> None:
        """Root attributes, /grid, and the empty growing datasets."""
        f, grid = self._file, self.grid
        f.attrs["case"] = self.case
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        for key, value in attrs.items():
            f.attrs[key] = _attr_value(value)

        g = f.create_group("grid")
        g.attrs["cells"] = np.asarray(grid.cells, dtype=np.int64)
        g.attrs["lengths"] = np.asarray(grid.lengths, dtype=np.float64)
        g.attrs["spacing"] = np.asarray(grid.spacing, dtype=np.float64)
        g.attrs["origin"] = np.asarray(grid.origin, dtype=np.float64)
        for axis, x in enumerate("xyz"):
            for kind, coords in (("centres", grid.centres(axis)), ("faces", grid.faces(axis))):
                g.create_dataset(f"{x}_{kind}", data=coords).attrs["units"] = "m"

        diag = f.create_group("diagnostics")
        self._diag = [_growing(diag, name) for name in self.diagnostic_names]
        self._times = _growing(f.create_group("fields"), "times")
        self._times.attrs["units"] = "s"
        f.flush()

    # -- writing -----------------------------------------------------------
    def _check_open(self) -> None:
        if self._file is None:
            raise RuntimeError(f"RunWriter for {self.path} is closed")

    def append_diagnostics(self, rows: np.ndarray) -> None:
        """Append ``rows``, shape (n, len(diagnostic_names)) (or one row, shape (m,)),
        to the ``/diagnostics`` time series, then flush the file."""
        self._check_open()
        rows = np.atleast_2d(np.asarray(rows, dtype=np.float64))
        if rows.ndim != 2 or rows.shape[1] != len(self._diag):
            raise ValueError(f"diagnostic rows have shape {rows.shape}, "
                             f"expected (n, {len(self._diag)})")
        for column, dset in enumerate(self._diag):
            _append(dset, rows[:, column])
        self._file.flush()

    def append_table(self, group: str, columns: dict[str, np.ndarray], units: dict[str, str] | None = None) -> None:
        """Append rows to the growing table ``/<group>``: one 1-D dataset per column.

        ``columns`` maps a column name to values of one common length n (n may be 0:
        nothing is appended, but the table and its columns exist).  The first call fixes
        the columns; later calls must give the same names.  Used for records whose count
        varies from sync to sync (one row per bubble per sync, say).  Flushes the file.
        """
        self._check_open()
        if not group or "/" in group or group in ("grid", "diagnostics", "fields"):
            raise ValueError(f"table name {group!r} is reserved or not a plain name")
        arrays = {name: np.atleast_1d(np.asarray(v, dtype=np.float64)) for name, v in columns.items()}
        lengths = {a.shape for a in arrays.values()}
        if len(lengths) > 1 or any(a.ndim != 1 for a in arrays.values()):
            raise ValueError(f"table {group!r}: columns must be 1-D of one length (got {sorted(lengths)})")
        g = self._file.require_group(group)
        if len(g.keys()) and set(g.keys()) != set(arrays):
            raise ValueError(f"table {group!r}: columns {sorted(arrays)} differ from {sorted(g.keys())}")
        for name, values in arrays.items():
            dset = g[name] if name in g else _growing(g, name)
            if units and name in units:
                dset.attrs["units"] = units[name]
            _append(dset, values)
        self._file.flush()

    def write_group(self, path: str, arrays: dict[str, np.ndarray], attrs: dict | None = None) -> None:
        """Write a group of datasets at ``path`` (e.g. ``particles/000003``), with attributes;
        flushes the file.  For snapshots of data that is not a cell field (particles)."""
        self._check_open()
        group = self._file.create_group(path)
        for key, value in (attrs or {}).items():
            group.attrs[key] = _attr_value(value)
        for name, value in arrays.items():
            group.create_dataset(name, data=np.asarray(value))
        self._file.flush()

    def write_points(self, name: str, time: float, step: int, positions: np.ndarray,
                     arrays: dict[str, np.ndarray] | None = None, attrs: dict | None = None) -> None:
        """Write a snapshot of the point set ``name`` (e.g. ``particles``) at ``time`` [s], ``step``.

        ``positions`` (n, 3) [m]; ``arrays``: per-point data, each (n,) or (n, 3).  Stored as
        the group ``/<name>/NNNNNN`` (:meth:`write_group`, attributes time, step and
        ``attrs``), its time appended to ``/<name>/times``; the XDMF sidecar gets a Polyvertex
        grid for it.  Flushes the file.
        """
        self._check_open()
        if not name or "/" in name or name in ("grid", "diagnostics", "fields"):
            raise ValueError(f"point set name {name!r} is reserved or not a plain name")
        x = np.asarray(positions, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != 3:
            raise ValueError(f"point set {name!r}: positions have shape {x.shape}, expected (n, 3)")
        n = x.shape[0]
        data = {"positions": x}
        for key, value in (arrays or {}).items():
            a = np.asarray(value)
            if key == "positions" or key == "times" or "/" in key or not key:
                raise ValueError(f"point set {name!r}: array name {key!r} is reserved or not a plain name")
            if a.shape not in ((n,), (n, 3)):
                raise ValueError(f"point set {name!r}: {key!r} has shape {a.shape}, expected ({n},) or ({n}, 3)")
            if a.dtype == np.bool_:
                a = a.astype(np.uint8)
            if a.dtype.kind not in "fiu":
                raise TypeError(f"point set {name!r}: {key!r} has unsupported dtype {a.dtype}")
            data[key] = a
        series = self._point_sets.setdefault(name, [])
        label = f"{len(series):06d}"
        group = self._file.require_group(name)
        if "times" not in group:
            group.create_dataset("times", shape=(0,), maxshape=(None,), chunks=(_CHUNK,),
                                 dtype="f8").attrs["units"] = "s"
        self.write_group(f"{name}/{label}", data, {"time": float(time), "step": int(step), **(attrs or {})})
        _append(group["times"], np.array([float(time)]))
        self._file.flush()
        series.append((label, float(time), n,
                       {k: (a.dtype, 1 if a.ndim == 1 else 3) for k, a in data.items() if k != "positions"}))
        atomic_write_text(self.xdmf_path, self._xdmf())

    def write_fields(self, time: float, step: int, fields: dict[str, np.ndarray]) -> None:
        """Write one snapshot at ``time`` [s] and ``step``.

        Each field is cell-centred without ghosts, numpy shape (nx, ny, nz) indexed
        [i, j, k]; it is stored transposed, shape (nz, ny, nx).  The file is then
        flushed and the XDMF sidecar rewritten.
        """
        self._check_open()
        cells = tuple(self.grid.cells)
        arrays = {}
        for name, value in fields.items():
            if not name or "/" in name:
                raise ValueError(f"field name {name!r} is not a valid dataset name")
            a = np.asarray(value)
            if a.shape != cells:
                raise ValueError(f"field {name!r} has shape {a.shape}, expected {cells}")
            if a.dtype == np.bool_:
                a = a.astype(np.uint8)
            if a.dtype.kind not in "fiu":
                raise TypeError(f"field {name!r} has unsupported dtype {a.dtype}")
            arrays[name] = np.ascontiguousarray(a.transpose(2, 1, 0))

        label = f"{len(self._snapshots):06d}"
        group = self._file["fields"].create_group(label)
        group.attrs["time"] = float(time)
        group.attrs["step"] = int(step)
        for name, a in arrays.items():
            dset = group.create_dataset(name, data=a)
            if name in _FIELD_UNITS:
                dset.attrs["units"] = _FIELD_UNITS[name]
        _append(self._times, np.array([float(time)]))
        self._file.flush()
        self._snapshots.append((label, float(time), {n: a.dtype for n, a in arrays.items()}))
        self.last_snapshot_step = int(step)
        atomic_write_text(self.xdmf_path, self._xdmf())
        logger.debug("snapshot %s at t = %g s (step %d): %s", label, time, step, list(arrays))

    def _xdmf(self) -> str:
        """The XDMF 3 sidecar text for all snapshots written so far."""
        nx, ny, nz = self.grid.cells
        (ox, oy, oz), (dx, dy, dz) = self.grid.origin, self.grid.spacing
        root = ET.Element("Xdmf", Version="3.0")
        domain = ET.SubElement(root, "Domain")
        series = ET.SubElement(domain, "Grid", Name=self.case, GridType="Collection",
                               CollectionType="Temporal")
        for label, time, dtypes in self._snapshots:
            grid = ET.SubElement(series, "Grid", Name=f"snapshot_{label}", GridType="Uniform")
            ET.SubElement(grid, "Time", Value=repr(time))
            ET.SubElement(grid, "Topology", TopologyType="3DCoRectMesh",
                          Dimensions=f"{nz + 1} {ny + 1} {nx + 1}")
            geometry = ET.SubElement(grid, "Geometry", GeometryType="ORIGIN_DXDYDZ")
            for name, values in (("Origin", (oz, oy, ox)), ("Spacing", (dz, dy, dx))):
                item = ET.SubElement(geometry, "DataItem", Name=name, Dimensions="3",
                                     NumberType="Float", Precision="8", Format="XML")
                item.text = " ".join(repr(float(v)) for v in values)
            for name, dtype in dtypes.items():
                attribute = ET.SubElement(grid, "Attribute", Name=name,
                                          AttributeType="Scalar", Center="Cell")
                number_type = {"f": "Float", "i": "Int", "u": "UInt"}[dtype.kind]
                if dtype.kind == "u" and dtype.itemsize == 1:
                    number_type = "UChar"
                item = ET.SubElement(attribute, "DataItem", Dimensions=f"{nz} {ny} {nx}",
                                     NumberType=number_type, Precision=str(dtype.itemsize),
                                     Format="HDF")
                item.text = f"{self.path.name}:/fields/{label}/{name}"
        for set_name, series in self._point_sets.items():
            collection = ET.SubElement(domain, "Grid", Name=set_name, GridType="Collection",
                                       CollectionType="Temporal")
            for label, time, n, arrays in series:
                grid = ET.SubElement(collection, "Grid", Name=f"{set_name}_{label}", GridType="Uniform")
                ET.SubElement(grid, "Time", Value=repr(time))
                ET.SubElement(grid, "Topology", TopologyType="Polyvertex", NumberOfElements=str(n),
                              NodesPerElement="1")
                geometry = ET.SubElement(grid, "Geometry", GeometryType="XYZ")
                item = ET.SubElement(geometry, "DataItem", Dimensions=f"{n} 3", NumberType="Float",
                                     Precision="8", Format="HDF")
                item.text = f"{self.path.name}:/{set_name}/{label}/positions"
                for key, (dtype, components) in arrays.items():
                    attribute = ET.SubElement(grid, "Attribute", Name=key, Center="Node",
                                              AttributeType="Scalar" if components == 1 else "Vector")
                    number_type = {"f": "Float", "i": "Int", "u": "UInt"}[dtype.kind]
                    if dtype.kind == "u" and dtype.itemsize == 1:
                        number_type = "UChar"
                    item = ET.SubElement(attribute, "DataItem",
                                         Dimensions=f"{n}" if components == 1 else f"{n} 3",
                                         NumberType=number_type, Precision=str(dtype.itemsize), Format="HDF")
                    item.text = f"{self.path.name}:/{set_name}/{label}/{key}"
        ET.indent(root)
        return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"

    # -- restart -----------------------------------------------------------
    def state(self) -> dict:
        """The file's extent now: the length of every growing dataset and the number of
        snapshots of each series (what :meth:`resume` truncates back to)."""
        self._check_open()
        lengths = {}

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and obj.maxshape and obj.maxshape[0] is None:
                lengths[name] = int(obj.shape[0])

        self._file.visititems(visit)
        return {"growing": lengths, "snapshots": len(self._snapshots),
                "point_sets": {name: len(series) for name, series in self._point_sets.items()}}

    @classmethod
    def resume(cls, out_dir: pathlib.Path, case: str, grid: Grid, diagnostic_names: list[str],
               state: dict) -> RunWriter:
        """Reopen ``<out_dir>/<case>.h5`` to append after a restart: every growing dataset is
        cut back to its length in ``state`` (:meth:`state` at the checkpoint), and the field and
        point snapshots written after it are removed, so the file continues as if the run had
        never stopped."""
        self = cls.__new__(cls)
        self.out_dir = pathlib.Path(out_dir)
        self.case, self.grid = case, grid
        self.path = self.out_dir / f"{case}.h5"
        self.xdmf_path = self.out_dir / f"{case}.xdmf"
        self.diagnostic_names = list(diagnostic_names)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: the run's HDF5 file is gone; it cannot be continued")
        self._file = h5py.File(self.path, "r+")
        f = self._file
        try:
            missing = [n for n in self.diagnostic_names if n not in f["diagnostics"]]
            if missing:
                raise ValueError(f"{self.path} has no diagnostics {missing}: not this run's file")
            grown = []
            f.visititems(lambda name, obj: grown.append(name) if isinstance(obj, h5py.Dataset)
                         and obj.maxshape and obj.maxshape[0] is None else None)
            for name in grown:   # a series begun after the checkpoint goes back to empty
                f[name].resize((state["growing"].get(name, 0),))
            for name in [n for n in f["fields"] if n != "times"]:
                if int(name) >= state["snapshots"]:
                    del f["fields"][name]
            self._snapshots = []
            self.last_snapshot_step = None
            for name in sorted(n for n in f["fields"] if n != "times"):
                g = f["fields"][name]
                self._snapshots.append((name, float(g.attrs["time"]), {k: d.dtype for k, d in g.items()}))
                self.last_snapshot_step = int(g.attrs["step"])
            self._point_sets = {}
            for set_name, count in state["point_sets"].items():
                group = f[set_name]
                for label in [n for n in group if n != "times"]:
                    if int(label) >= count:
                        del group[label]
                series = self._point_sets.setdefault(set_name, [])
                for label in sorted(n for n in group if n != "times"):
                    g = group[label]
                    n = int(g["positions"].shape[0])
                    series.append((label, float(g.attrs["time"]), n,
                                   {k: (d.dtype, 1 if d.ndim == 1 else 3) for k, d in g.items() if k != "positions"}))
            self._diag = [f["diagnostics"][n] for n in self.diagnostic_names]
            self._times = f["fields"]["times"]
            f.flush()
        except BaseException:
            f.close()
            raise
        atomic_write_text(self.xdmf_path, self._xdmf())
        logger.info("appending to %s from its checkpoint", self.path)
        return self

    # -- closing -----------------------------------------------------------
    def close(self) -> None:
        """Flush and close the HDF5 file; calling it again does nothing."""
        if self._file is not None:
            self._file.close()
            self._file = None
            logger.info("closed %s", self.path)

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: suffix of the sibling key that says why a value of summary.json is null
NONFINITE_SUFFIX = "_nonfinite"


def strict_json_value(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None, for strict JSON (which has no
    NaN or Infinity).  In a dict, ``key: nan`` becomes ``key: null`` and a sibling
    ``key_nonfinite: "nan"`` (or ``"inf"``, ``"-inf"``) says why; in a list the entry is null."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if isinstance(v, np.generic):
                v = v.item()
            if isinstance(v, float) and not math.isfinite(v):
                out[k] = None
                out[f"{k}{NONFINITE_SUFFIX}"] = "nan" if v != v else ("inf" if v > 0 else "-inf")
            else:
                out[k] = strict_json_value(v)
        return out
    if isinstance(value, (list, tuple)):
        return [strict_json_value(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict_json_value(value.tolist())
    return value


def restore_nonfinite(value: Any) -> Any:
    """The inverse of :func:`strict_json_value` for dicts: ``key: null`` with a sibling
    ``key_nonfinite`` becomes the float again (the sibling is dropped)."""
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if k.endswith(NONFINITE_SUFFIX) and k[: -len(NONFINITE_SUFFIX)] in value:
                continue
            reason = value.get(f"{k}{NONFINITE_SUFFIX}")
            out[k] = float(reason) if v is None and reason in ("nan", "inf", "-inf") else restore_nonfinite(v)
        return out
    if isinstance(value, list):
        return [restore_nonfinite(v) for v in value]
    return value


def read_summary(path: pathlib.Path) -> dict:
    """A run's ``summary.json`` with its non-finite values restored as floats (NaN, inf)."""
    return restore_nonfinite(json.loads(pathlib.Path(path).read_text()))


def write_summary(out_dir: pathlib.Path, summary: dict) -> pathlib.Path:
    """Write ``summary`` as ``<out_dir>/summary.json`` (indented; numpy scalars and arrays,
    and paths, converted; strict JSON: see :func:`strict_json_value`) atomically, and return
    the file's path."""
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "summary.json"
    text = json.dumps(strict_json_value(summary), indent=2, default=_json_default, allow_nan=False)
    atomic_write_text(path, text + "\n")
    logger.info("wrote %s", path)
    return path
