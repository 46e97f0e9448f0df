"""Step cost of the paper's bubble-in-suspension cases, broken down by stage.

Builds a case (``cases/single_bubble.py`` or ``cases/coalescence.py``) with its ``--set``
overrides, runs ``--warmup`` captured steps (the bubble starts to move, the kernels load),
then

1. times ``--steps`` captured steps (CUDA graph / CPU API capture: what a run costs);
2. runs ``--profile`` eager steps with a device synchronisation around every stage (and
   around the parts of the particle, coupling and flow stages: force update, collision
   move, eps mapping, predictor, pressure solve, correction), counting the kernel
   launches of each, and prints ms per step and the share of each part.

The eager profile includes the Python launch overhead (~8 us a launch on the CPU, ~16 us
on a GPU), which the captured step does not pay: on a GPU read the launch counts with
~4 us a launch inside a graph.  JSON with ``--json``.

    python benchmarks/paper_step.py --device cpu --set resolution=10 --set particles=12500 \\
        --set particle_diameter=8e-4
    python benchmarks/paper_step.py --device cuda --set particles=100000 --set dt=1e-4   # case f, paper grid
    python benchmarks/paper_step.py --device cuda --case cases/coalescence.py --set particles=100000
"""
from __future__ import annotations

import argparse
import collections
import json
import pathlib
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]    # the repository (cases/)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", default=str(ROOT / "cases" / "single_bubble.py"))
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--profile", type=int, default=5)
    ap.add_argument("--json", type=pathlib.Path, default=None)
    args = ap.parse_args()
    import warp as wp
    wp.config.quiet = True
    wp.init()
    from warpvofdp.scene.params import parse_assignments
    from warpvofdp.drivers.run import build_scene, load_case
    from warpvofdp.simulation import Simulation

    case = load_case(args.case)
    scene, p = build_scene(case, parse_assignments(args.set))
    t0 = time.perf_counter()
    sim = Simulation(scene, args.device)
    setup = time.perf_counter() - t0
    n_particles = sim.stage("particles").count if sim.has_stage("particles") else 0
    print(f"{scene.name}: {' x '.join(map(str, scene.domain.cells))} cells, {n_particles} particles, "
          f"{args.device}; set-up {setup:.1f} s")

    # 1. captured steps
    t0 = time.perf_counter()
    sim.capture()
    sim.advance(max(args.warmup, 1))
    wp.synchronize_device(sim.device)
    warm = time.perf_counter() - t0
    sim.read_diagnostics()
    t0 = time.perf_counter()
    sim.advance(args.steps)
    wp.synchronize_device(sim.device)
    captured = (time.perf_counter() - t0) / args.steps
    rows = sim.read_diagnostics()
    last = dict(zip(sim.diagnostic_names, rows[-1]))
    print(f"captured step: {1e3 * captured:.2f} ms ({args.warmup} warm-up steps incl. capture {warm:.1f} s); "
          f"t = {last['time']:.4g} s, pressure iterations {last['pressure_iterations']:.0f}")

    # 2. eager profile: time and launches per part
    times: dict[str, float] = collections.defaultdict(float)
    launches: dict[str, int] = collections.defaultdict(int)
    current = ["solver"]
    real_launch = wp.launch

    def counting_launch(*a, **k):
        launches[current[0]] += 1
        return real_launch(*a, **k)

    def timed(name, fn):
        def wrapper(*a, **k):
            outer = current[0]
            wp.synchronize_device(sim.device)
            current[0] = name
            start = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                wp.synchronize_device(sim.device)
                times[name] += time.perf_counter() - start
                current[0] = outer
        return wrapper

    # the parts (inner first; an outer part's time includes its inner parts, subtracted below)
    inner = {}
    if sim.has_stage("particles"):
        pa = sim.stage("particles")
        pa.velocity_update = timed("particles: fluid forces + implicit update", pa.velocity_update)
        pa.move = timed("particles: collisions (hash grid, candidates, event rounds, drift)", pa.move)
        inner["particles"] = ["particles: fluid forces + implicit update",
                              "particles: collisions (hash grid, candidates, event rounds, drift)"]
    if sim.has_stage("flow"):
        fl = sim.stage("flow")
        fl.pressure_cg.solve = timed("flow: pressure solve (MG-PCG)", fl.pressure_cg.solve)
        inner["flow"] = ["flow: pressure solve (MG-PCG)"]
    for s in sim.stages:
        s.step = timed(s.name, s.step)
    wp.launch = counting_launch
    try:
        t0 = time.perf_counter()
        with wp.ScopedDevice(sim.device):
            for _ in range(args.profile):
                wp.synchronize_device(sim.device)
                current[0] = "solver"
                sim.launch_step()
        wp.synchronize_device(sim.device)
        total = (time.perf_counter() - t0) / args.profile
    finally:
        wp.launch = real_launch
    stage_sum = sum(times[s.name] for s in sim.stages)
    times["solver"] = total * args.profile - stage_sum
    parts = []
    for s in sim.stages:
        own = times[s.name] - sum(times[k] for k in inner.get(s.name, []))
        parts.append((f"{s.name}" + (" (rest)" if s.name in inner else ""), own, launches[s.name]))
        for k in inner.get(s.name, []):
            parts.append((k, times[k], launches[k]))
    parts.append(("solver: dt, reductions, diagnostics row", times["solver"], launches["solver"]))
    print(f"eager step (synchronised per part): {1e3 * total:.2f} ms")
    print(f"{'part':<72} {'ms/step':>9} {'share':>7} {'launches':>9}")
    for name, t, n in parts:
        print(f"{name:<72} {1e3 * t / args.profile:9.3f} {100 * t / (total * args.profile):6.1f}% "
              f"{n / args.profile:9.1f}")
    result = {"case": scene.name, "device": args.device, "cells": list(scene.domain.cells), "particles": n_particles,
              "captured_ms_per_step": 1e3 * captured, "eager_ms_per_step": 1e3 * total,
              "parts": [{"part": n, "ms_per_step": 1e3 * t / args.profile, "launches_per_step": c / args.profile}
                        for n, t, c in parts],
              "overrides": args.set, "time_reached": float(last["time"])}
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
