"""The stage protocol: one base class with a no-op default for every hook the time loop calls.

A stage is one physics step (flow, VOF, surface tension, particles, coupling, ...).
:class:`warpvofdp.simulation.Simulation` builds the stages a scene needs from the
ordered table :data:`warpvofdp.stages.table.STAGE_KINDS`, each as::

    Kind(context, **needed)

``context`` is the :class:`StageContext` of the run (scene, grid, device, precision
and the device clock); ``needed`` are the stages the kind's table entry names, passed
in by name (``None`` where the scene has no such stage).  A stage reads its
dependencies' public arrays; nothing patches a stage after construction, and the loop
never reads a stage's attributes: it calls only the hooks below.

Hooks, in the order the loop calls them:

``velocity_maxima(acc)``
    Launches the reductions of max |u_c| over the real faces into
    ``acc[ACC_MAXU0 + c]`` (float64 device array), for the CFL limit of the next
    step.  Only the stage that owns the face velocities (flow, prescribed flow).
``begin_step()``
    Launched once per step after the step's dt is chosen, before any stage's ``step``
    (the flow stage zeroes the face forces the other stages add into).
``step()``
    Launches only: no host sync, no allocation (the step is captured once in a CUDA
    graph, or Warp's CPU API capture, and replayed).  Reads ``context.dt`` (the step
    [s], one element, field precision) and ``context.time`` (the time at the start of
    the step [s], float64, one element).
``record(rows, row, column)``
    Launches a kernel writing this step's values of :attr:`diagnostic_names` into
    ``rows[row[0] - 1, column + j]`` (``rows`` float64 2-D, ``row`` int32 one element;
    the core record kernel has already advanced ``row[0]``, time and step).
``on_sync(time, step) -> {table: {column: ndarray}}``
    Host side, at each diagnostics sync (may sync the device): named tables of rows,
    appended to ``/<table>/<column>`` of the HDF5 file.  May raise
    :class:`SimulationDiverged` (the run stops, its state saved).
``on_sync_rerun(time, step, rerun)``
    At each sync when a Rerun recording is open: the stage's time series.
``window_change_rate(time) -> float | None``
    For a steady-state test (``scene.time.steady_tol``): the relative change of the
    stage's state per second since the last call (a host sync), or None.
``on_output(time, step, writer, rerun)``
    At field-output times: snapshots of the stage's own data (``writer.write_points``,
    ``writer.write_group``) and Rerun entities (``rerun`` may be None).
``fields() -> {name: ndarray}``
    Host copies of cell-centred fields, each (nx, ny, nz), for snapshots.
``dt_limit() -> float``
    A constant time-step limit [s] (``math.inf`` if none), joined to ``dt_max``.  The
    matching refusal of a fixed dt over it belongs in the scene validation.
``summary() -> dict``
    Run-level figures for ``summary.json`` (``stages.<name>``).
``rerun_layout() -> RerunLayout``
    What the viewer shows first for this stage: its point clouds and key series.
``checkpoint_arrays() -> {name: wp.array}``
    The device arrays that hold the stage's state between steps: with the context's
    clock they are everything a restart must restore (written and read by name).
``guard_arrays() -> {name: Guarded}``
    The arrays the blow-up guard scans every ``numerics.guard_interval`` steps, each with
    its bounds and where its entries live (:mod:`warpvofdp.guard`).
``checkpoint_host() -> dict`` and ``restore_host(host)``
    The stage's host-side state between syncs (bubble tracks and ids, the per-sync series
    a case's metrics read): plain values, lists, dicts and NumPy arrays.  ``restore``
    puts both back (a restarted run then continues bit for bit).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from warpvofdp.grid import Grid


def host_shape(a: wp.array) -> tuple[int, ...]:
    """The NumPy shape of ``a.numpy()`` without the copy (a vector dtype adds its length)."""
    return tuple(a.shape) + tuple(getattr(a.dtype, "_shape_", ()))


class SimulationDiverged(RuntimeError):
    """The run cannot go on: a non-finite diagnostic, or a stage's own alarm (raised from ``on_sync``)."""


@dataclass
class StageContext:
    """What every stage of one run shares: the scene, grid, device and the device clock.

    ``real`` is the field precision (``wp.float32`` or ``wp.float64``); ``dt`` the step
    [s] in that precision and ``dt64`` the same step in float64, ``time`` the time at the
    start of the step [s] (float64), ``step_count`` the steps done (int32), all
    one-element device arrays written by the loop's own kernels."""

    scene: object
    grid: Grid
    device: str
    real: type
    dt: wp.array
    dt64: wp.array
    time: wp.array
    step_count: wp.array


@dataclass
class Guarded:
    """An array the guard scans: entries must be finite and inside [``lo``, ``hi``] (floats, or
    per-component 3-tuples for a vec3 array); ``where`` says what an index is: ``cell`` (a
    ghosted cell), ``face_x`` / ``face_y`` / ``face_z`` (a ghosted face of that component) or
    ``particle``."""

    array: wp.array
    lo: float | tuple = -math.inf
    hi: float | tuple = math.inf
    where: str = "cell"


@dataclass
class RerunLayout:
    """A stage's part of the viewer's first layout: ``points`` the 3-D entities it logs
    (e.g. ``"interface"``), ``series`` (entity path, title) of its key time series."""

    points: list[str] = field(default_factory=list)
    series: list[tuple[str, str]] = field(default_factory=list)


class Stage:
    """Base class of every stage: no-op defaults for all hooks (see the module docstring)."""

    #: unique name: the summary entry, ``Simulation.stage(name)``, log lines
    name: str = ""
    #: per-step diagnostics columns this stage adds to ``/diagnostics``
    diagnostic_names: tuple[str, ...] = ()
    #: True for the stage that owns the face velocities (its ``velocity_maxima`` sets the CFL)
    owns_velocity: bool = False

    def __init__(self, context: StageContext, **needed):
        self.context = context
        unexpected = sorted(needed)
        if unexpected:
            raise TypeError(f"stage {self.name or type(self).__name__} needs no stages, got {unexpected}")

    # ---- device side (launches only) -----------------------------------------------------------
    def velocity_maxima(self, acc: wp.array) -> None:
        return None

    def begin_step(self) -> None:
        return None

    def step(self) -> None:
        return None

    def record(self, rows: wp.array, row: wp.array, column: int) -> None:
        return None

    # ---- host side ----------------------------------------------------------------------------
    def on_sync(self, time: float, step: int) -> dict[str, dict[str, np.ndarray]]:
        return {}

    def on_sync_rerun(self, time: float, step: int, rerun) -> None:
        return None

    def window_change_rate(self, time: float) -> float | None:
        return None

    def on_output(self, time: float, step: int, writer, rerun) -> None:
        return None

    def fields(self) -> dict[str, np.ndarray]:
        return {}

    def dt_limit(self) -> float:
        return math.inf

    def summary(self) -> dict:
        return {}

    def rerun_layout(self) -> RerunLayout:
        return RerunLayout()

    def checkpoint_arrays(self) -> dict[str, wp.array]:
        return {}

    def guard_arrays(self) -> dict[str, Guarded]:
        return {}

    def checkpoint_host(self) -> dict:
        return {}

    def restore_host(self, host: dict) -> None:
        return None

    def restore(self, arrays: dict[str, np.ndarray], host: dict) -> None:
        """Copy ``arrays`` (host copies, by the names of :meth:`checkpoint_arrays`) into the
        device arrays, then the host state (:meth:`restore_host`)."""
        targets = self.checkpoint_arrays()
        missing = sorted(set(targets) - set(arrays))
        if missing:
            raise ValueError(f"stage {self.name}: the checkpoint lacks {', '.join(missing)}")
        for name, target in targets.items():
            value = np.asarray(arrays[name])
            if value.shape != host_shape(target):
                raise ValueError(f"stage {self.name}: {name} has shape {value.shape} in the checkpoint, "
                                 f"{host_shape(target)} in this run (another grid or particle count?)")
            target.assign(value)
        self.restore_host(host)
