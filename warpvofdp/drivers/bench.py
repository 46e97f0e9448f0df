"""``python -m warpvofdp bench``: what one step of a scene costs on a device, stage by stage.

After ``warmup`` captured steps (kernels loaded, graph captured, the flow under way) it times
``steps`` captured steps (CUDA graph / CPU API capture: what a run pays), then ``profile``
eager steps with a device synchronisation around every stage, counting each stage's kernel
launches and the bytes of the arrays each launch is given (every array argument counted
once, as read or written: an estimate of the memory traffic, exact for a kernel that touches
each element once).  Reported per scene:

- ms per captured step, cell-steps/s, particle-steps/s, collisions/s, pressure iterations per
  step, kernel launches per step;
- per stage: ms (eager, synchronised: includes the Python launch cost a graph does not pay),
  share, launches, MB moved per step, bytes per cell-step;
- the effective bandwidth of the captured step (bytes of the eager count over the captured
  time) against the card's peak, where the card is known.

The eager profile counts launches through a wrapper of ``wp.launch`` installed for its
duration (Warp has no launch counter).
"""
from __future__ import annotations

import collections
import contextlib
import math
import time

import numpy as np
import warp as wp

from warpvofdp.simulation import Simulation

#: peak memory bandwidth [bytes/s] of the cards met here (the vendors' figures)
PEAK_BANDWIDTH = {"NVIDIA H100 80GB HBM3": 3.35e12, "NVIDIA H200": 4.8e12, "NVIDIA H100 PCIe": 2.0e12,
                  "NVIDIA A100-SXM4-80GB": 2.04e12, "NVIDIA A100-SXM4-40GB": 1.56e12}


def _array_bytes(values) -> int:
    total = 0
    for v in values:
        if isinstance(v, wp.array):
            total += int(v.capacity or 0)
    return total


def bench(scene, device: str, warmup: int = 10, steps: int = 20, profile: int = 3) -> dict:
    """Time the step of ``scene`` on ``device`` (see the module docstring); a dict of the figures."""
    t0 = time.perf_counter()
    sim = Simulation(scene, device)
    setup_s = time.perf_counter() - t0
    cells = sim.grid.num_cells
    particles = sim.stage("particles").count if sim.has_stage("particles") else 0
    with wp.ScopedDevice(device):
        t0 = time.perf_counter()
        sim.capture()
        sim.advance(max(warmup, 1))
        wp.synchronize_device(device)
        warmup_s = time.perf_counter() - t0
        sim.read_diagnostics()
        t0 = time.perf_counter()
        sim.advance(steps)
        wp.synchronize_device(device)
        captured = (time.perf_counter() - t0) / steps
    rows = sim.read_diagnostics()
    col = {n: k for k, n in enumerate(sim.diagnostic_names)}
    mean = (lambda name: float(np.mean(rows[:, col[name]])) if name in col and rows.size else None)
    collisions = None
    if "particle_collisions" in col:
        collisions = mean("particle_collisions") + mean("particle_wall_collisions")

    # eager profile: time, launches and array bytes of each part of the step
    times: dict[str, float] = collections.defaultdict(float)
    launches: dict[str, int] = collections.defaultdict(int)
    moved: dict[str, int] = collections.defaultdict(int)
    current = ["loop"]
    real_launch = wp.launch

    def counting_launch(kernel, dim=None, inputs=(), outputs=(), *args, **kwargs):
        launches[current[0]] += 1
        moved[current[0]] += _array_bytes(list(inputs or ()) + list(outputs or ()))
        return real_launch(kernel, dim, inputs, outputs, *args, **kwargs)

    @contextlib.contextmanager
    def part(name: str):
        outer = current[0]
        wp.synchronize_device(device)
        current[0] = name
        start = time.perf_counter()
        try:
            yield
        finally:
            wp.synchronize_device(device)
            times[name] += time.perf_counter() - start
            current[0] = outer

    wp.launch = counting_launch
    try:
        with wp.ScopedDevice(device):
            t0 = time.perf_counter()
            for _ in range(profile):
                sim.launch_step(part)
            wp.synchronize_device(device)
            eager = (time.perf_counter() - t0) / profile
    finally:
        wp.launch = real_launch
    sim.read_diagnostics()

    name = wp.get_device(device).name
    step_bytes = sum(moved.values()) / profile
    peak = PEAK_BANDWIDTH.get(name)
    stages = [{"stage": n, "ms": 1e3 * times[n] / profile, "share": times[n] / (eager * profile),
               "launches": launches[n] / profile, "mb_moved": moved[n] / profile / 1e6,
               "bytes_per_cell": moved[n] / profile / cells} for n in [s.name for s in sim.stages] + ["loop"]]
    return {
        "scene": scene.name, "device": device, "device_name": name, "precision": scene.numerics.precision,
        "grid": list(scene.domain.cells), "cells": cells, "particles": particles, "setup_s": setup_s,
        "warmup_s": warmup_s, "ms_per_step": 1e3 * captured, "eager_ms_per_step": 1e3 * eager,
        "cell_steps_per_s": cells / captured, "particle_steps_per_s": particles / captured if particles else None,
        "collisions_per_s": collisions / captured if collisions is not None else None,
        "pressure_iterations": mean("pressure_iterations"), "launches_per_step": sum(launches.values()) / profile,
        "bytes_per_cell_step": step_bytes / cells, "effective_bandwidth": step_bytes / captured,
        "bandwidth_ratio": step_bytes / captured / peak if peak else None, "stages": stages,
    }


def table(result: dict) -> str:
    """The per-stage table and the totals of one :func:`bench` result, as text."""
    r = result
    head = (f"{r['scene']}: {' x '.join(map(str, r['grid']))} cells, {r['particles']} particles, "
            f"{r['precision']}, {r['device']} ({r['device_name']})\n"
            f"captured step {r['ms_per_step']:.3f} ms: {r['cell_steps_per_s']:.3g} cell-steps/s"
            + (f", {r['particle_steps_per_s']:.3g} particle-steps/s" if r["particle_steps_per_s"] else "")
            + (f", {r['collisions_per_s']:.3g} collisions/s" if r["collisions_per_s"] else "")
            + (f"; pressure iterations {r['pressure_iterations']:.1f}" if r["pressure_iterations"] is not None
               else "")
            + f"\n{r['launches_per_step']:.0f} launches per step; {r['bytes_per_cell_step']:.0f} bytes moved per "
              f"cell-step, {r['effective_bandwidth'] / 1e9:.3g} GB/s"
            + (f" ({100 * r['bandwidth_ratio']:.1f} % of the card's peak)" if r["bandwidth_ratio"] else "")
            + f"\neager step (synchronised per stage) {r['eager_ms_per_step']:.3f} ms:")
    lines = [head, f"  {'stage':<18} {'ms':>9} {'share':>7} {'launches':>9} {'MB':>9} {'B/cell':>8}"]
    for s in r["stages"]:
        lines.append(f"  {s['stage']:<18} {s['ms']:9.3f} {100 * s['share']:6.1f}% {s['launches']:9.1f} "
                     f"{s['mb_moved']:9.3f} {s['bytes_per_cell']:8.1f}")
    return "\n".join(lines)


def sweep_sizes(device: str) -> list[int]:
    """The grids of ``--sweep``: 64^3 ... 384^3 where the device's memory allows."""
    return [64, 128, 256, 384] if wp.get_device(device).is_cuda else [16, 24, 32]


def sweep_particles(device: str) -> list[dict[str, str]]:
    """The particle loads of ``--sweep`` (overrides of the swarm at 64^3, 16^3 on a CPU): 1e4 ...
    1e6 particles of 400 um, the box grown with the count so that the solids stay at most 10 %
    of it (0.04 m up to 1e5 particles, 0.069 m at 1e6)."""
    cuda = wp.get_device(device).is_cuda
    counts = [10_000, 100_000, 1_000_000] if cuda else [1_000, 10_000]
    volume = math.pi / 6.0 * 4e-4 ** 3
    return [{"resolution": "64" if cuda else "16", "particles": str(n),
             "box": f"{max(0.04, (n * volume / 0.1) ** (1.0 / 3.0)):.4g}"} for n in counts]
