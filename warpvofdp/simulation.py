"""The time loop: the stages a scene needs, stepped on one device.

A step reads top to bottom::

    for stage: velocity_maxima(acc)        (the CFL limit of the step)
    choose dt (device)
    for stage: begin_step()
    for stage: step()                      [prescribed flow] [VOF] [surface tension] [particles]
                                           [coupling] [drift] [flow]
    record the core row (step, time, dt, CFL), then each stage's columns

The stages come from the ordered table :data:`warpvofdp.stages.table.STAGE_KINDS`
(only those the scene wants are built; :mod:`warpvofdp.stages.stage` is the
protocol).  The loop calls only the stages' hooks: it never reads a stage's arrays.
The step touches no host memory, so on CUDA it is captured once in a graph and
replayed; the host reads the diagnostics buffer every ``sync_interval`` steps, and the
blow-up guard (:mod:`warpvofdp.guard`) looks at it, without emptying it, every
``numerics.guard_interval`` steps.  A run can be checkpointed and continued
(:meth:`Simulation.checkpoint_state`, :meth:`Simulation.restore_state`).
"""
from __future__ import annotations

import contextlib
import logging
import math
import threading
import time as wallclock
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import warp as wp

from warpvofdp.grid import Grid
from warpvofdp.guard import Guard
from warpvofdp.kernels.diagnostics import NUM_ACC, core_diagnostic_names, record_core_kernel, timestep_kernel
from warpvofdp.scene.core import Scene
from warpvofdp.stages.stage import SimulationDiverged, Stage, StageContext
from warpvofdp.stages.table import StageKind, build_stages, kinds_for

__all__ = ["Simulation", "RunStatus", "SimulationDiverged", "StopRequested", "resolve_device", "stop_requested"]


class StopRequested(KeyboardInterrupt):
    """A stop asked from outside (SIGTERM: a batch system's time limit, ``kill``), raised by the
    loop after a sync, so the run ends as on Ctrl-C: state, summary and recordings written."""


#: set by a signal handler (the command line's, on SIGTERM); the loop stops at its next sync.
#: Process-wide on purpose: a signal is.
stop_requested = threading.Event()

logger = logging.getLogger(__name__)

DT_GROWTH = 1.05  # largest ratio of consecutive adaptive steps


@contextlib.contextmanager
def _no_part(name: str):
    yield


@dataclass
class RunStatus:
    """What the host knows after a sync."""

    time: float = 0.0
    step: int = 0
    dt: float = 0.0
    window_change_rate: float = math.inf
    steady: bool = False
    wall_time_s: float = 0.0
    startup_s: float = 0.0
    last_row: dict = field(default_factory=dict)
    tables: dict = field(default_factory=dict)  # the stages' per-sync tables of the last sync


def resolve_device(name: str) -> str:
    """``auto`` -> the first CUDA device if there is one, else ``cpu``."""
    if name == "auto":
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    if not (name == "cpu" or name == "cuda" or (name.startswith("cuda:") and name[5:].isdigit())):
        raise ValueError(f"unknown device {name!r} (auto, cpu, cuda or cuda:N)")
    if name.startswith("cuda") and not wp.is_cuda_available():
        raise ValueError(f"device {name!r} requested but no CUDA device is available")
    return name


class Simulation:
    """Stages, device clock and core diagnostics of one run of ``scene``.

    ``stages``: the stage kinds to build instead of the scene's own
    (:func:`warpvofdp.stages.table.kinds_for`), in step order: tests put their own
    stages in a run this way."""

    def __init__(self, scene: Scene, device: str = "cpu", use_graph: bool = True,
                 stages: Sequence[StageKind] | None = None):
        self.scene = scene
        self.device = device
        self.use_graph = use_graph
        self.real = wp.float32 if scene.numerics.precision == "float32" else wp.float64
        self.grid = Grid(cells=scene.domain.cells, lengths=scene.domain.lengths, origin=scene.domain.origin)
        with wp.ScopedDevice(device):
            self.dt = wp.zeros(1, dtype=self.real)
            self.dt_prev = wp.zeros(1, dtype=wp.float64)
            self.time = wp.zeros(1, dtype=wp.float64)
            self.step_count = wp.zeros(1, dtype=wp.int32)
            self.acc = wp.zeros(NUM_ACC, dtype=wp.float64)
            self.row = wp.zeros(1, dtype=wp.int32)
            self.context = StageContext(scene=scene, grid=self.grid, device=device, real=self.real, dt=self.dt,
                                        dt64=self.dt_prev, time=self.time, step_count=self.step_count)
            self.stages: list[Stage] = build_stages(self.context, kinds_for(scene) if stages is None else list(stages))
            self._by_name = {s.name: s for s in self.stages}
            self._has_velocity = any(s.owns_velocity for s in self.stages)
            self.diagnostic_names = self._diagnostic_columns()
            self.rows = wp.zeros((scene.output.sync_interval, len(self.diagnostic_names)), dtype=wp.float64)
        self._choose_dt = timestep_kernel(self.real)
        self._record = record_core_kernel(self._has_velocity)
        t = scene.time
        self._fixed_dt = float(t.dt) if t.dt is not None else 0.0
        self._dt_viscous = t.viscous_safety * scene.viscous_dt_limit() if t.viscous == "explicit" else math.inf
        # constant limits of the stages (capillary, ...) join dt_max
        self._dt_max = min([t.dt_max] + [float(s.dt_limit()) for s in self.stages])
        # first step: the CFL limit of the boundary velocities, or a fallback for a quiescent start
        moving = any(any(v != 0.0 for v in scene.boundaries.by_side(s).velocity) for s in range(6))
        fallback = math.inf if moving else min(self._dt_max, 0.01 * t.end_time, scene.viscous_dt_limit())
        self._dt_first = t.dt_initial if t.dt_initial is not None else fallback
        self._inv_dx64 = wp.types.vector(3, wp.float64)(*[1.0 / d for d in self.grid.spacing])
        self._graph = None
        self.status = RunStatus()
        field_dt = scene.output.field_interval
        self._next_output = field_dt if field_dt else math.inf   # simulated time of the next snapshot
        self._resumed = False
        # the blow-up guard (warpvofdp.guard): rows and stage arrays checked every guard_interval steps
        self._guard = None
        if scene.numerics.guard_interval > 0:
            self._guard = Guard(self.stages, self.grid, device, self.diagnostic_names, scene.numerics)
        self._guard_seen = 0

    def stage(self, name: str) -> Stage:
        """The stage called ``name`` (KeyError naming the stages this run has)."""
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"this run has no stage {name!r} (its stages: {', '.join(self._by_name)})") from None

    def has_stage(self, name: str) -> bool:
        return name in self._by_name

    @property
    def has_velocity(self) -> bool:
        """True when a stage owns face velocities (a flow solve or a prescribed flow)."""
        return self._has_velocity

    def _diagnostic_columns(self) -> tuple[str, ...]:
        """Core columns (:func:`core_diagnostic_names`), then each stage's own, in step order."""
        names = list(core_diagnostic_names(self._has_velocity))
        self._stage_columns = []
        for stage in self.stages:
            extra = tuple(stage.diagnostic_names)
            if extra:
                clash = set(extra) & set(names)
                if clash:
                    raise ValueError(f"stage {stage.name}: diagnostic names {sorted(clash)} already taken")
                self._stage_columns.append((stage, len(names)))
                names.extend(extra)
        return tuple(names)

    # ---- one step, device only --------------------------------------------------------------
    def launch_step(self, part: Callable[[str], contextlib.AbstractContextManager] | None = None) -> None:
        """Launch the kernels of one step (what :meth:`capture` records; :meth:`advance` replays).

        ``part(name)``, for a profiler (``python -m warpvofdp bench``): a context manager entered
        around each stage's ``step`` (named by the stage) and around the loop's own work
        (``"loop"``: dt choice, reductions, the diagnostics row)."""
        part = part or _no_part
        with part("loop"):
            self.acc.zero_()
            for stage in self.stages:
                stage.velocity_maxima(self.acc)
            t = self.scene.time
            wp.launch(self._choose_dt, dim=1,
                      inputs=[self.acc, self._inv_dx64, self._fixed_dt, t.cfl, self._dt_viscous, self._dt_max,
                              self._dt_first, DT_GROWTH, t.end_time, self.time, self.dt, self.dt_prev],
                      device=self.device)
            for stage in self.stages:
                stage.begin_step()
        for stage in self.stages:
            with part(stage.name):
                stage.step()
        with part("loop"):
            wp.launch(self._record, dim=1,
                      inputs=[self.acc, self._inv_dx64, self.dt_prev, self.time, self.step_count, self.row,
                              self.rows], device=self.device)
            for stage, column in self._stage_columns:
                stage.record(self.rows, self.row, column)

    def capture(self) -> None:
        """Capture one step in a graph, replayed every step (eager launches if capture fails).

        On CUDA a CUDA graph (the PCG loops become conditional while nodes); on the
        CPU Warp's API capture, which replays the recorded launches without the
        Python launch overhead (~40 % of a step at 10 x 10 x 25 cells; results
        are bit-identical to eager launches).  :meth:`run` calls it; a benchmark that
        times steps calls it once, then :meth:`advance`."""
        if not self.use_graph:
            return
        try:
            with wp.ScopedCapture(device=self.device, force_module_load=True) as capture:
                self.launch_step()
            self._graph = capture.graph
            logger.info("step captured in a graph on %s", self.device)
        except Exception as exc:  # noqa: BLE001 - any capture failure: run eagerly, say why
            logger.warning("graph capture failed (%s); launching kernels eagerly", exc)
            self._graph = None

    def advance(self, steps: int) -> None:
        """Run ``steps`` steps without touching the host."""
        with wp.ScopedDevice(self.device):
            for _ in range(steps):
                if self._graph is not None:
                    wp.capture_launch(self._graph)
                else:
                    self.launch_step()

    def read_diagnostics(self) -> np.ndarray:
        """Rows written since the last read, shape (n, len(diagnostic_names)); resets the buffer (a host sync)."""
        n = int(self.row.numpy()[0])
        rows = self.rows.numpy()[:n].copy()
        self.row.zero_()
        self._guard_seen = 0
        return rows

    def advance_guarded(self, steps: int) -> None:
        """:meth:`advance` in pieces of ``numerics.guard_interval`` steps, the guard's checks after
        each (a host read of the new rows and one integer per guarded array); raises
        :class:`SimulationDiverged` naming what went wrong.  The same steps as :meth:`advance`."""
        every = self.scene.numerics.guard_interval
        if self._guard is None:
            self.advance(steps)
            return
        done = 0
        while done < steps:
            k = min(every, steps - done)
            self.advance(k)
            done += k
            n = int(self.row.numpy()[0])
            rows = self.rows.numpy()[self._guard_seen:n].copy()
            self._guard_seen = n
            self._guard.check_rows(rows)
            if rows.size:
                self._guard.check_arrays(int(rows[-1, 0]), float(rows[-1, 1]))

    def stage_tables(self, time: float, step: int) -> dict[str, dict[str, np.ndarray]]:
        """The stages' per-sync tables (``on_sync``), merged by table name (may host-sync)."""
        tables: dict[str, dict[str, np.ndarray]] = {}
        for stage in self.stages:
            for name, columns in (stage.on_sync(time, step) or {}).items():
                if name in tables:
                    raise ValueError(f"table {name!r} written by two stages")
                tables[name] = columns
        return tables

    def window_change_rate(self, time: float) -> float | None:
        """The largest of the stages' change rates since the last call [1/s] (None: no stage has one)."""
        rates = [r for r in (stage.window_change_rate(time) for stage in self.stages) if r is not None]
        return max(rates) if rates else None

    # ---- the loop ---------------------------------------------------------------------------
    def run(self, on_sync: Callable[[RunStatus, np.ndarray], None] | None = None,
            on_output: Callable[[RunStatus], None] | None = None,
            on_checkpoint: Callable[[RunStatus], None] | None = None,
            checkpoint_every: float | None = None, checkpoint_wall: float | None = None) -> RunStatus:
        """Step to ``end_time`` (or steady state); ``on_sync`` gets every batch of diagnostics
        rows, ``on_output`` is called at field-output times (and at the end).

        ``on_checkpoint`` is called after a sync (its rows and outputs written) at the first
        sync at or after every ``checkpoint_every`` simulated seconds, every ``checkpoint_wall``
        wall seconds, and at the end: the moment :meth:`checkpoint_state` is complete.  A run
        restored with :meth:`restore_state` continues where the checkpoint was taken (no
        initial output; wall time keeps counting from the checkpoint's)."""
        scene = self.scene
        end = scene.time.end_time
        interval = scene.output.sync_interval
        field_dt = scene.output.field_interval
        status = self.status
        start = wallclock.perf_counter() - status.wall_time_s
        if on_output and not self._resumed:
            on_output(status)
        next_checkpoint = status.time + checkpoint_every if checkpoint_every else math.inf
        last_checkpoint_wall = wallclock.perf_counter()
        self.capture()
        while True:
            # a full batch only where it cannot pass the end or the next field output (dt may
            # grow DT_GROWTH per step): near them the host steps singly, so a snapshot is
            # taken at the first step at or after its time
            growth = 1.0 if self._fixed_dt > 0.0 else DT_GROWTH  # a fixed dt cannot grow
            horizon = status.time + status.dt * interval * growth ** interval
            target = min(end, self._next_output)
            batch = interval if (status.step > 0 and horizon < target * (1 - 1e-12)) else 1
            self.advance_guarded(batch)
            rows = self.read_diagnostics()
            if rows.size and not np.all(np.isfinite(rows)):
                bad = self.diagnostic_names[int(np.where(~np.isfinite(rows).all(axis=0))[0][0])]
                raise SimulationDiverged(f"non-finite {bad} at step {int(rows[-1, 0])}: the run diverged "
                                         f"(check the time step limits and the boundary conditions)")
            if status.step == 0:
                # the first step carries kernel compilation / module loads and graph capture
                status.startup_s = wallclock.perf_counter() - start
            last = dict(zip(self.diagnostic_names, rows[-1]))
            status.time, status.step, status.dt = last["time"], int(last["step"]), last["dt"]
            status.last_row = last
            status.tables = self.stage_tables(status.time, status.step)
            status.wall_time_s = wallclock.perf_counter() - start
            tol = scene.time.steady_tol
            if tol is not None:
                rate = self.window_change_rate(status.time)
                if rate is not None:
                    status.window_change_rate = rate
                    status.steady = status.step > 1 and rate < tol
            if on_sync:
                on_sync(status, rows)
            done = status.time >= end * (1 - 1e-12) or status.steady or status.dt <= 0.0
            if on_output and (status.time >= self._next_output * (1 - 1e-12) or done):
                on_output(status)
                while self._next_output <= status.time * (1 + 1e-12):
                    self._next_output += field_dt if field_dt else math.inf
            if on_checkpoint:
                now = wallclock.perf_counter()
                if (done or status.time >= next_checkpoint * (1 - 1e-12)
                        or (checkpoint_wall and now - last_checkpoint_wall >= checkpoint_wall)):
                    status.wall_time_s = now - start
                    on_checkpoint(status)
                    last_checkpoint_wall = wallclock.perf_counter()
                    while next_checkpoint <= status.time * (1 + 1e-12):
                        next_checkpoint += checkpoint_every
            if done:
                break
            if stop_requested.is_set():
                raise StopRequested(f"stop requested at t = {status.time:.6g} s, step {status.step}")
        wp.synchronize_device(self.device)
        status.wall_time_s = wallclock.perf_counter() - start
        if status.steady:
            logger.info("steady state at t = %.4g s (change rate %.3g 1/s over the last sync window < %.3g)",
                        status.time, status.window_change_rate, scene.time.steady_tol)
        return status

    # ---- checkpoint and restart -------------------------------------------------------------
    _CLOCK = ("dt", "dt_prev", "time", "step_count")

    def checkpoint_state(self) -> dict:
        """Everything a restart needs, as host data (a device sync): the clock, the loop's next
        output time and status, and every stage's :meth:`~warpvofdp.stages.stage.Stage.checkpoint_arrays`
        and host state.  Taken between syncs (the diagnostics buffer is empty then)."""
        wp.synchronize_device(self.device)
        st = self.status
        return {
            "clock": {name: getattr(self, name).numpy().copy() for name in self._CLOCK},
            "loop": {"next_output": self._next_output, "time": st.time, "step": st.step, "dt": st.dt,
                     "steady": st.steady, "window_change_rate": st.window_change_rate,
                     "wall_time_s": st.wall_time_s, "startup_s": st.startup_s, "last_row": st.last_row},
            "stages": {s.name: {"arrays": {k: a.numpy().copy() for k, a in s.checkpoint_arrays().items()},
                                "host": s.checkpoint_host()} for s in self.stages},
        }

    def restore_state(self, state: dict) -> None:
        """Put a :meth:`checkpoint_state` back (same scene grid, stages and particle count): the
        next :meth:`run` continues from it and reaches the uninterrupted run's state bit for bit
        on the same device (the CPU's kernels are deterministic; GPU atomics may reorder sums)."""
        names = [s.name for s in self.stages]
        if sorted(state["stages"]) != sorted(names):
            raise ValueError(f"the checkpoint holds the stages {sorted(state['stages'])}, this run {sorted(names)}")
        for name in self._CLOCK:
            getattr(self, name).assign(np.asarray(state["clock"][name]))
        for stage in self.stages:
            saved = state["stages"][stage.name]
            stage.restore(saved["arrays"], saved["host"])
        loop, st = state["loop"], self.status
        self._next_output = float(loop["next_output"])
        st.time, st.step, st.dt = float(loop["time"]), int(loop["step"]), float(loop["dt"])
        st.steady, st.window_change_rate = bool(loop["steady"]), float(loop["window_change_rate"])
        st.wall_time_s, st.startup_s = float(loop["wall_time_s"]), float(loop["startup_s"])
        st.last_row = dict(loop["last_row"])
        self._resumed = True

    def fields(self) -> dict[str, np.ndarray]:
        """All stages' cell-centred output fields (host copies)."""
        out = {}
        for stage in self.stages:
            out.update(stage.fields())
        return out
