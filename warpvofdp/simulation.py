"""The time loop: stages assembled from the scene, stepped on one device.

A step, in the paper's order, is::

    choose dt (device) -> [prescribed flow] -> [interface (VOF)] -> [particles] -> [coupling] -> [drift] -> [flow]
                       -> reductions -> diagnostics row (core columns, then each stage's)

Only the stages a scene needs are built (:mod:`warpvofdp.stages.stage` describes
the protocol): no gas, no VOF stage; no particles, no particle stage; a
prescribed flow or no fluid, no flow stage.  Stages before the flow write
``flow.rho``, ``flow.mu`` and add to ``flow.face_force``, then call
``flow.properties_changed()``.  The step touches no host memory, so on
CUDA it is captured once in a graph and replayed; the host reads the
diagnostics buffer every ``sync_interval`` steps, and only then.
"""
from __future__ import annotations

import logging
import math
import time as wallclock
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import warp as wp

from warpvofdp.stages.flow import FlowStage
from warpvofdp.grid import Grid
from warpvofdp.kernels.diagnostics import (ACC_CHANGE2, ACC_MAXU0, ACC_SPEED2, DIAGNOSTIC_NAMES, NUM_ACC,
                                  core_diagnostic_names, fraction_divergence_kernel, record_basic_kernel,
                                  record_kernel, reduction_kernels, timestep_kernel, window_change_kernel)
from warpvofdp.scene.core import Scene

logger = logging.getLogger(__name__)

DT_GROWTH = 1.05  # largest ratio of consecutive adaptive steps


class SimulationDiverged(RuntimeError):
    """A non-finite value appeared in the diagnostics."""


@dataclass
class RunStatus:
    """What the host knows after a sync."""

    time: float = 0.0
    step: int = 0
    dt: float = 0.0
    change_rate: float = math.inf
    window_change_rate: float = math.inf
    pressure_iterations: int = 0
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
    """Stages, device clock and diagnostics of one run of ``scene``."""

    def __init__(self, scene: Scene, device: str = "cpu", use_graph: bool = True):
        self.scene = scene
        self.device = device
        self.use_graph = use_graph
        self.real = wp.float32 if scene.numerics.precision == "float32" else wp.float64
        self.grid = Grid(cells=scene.domain.cells, lengths=scene.domain.lengths, origin=scene.domain.origin)
        dev = device
        with wp.ScopedDevice(dev):
            self.dt = wp.zeros(1, dtype=self.real)
            self.dt_prev = wp.zeros(1, dtype=wp.float64)
            self.time = wp.zeros(1, dtype=wp.float64)
            self.step_count = wp.zeros(1, dtype=wp.int32)
            self.acc = wp.zeros(NUM_ACC, dtype=wp.float64)
            self.row = wp.zeros(1, dtype=wp.int32)
            self._no_iterations = wp.zeros(1, dtype=wp.int32)
            self.flow = FlowStage(scene, self.grid, self.real, dev, self.dt) if scene.has_flow_solve else None
            self.velocity = self.flow  # the owner of the face velocities u, v, w (or None: no fluid)
            self.stages = self._build_stages()
            self.diagnostic_names = self._diagnostic_columns()
            self.rows = wp.zeros((scene.output.sync_interval, len(self.diagnostic_names)), dtype=wp.float64)
        self._sumsq, self._maxdiv = reduction_kernels(self.real)
        self._choose_dt = timestep_kernel(self.real)
        self._record = record_kernel(self.real) if self.flow is not None else \
            record_basic_kernel(self.real, self.velocity is not None)
        t = scene.time
        self._fixed_dt = float(t.dt) if t.dt is not None else 0.0
        self._dt_viscous = t.viscous_safety * scene.viscous_dt_limit() if t.viscous == "explicit" else math.inf
        # constant limits of the stages (capillary, ...) join dt_max
        self._dt_max = min([t.dt_max] + [float(s.dt_limit()) for s in self.stages if hasattr(s, "dt_limit")])
        # first step: the CFL limit of the boundary velocities, or a fallback for a quiescent start
        moving = any(any(v != 0.0 for v in scene.boundaries.by_side(s).velocity) for s in range(6))
        fallback = math.inf if moving else min(self._dt_max, 0.01 * t.end_time, scene.viscous_dt_limit())
        self._dt_first = t.dt_initial if t.dt_initial is not None else fallback
        self._inv_dx64 = wp.types.vector(3, wp.float64)(*[1.0 / d for d in self.grid.spacing])
        self._inv_dx_r = wp.types.vector(3, self.real)(*[1.0 / d for d in self.grid.spacing])
        self._graph = None
        self.status = RunStatus()
        # velocity maxima for the CFL limit run over all real faces of each component
        self._real_faces = []
        for c in range(3):
            ext = list(self.grid.cells)
            ext[c] += 1
            self._real_faces.append(tuple(ext))
        self._ones = wp.vec3i(1, 1, 1)
        # steady-state test over a window of steps (allocated only when the scene asks for it):
        # the per-step change of a float32 field has a round-off floor ~1e-7/dt, which at the
        # explicit viscous dt of the paper's duct (5e-5 s) is already 2e-3 1/s
        self._u_ref = None
        if t.steady_tol is not None and self.flow is not None:
            with wp.ScopedDevice(dev):
                self._u_ref = [wp.clone(u) for u in self.flow.u]
                self._window_sums = wp.zeros(2, dtype=wp.float64)
            self._window_kernel = window_change_kernel(self.real)
            self._window_t0 = 0.0

    def _build_stages(self) -> list:
        """The stages this scene needs, in step order (the flow stage last).

        Each optional stage is imported only when the scene has its physics and is
        constructed as ``Stage(self)`` after the flow stage exists, so that it can
        ask for what it needs (``flow.request_face_force()``)."""
        scene, stages = self.scene, []
        if scene.prescribed_flow is not None:
            from warpvofdp.stages.prescribed import PrescribedFlowStage
            self.velocity = PrescribedFlowStage(self)
            stages.append(self.velocity)
        if scene.gas is not None:
            from warpvofdp.stages.vof import VOFStage
            vof = VOFStage(self)
            stages.append(vof)
            if scene.surface_tension > 0.0 and self.flow is not None:
                # smoothing, curvature and the surface force, on the F just advected
                from warpvofdp.stages.surface_tension import SurfaceTension
                stages.append(SurfaceTension(scene, self.grid, self.real, self.device, vof.F, self.flow))
        if scene.particles is not None:
            from warpvofdp.stages.particles import ParticleStage
            particles = ParticleStage(self)
            stages.append(particles)
            if self.flow is not None:
                # the fluid forces replace the particles' gravity kick; the coupling stage maps
                # eps_f and the reaction force after their move (warpvofdp.stages.coupling)
                from warpvofdp.stages.coupling import CouplingStage
                stages.append(CouplingStage(self, particles, scene.particles.forces, scene.particles.coupling))
            if scene.particles.drift_zone is not None:
                # eq 22's drift volume, counted on the device each step (warpvofdp.stages.drift)
                from warpvofdp.stages.drift import DriftStage
                stages.append(DriftStage(self, particles))
        if self.flow is not None:
            stages.append(self.flow)
        names = [s.name for s in stages]
        if len(set(names)) != len(names):
            raise ValueError(f"stage names must be unique, got {names}")
        return stages

    def _diagnostic_columns(self) -> tuple[str, ...]:
        """Core columns (:data:`DIAGNOSTIC_NAMES` with a flow stage), then each stage's own."""
        names = list(DIAGNOSTIC_NAMES if self.flow is not None else core_diagnostic_names(self.velocity is not None))
        self._stage_columns = []
        for stage in self.stages:
            extra = tuple(getattr(stage, "diagnostic_names", ()))
            if extra:
                clash = set(extra) & set(names)
                if clash:
                    raise ValueError(f"stage {stage.name}: diagnostic names {sorted(clash)} already taken")
                self._stage_columns.append((stage, len(names)))
                names.extend(extra)
        return tuple(names)

    # ---- one step, device only --------------------------------------------------------------
    def _reduce_box(self, a, offset, box, sum_slot, max_slot) -> None:
        wp.launch(self._sumsq, dim=(box[0], box[1]),
                  inputs=[a, offset, box[2], self.acc, sum_slot, max_slot], device=self.device)

    def _step(self) -> None:
        flow, grid, vel = self.flow, self.grid, self.velocity
        self.acc.zero_()
        if vel is not None:
            for c in range(3):
                self._reduce_box(vel.u[c], self._ones, self._real_faces[c], -1, ACC_MAXU0 + c)
        t = self.scene.time
        wp.launch(self._choose_dt, dim=1,
                  inputs=[self.acc, self._inv_dx64, self._fixed_dt, t.cfl, self._dt_viscous, self._dt_max,
                          self._dt_first, DT_GROWTH, t.end_time, self.time, self.dt, self.dt_prev],
                  device=self.device)
        if flow is not None and flow.face_force is not None:
            for f in flow.face_force:
                f.zero_()
        for stage in self.stages:
            stage.step()
        if flow is not None:
            for c in range(3):
                offset, box = flow.boxes[c]
                self._reduce_box(flow.u_star[c], offset, box, ACC_CHANGE2, -1)  # u_star now holds u^{n+1}-u^n
                self._reduce_box(flow.u[c], offset, box, ACC_SPEED2, -1)
        elif vel is not None:
            for c in range(3):
                offset, box = vel.boxes[c]
                self._reduce_box(vel.u[c], offset, box, ACC_SPEED2, -1)
        if flow is not None and flow.eps is not None:
            # with a liquid fraction the continuity residual is div(eps u) + d eps/dt (eq 1)
            wp.launch(fraction_divergence_kernel(self.real), dim=grid.cells[:2],
                      inputs=[flow.u[0], flow.u[1], flow.u[2], flow.eps, flow.eps_old, self.dt, self._inv_dx_r,
                              grid.cells[2], self.acc], device=self.device)
        elif vel is not None:
            wp.launch(self._maxdiv, dim=grid.cells[:2],
                      inputs=[vel.u[0], vel.u[1], vel.u[2], self._inv_dx_r, grid.cells[2], self.acc],
                      device=self.device)
        if flow is not None:
            vit = [cg.iteration for cg in flow.viscous_cg] or [self._no_iterations] * 3
            wp.launch(self._record, dim=1,
                      inputs=[self.acc, self._inv_dx64, self.dt_prev, self.time, self.step_count,
                              flow.pressure_cg.iteration, flow.pressure_cg.scalars, vit[0], vit[1], vit[2],
                              float(grid.num_cells), self.row, self.rows], device=self.device)
        else:
            wp.launch(self._record, dim=1,
                      inputs=[self.acc, self._inv_dx64, self.dt_prev, self.time, self.step_count,
                              float(grid.num_cells), self.row, self.rows], device=self.device)
        for stage, column in self._stage_columns:
            stage.record(self.rows, self.row, column)

    def _capture(self) -> None:
        """Capture one step in a graph, replayed every step (eager launches if capture fails).

        On CUDA a CUDA graph (the PCG loops become conditional while nodes); on the
        CPU Warp's API capture, which replays the recorded launches without the
        Python launch overhead (~40 % of a step at 10 x 10 x 25 cells; results
        are bit-identical to eager launches)."""
        if not self.use_graph:
            return
        try:
            with wp.ScopedCapture(device=self.device, force_module_load=True) as capture:
                self._step()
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
                    self._step()

    def read_diagnostics(self) -> np.ndarray:
        """Rows written since the last read, shape (n, len(DIAGNOSTIC_NAMES)); resets the buffer (a host sync)."""
        n = int(self.row.numpy()[0])
        rows = self.rows.numpy()[:n].copy()
        self.row.zero_()
        return rows

    def stage_tables(self, time: float, step: int) -> dict[str, dict[str, np.ndarray]]:
        """The stages' per-sync tables (``on_sync``), merged by table name (may host-sync)."""
        tables: dict[str, dict[str, np.ndarray]] = {}
        for stage in self.stages:
            if hasattr(stage, "on_sync"):
                for name, columns in (stage.on_sync(time, step) or {}).items():
                    if name in tables:
                        raise ValueError(f"table {name!r} written by two stages")
                    tables[name] = columns
        return tables

    def window_change_rate(self, time: float) -> float:
        """||u - u_ref|| / (||u|| (t - t_ref)) [1/s] since the last call; then u_ref = u (a host sync)."""
        self._window_sums.zero_()
        for c in range(3):
            offset, box = self.flow.boxes[c]
            wp.launch(self._window_kernel, dim=(box[0], box[1]),
                      inputs=[self.flow.u[c], self._u_ref[c], offset, box[2], self._window_sums],
                      device=self.device)
        d2, s2 = self._window_sums.numpy()
        span = time - self._window_t0
        self._window_t0 = time
        return math.sqrt(d2 / s2) / span if s2 > 0 and span > 0 else math.inf

    # ---- the loop ---------------------------------------------------------------------------
    def run(self, on_sync: Callable[[RunStatus, np.ndarray], None] | None = None,
            on_output: Callable[[RunStatus], None] | None = None) -> RunStatus:
        """Step to ``end_time`` (or steady state); ``on_sync`` gets every batch of diagnostics
        rows, ``on_output`` is called at field-output times (and at the end)."""
        scene = self.scene
        end = scene.time.end_time
        interval = scene.output.sync_interval
        field_dt = scene.output.field_interval
        next_output = field_dt if field_dt else math.inf
        status = self.status
        start = wallclock.perf_counter()
        if on_output:
            on_output(status)
        self._capture()
        while True:
            # a full batch only where it cannot pass the end or the next field output (dt may
            # grow DT_GROWTH per step): near them the host steps singly, so a snapshot is
            # taken at the first step at or after its time
            growth = 1.0 if self._fixed_dt > 0.0 else DT_GROWTH  # a fixed dt cannot grow
            horizon = status.time + status.dt * interval * growth ** interval
            target = min(end, next_output)
            batch = interval if (status.step > 0 and horizon < target * (1 - 1e-12)) else 1
            self.advance(batch)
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
            status.change_rate = last.get("change_rate", math.inf)
            status.pressure_iterations = int(last.get("pressure_iterations", 0))
            status.last_row = last
            status.tables = self.stage_tables(status.time, status.step)
            status.wall_time_s = wallclock.perf_counter() - start
            tol = scene.time.steady_tol
            if tol is not None and self._u_ref is not None:
                status.window_change_rate = self.window_change_rate(status.time)
                status.steady = status.step > 1 and status.window_change_rate < tol
            if on_sync:
                on_sync(status, rows)
            done = status.time >= end * (1 - 1e-12) or status.steady or status.dt <= 0.0
            if on_output and (status.time >= next_output * (1 - 1e-12) or done):
                on_output(status)
                while next_output <= status.time * (1 + 1e-12):
                    next_output += field_dt if field_dt else math.inf
            if done:
                break
        wp.synchronize_device(self.device)
        status.wall_time_s = wallclock.perf_counter() - start
        if status.steady:
            logger.info("steady state at t = %.4g s (change rate %.3g 1/s over the last sync window < %.3g)",
                        status.time, status.window_change_rate, scene.time.steady_tol)
        return status

    def fields(self) -> dict[str, np.ndarray]:
        """All stages' cell-centred output fields (host copies)."""
        out = {}
        for stage in self.stages:
            if hasattr(stage, "fields"):
                out.update(stage.fields())
        return out
