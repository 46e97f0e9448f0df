"""Run one case file: parameters -> scene -> simulation -> output -> summary.

A case file is a small Python module with

- ``PARAMETERS``: a tuple of :class:`warpvofdp.scene.params.Param`;
- ``build(p) -> Scene``: the scene for the parameter values ``p`` (a namespace);
- optionally ``metrics(sim, p) -> dict[str, float]``: verification metrics
  computed from the final state, written to ``summary.json``;
- optionally ``slice_field(sim) -> (name, 2-D array)`` for the Rerun view.

Every input error (unknown parameter, bad value, invalid scene) is raised as
:class:`InputError` *before* any output is written.
"""
from __future__ import annotations

import dataclasses
import importlib.util
import json
import logging
import math
import pathlib
import sys
import types

import numpy as np
import warp as wp

from warpvofdp import __version__
from warpvofdp.scene.params import (ParameterError, apply_scene_overrides, describe, describe_scene_fields, resolve,
                                    split_overrides)
from warpvofdp.scene.core import Scene, SceneError
from warpvofdp.simulation import Simulation, SimulationDiverged, resolve_device

logger = logging.getLogger(__name__)


class InputError(ValueError):
    """A user input problem: the CLI prints it on one line and exits with code 2."""


def load_case(path: str | pathlib.Path) -> types.ModuleType:
    """Import a case file by path."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise InputError(f"case: no such file {str(path)!r}")
    spec = importlib.util.spec_from_file_location(f"warpvofdp_case_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    for name in ("PARAMETERS", "build"):
        if not hasattr(module, name):
            raise InputError(f"case: {path.name} defines no {name}")
    return module


def build_scene(case: types.ModuleType, overrides: dict[str, str], end_time: float | None = None):
    """(scene, parameter namespace), or InputError naming the bad field.

    ``overrides`` (name -> text) set the case's parameters, and with a dotted name a field of
    the scene it builds (``numerics.pressure_preconditioner``), after ``build``."""
    case_overrides, scene_overrides = split_overrides(overrides)
    try:
        p = resolve(case.PARAMETERS, case_overrides)
        scene = case.build(p)
        if not isinstance(scene, Scene):
            raise InputError(f"case: build() returned {type(scene).__name__}, not a Scene")
        scene = apply_scene_overrides(scene, scene_overrides)
        if end_time is not None:
            if not (end_time > 0 and math.isfinite(end_time)):
                raise InputError(f"--end-time: must be a positive number of seconds (got {end_time!r})")
            scene = scene.replace(time=dataclasses.replace(scene.time, end_time=end_time))
    except (ParameterError, SceneError) as exc:
        raise InputError(str(exc)) from None
    return scene, p


def describe_case(case: types.ModuleType, overrides: dict[str, str] | None = None) -> str:
    """``--params``: the case's parameters, then the fields that ``--set`` takes of the scene it
    builds (with ``overrides``: e.g. a particle count shows the particle fields)."""
    text = describe(case.PARAMETERS)
    if hasattr(case, "STUDY_PARAMETER"):
        text += f"\n\nstudy refines: {case.STUDY_PARAMETER}"
    scene, _ = build_scene(case, dict(overrides or {}))
    return text + "\n\n" + describe_scene_fields(scene)


def run_case(case_path: str, overrides: dict[str, str] | None = None, out_dir: pathlib.Path | str | None = None,
             device: str = "auto", end_time: float | None = None, rrd: bool = True,
             progress=None, rerun_url: str | None = None) -> dict:
    """Run a case and return its summary (also written to ``out_dir/summary.json``)."""
    from warpvofdp.output.hdf5 import RunWriter, strict_json_value, write_summary

    case = load_case(case_path)
    scene, p = build_scene(case, dict(overrides or {}), end_time)
    try:
        device = resolve_device(device)
    except ValueError as exc:
        raise InputError(f"--device: {exc}") from None
    out_dir = pathlib.Path(out_dir) if out_dir is not None else pathlib.Path("out") / scene.name
    logger.info("case %s on %s (%s), %d x %d x %d cells", scene.name, device, scene.numerics.precision,
                *scene.domain.cells)

    sim = Simulation(scene, device)
    attrs = {"scene": json.dumps(strict_json_value(scene.to_dict()), default=str), "device": device,
             "precision": scene.numerics.precision, "warpvofdp_version": __version__,
             "parameters": json.dumps(strict_json_value(vars(p)), default=str)}
    writer = RunWriter(out_dir, scene.name, sim.grid, attrs, list(sim.diagnostic_names))
    rerun = None
    if rrd or rerun_url:
        from warpvofdp.output.rerun_log import RerunLogger
        rerun = RerunLogger(out_dir / f"{scene.name}.rrd" if rrd else None,
                            application_id=f"warpvofdp_{scene.name}", connect_url=rerun_url)
        rerun.send_layout(*_rerun_layout(sim), with_slice=hasattr(case, "slice_field") or sim.has_velocity)

    def on_sync(status, rows):
        writer.append_diagnostics(rows)
        for table, columns in status.tables.items():
            writer.append_table(table, columns)
        if rerun is not None:
            rerun.log_scalars(status.time, status.step, {k: float(v) for k, v in status.last_row.items()
                                                         if k not in ("step", "time")})
            for stage in sim.stages:
                stage.on_sync_rerun(status.time, status.step, rerun)
            rerun.flush()
        if progress is not None:
            progress(status)

    def on_output(status):
        fields = sim.fields()
        writer.write_fields(status.time, status.step, fields)
        for stage in sim.stages:
            stage.on_output(status.time, status.step, writer, rerun)
        if rerun is not None:
            sliced = _slice(case, sim, fields)
            if sliced is not None:
                rerun.log_slice(status.time, status.step, *sliced)

    stopped_by = None
    try:
        sim.run(on_sync=on_sync, on_output=on_output)
    except (KeyboardInterrupt, SimulationDiverged) as exc:
        # nothing lost when a run stops early: the state reached goes to the file, then a summary
        stopped_by = "interrupt" if isinstance(exc, KeyboardInterrupt) else f"diverged: {exc}"
        _save_stopped_state(sim, writer, stopped_by)
        raise
    finally:
        writer.close()
        if rerun is not None:
            rerun.close()
        status = sim.status
        if stopped_by is not None:
            write_summary(out_dir, _summary(scene, device, p, sim, writer, {}, completed=False,
                                            stopped_by=stopped_by))
    metrics = {k: float(v) for k, v in (case.metrics(sim, p) if hasattr(case, "metrics") else {}).items()}
    summary = _summary(scene, device, p, sim, writer, metrics, completed=True)
    write_summary(out_dir, summary)
    logger.info("done: %d steps, t = %.4g s, %.1f s wall; metrics %s", status.step, status.time,
                status.wall_time_s, metrics)
    return summary


def _summary(scene, device, p, sim, writer, metrics, completed: bool, stopped_by: str | None = None) -> dict:
    status, cells = sim.status, sim.grid.num_cells
    return {
        "case": scene.name, "device": device, "precision": scene.numerics.precision,
        "grid": list(scene.domain.cells), "cells": cells, "steps": status.step,
        "end_time": status.time, "steady": status.steady, "completed": completed, "stopped_by": stopped_by,
        "wall_time_s": status.wall_time_s, "startup_s": status.startup_s,
        # throughput over the steps after the first, which carries compilation and graph capture
        "cell_steps_per_s": (cells * (status.step - 1) / (status.wall_time_s - status.startup_s)
                             if status.step > 1 and status.wall_time_s > status.startup_s else None),
        "mean_pressure_iterations": _mean_column(writer, "pressure_iterations"),
        "viscous": scene.time.viscous, "parameters": vars(p), "metrics": metrics,
        "stages": {s.name: s.summary() for s in sim.stages},
        "warp_version": wp.config.version, "warpvofdp_version": __version__,
    }


def _save_stopped_state(sim, writer, reason: str) -> None:
    """Last snapshot of a run that stops early, labelled with the device's own time and step."""
    try:
        wp.synchronize_device(sim.device)
        t, step = float(sim.time.numpy()[0]), int(sim.step_count.numpy()[0])
        writer.write_fields(t, step, sim.fields())
        logger.warning("run stopped (%s) at t = %.6g s, step %d: state saved", reason, t, step)
    except Exception as exc:  # noqa: BLE001 - saving must not hide why the run stopped
        logger.error("could not save the state of the stopped run: %s", exc)


def _mean_column(writer, name: str) -> float | None:
    import h5py

    with h5py.File(writer.path, "r") as f:
        if name not in f["diagnostics"]:
            return None
        data = f["diagnostics"][name][()]
    return float(np.mean(data)) if data.size else None


def _rerun_layout(sim) -> tuple[list[str], list[tuple[str, str]], list[str]]:
    """What the viewer shows first: the point clouds the stages log, their key time series
    (the change rate and dt where no stage names one), and every diagnostic column (see
    :meth:`RerunLogger.send_layout`)."""
    names = [n for n in sim.diagnostic_names if n not in ("step", "time")]
    points, key = [], []
    for stage in sim.stages:
        layout = stage.rerun_layout()
        points += layout.points
        key += layout.series
    if not key:
        key += [(f"/diagnostics/{n}", n) for n in ("change_rate", "dt") if n in names]
    return points, key, names


def _slice(case, sim, fields) -> tuple[str, np.ndarray] | None:
    """The case's Rerun slice, else |u| on the mid-plane normal to y (None without a velocity)."""
    if hasattr(case, "slice_field"):
        return case.slice_field(sim, fields)
    if "velocity_x" not in fields:
        return None
    speed = np.sqrt(fields["velocity_x"] ** 2 + fields["velocity_y"] ** 2 + fields["velocity_z"] ** 2)
    return "speed_xz_mid", speed[:, speed.shape[1] // 2, :]
