"""Rerun (.rrd) recording of a run: diagnostics, field slices, point clouds.

Entities::

    diagnostics/<name>   rr.Scalars, one time series per diagnostic
    slices/<name>        rr.DepthImage, a colour-mapped 2-D scalar field
    <entity>             rr.Points3D, particle clouds and interface point sets

Every log call is stamped on two timelines: ``sim_time`` (simulated time,
a duration in seconds) and ``step`` (the time-step counter, a sequence).
Open the file with ``rerun <file>.rrd``.

``rerun`` is imported in :class:`RerunLogger`'s ``__init__``, so importing
this module (or running without .rrd output) never imports it.
"""
from __future__ import annotations

import logging
import pathlib
import uuid
from typing import Any

import numpy as np

logger = logging.getLogger(__name__)


class RerunLogger:
    """Rerun recording saved to a .rrd file; rerun is imported lazily in __init__ so that runs without .rrd output never import it.

    The recording is a private ``rr.RecordingStream`` (no global recording, no
    viewer spawned) whose sink is the file ``path``; the parent folder is
    created if missing.  Usable as a context manager.
    """

    def __init__(self, path: pathlib.Path | None, application_id: str = "warpvofdp", connect_url: str | None = None,
                 recording_id: str | None = None):
        """``path``: the .rrd file (None: no file); ``connect_url``: also (or only) stream to a
        live viewer or gRPC server at that URL (``rerun+http://HOST:9876/proxy``; start the
        viewer first with ``rerun``); ``recording_id``: continue that recording (a restarted
        run's second file, which the viewer merges with the first: ``rerun out/CASE/*.rrd``)."""
        import rerun as rr

        if path is None and connect_url is None:
            raise ValueError("RerunLogger needs a file path, a viewer URL or both")
        self._rr = rr
        self.path = pathlib.Path(path) if path is not None else None
        self.recording_id = recording_id or str(uuid.uuid4())
        self._rec = rr.RecordingStream(application_id, recording_id=self.recording_id)
        sinks = []
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(self.path)))
        if connect_url is not None:
            sinks.append(rr.GrpcSink(connect_url))
        self._rec.set_sinks(*sinks)
        self._closed = False
        self._viewer_lost = False
        logger.info("recording to %s", ", ".join(str(x) for x in (self.path, connect_url) if x is not None))

    @staticmethod
    def viewer_reachable(url: str, timeout_s: float = 5.0) -> bool:
        """True when a Rerun viewer or gRPC server answers at ``url`` within ``timeout_s``."""
        import rerun as rr

        probe = rr.RecordingStream("warpvofdp_probe")
        probe.connect_grpc(url)
        try:
            probe.flush(timeout_sec=timeout_s)
            return True
        except RuntimeError:
            return False
        finally:
            probe.disconnect()

    def flush(self) -> None:
        """Push what is buffered to the file / viewer (called at every sync, so that the .rrd
        can be opened while the run goes on).  A viewer that went away mid-run costs a warning,
        never the run."""
        try:
            self._rec.flush(timeout_sec=2.0)
        except RuntimeError as exc:
            if not self._viewer_lost:
                logger.warning("live Rerun viewer unreachable (%s); the .rrd file is still written", exc)
                self._viewer_lost = True

    def _set_time(self, sim_time: float, step: int) -> None:
        self._rec.set_time("sim_time", duration=float(sim_time))
        self._rec.set_time("step", sequence=int(step))

    def log_scalars(self, sim_time: float, step: int, values: dict[str, float]) -> None:
        """Log each ``values[name]`` as ``diagnostics/<name>`` at ``sim_time`` [s], ``step``."""
        self._set_time(sim_time, step)
        for name, value in values.items():
            self._rec.log(f"diagnostics/{name}", self._rr.Scalars(float(value)))

    def log_slice(self, sim_time: float, step: int, name: str, image: np.ndarray,
                  value_range: tuple[float, float] | None = None) -> None:
        """Log a 2-D scalar field as ``slices/<name>``, colour-mapped (viridis).

        ``image`` has shape (na, nb) and is indexed like a grid slice, e.g.
        ``speed[:, :, k]`` indexed [i, j]: the first index runs to the right,
        the second upwards.  ``value_range`` (lo, hi), in the field's units, fixes
        the colour scale (pass it to keep colours comparable across steps); None
        lets the viewer pick it from the data.  Logged as an ``rr.DepthImage``,
        the archetype Rerun 0.41 shows colour-mapped with a value range; the
        viewer labels hovered values as depths in metres, read them as the
        field's units.
        """
        image = np.asarray(image)
        if image.ndim != 2:
            raise ValueError(f"slice {name!r} has shape {image.shape}, expected 2-D")
        pixels = np.ascontiguousarray(image.T[::-1], dtype=np.float32)  # rows = b, top row = max b
        self._set_time(sim_time, step)
        self._rec.log(f"slices/{name}", self._rr.DepthImage(
            pixels, meter=1.0, colormap="viridis",
            depth_range=None if value_range is None else tuple(map(float, value_range))))

    def log_points(self, sim_time: float, step: int, entity: str, positions: np.ndarray,
                   radii: np.ndarray | float | None = None, colors: Any = None) -> None:
        """Log ``positions`` [m], shape (n, 3), as ``rr.Points3D`` under ``entity``.

        ``radii`` [m] is one value or shape (n,); ``colors`` is anything
        ``rr.Points3D`` accepts (one RGB(A) colour, or shape (n, 3|4), uint8 or
        float in [0, 1]).
        """
        positions = np.asarray(positions, dtype=np.float32)
        if positions.ndim != 2 or positions.shape[1] != 3:
            raise ValueError(f"points {entity!r} have shape {positions.shape}, expected (n, 3)")
        self._set_time(sim_time, step)
        self._rec.log(entity, self._rr.Points3D(positions, radii=radii, colors=colors))

    def send_layout(self, point_entities: list[str], key_series: list[tuple[str, str]],
                    diagnostic_names: list[str], with_slice: bool) -> None:
        """The viewer's default layout (a blueprint stored in the recording): tab "overview" with
        the point clouds in 3-D (``point_entities``, e.g. ``interface``, ``particles``) beside the
        ``key_series`` (``(entity origin, title)`` time-series views) and the field slice (``with_slice``); tab
        "diagnostics" with one time-series view per diagnostic column.  Entities the layout does
        not name stay in the recording and can be added in the viewer."""
        rrb = self._rr.blueprint
        column = [rrb.TimeSeriesView(origin=origin, name=title) for origin, title in key_series]
        if with_slice:
            column.append(rrb.Spatial2DView(origin="/slices", name="field slice"))
        if point_entities:
            main = rrb.Spatial3DView(origin="/", contents=[f"+ /{e}/**" for e in point_entities],
                                     name=" and ".join(point_entities))
            overview = rrb.Horizontal(main, rrb.Vertical(*column), column_shares=[3, 2], name="overview") \
                if column else rrb.Vertical(main, name="overview")
        else:
            overview = rrb.Vertical(*column, name="overview")
        diagnostics = rrb.Grid(*[rrb.TimeSeriesView(origin=f"/diagnostics/{n}", name=n) for n in diagnostic_names],
                               name="diagnostics")
        self._rec.send_blueprint(rrb.Blueprint(rrb.Tabs(overview, diagnostics), collapse_panels=True))

    def close(self) -> None:
        """Flush the recording to the file and disconnect; calling it again does nothing."""
        if not self._closed:
            self.flush()
            self._rec.disconnect()
            self._closed = True
            logger.info("closed %s", self.path)

    def __enter__(self) -> RerunLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
