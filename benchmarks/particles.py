"""Throughput of the hard-sphere particle stage: a dense granular box, no fluid.

The issue's benchmark: 100,000 particles of 400 um (3000 kg/m^3) at solids
fraction 0.3 in a closed cube, a Maxwellian start of granular temperature
4e-4 m^2/s^2 (sigma_v = 2 cm/s), elastic smooth collisions (e_n = 1, mu = 0:
the kinetic energy is a check), dt = 1e-4 s, 100 steps.  The Enskog
frequency at these values, omega = 24 phi g0 / d sqrt(T / pi) with the
Carnahan-Starling g0 = (1 - phi/2) / (1 - phi)^3 = 2.48, is 503 collisions
per particle per second: about 5 per particle over the 100 steps.

The step is captured once (CUDA graph on a GPU, Warp's API capture on the
CPU) and replayed; the first step (compilation, capture) is timed apart.
Placement (lattice + Monte-Carlo shake, NumPy) is timed apart too.

    python benchmarks/particles.py --device cpu                  # 1e5 particles, CPU
    python benchmarks/particles.py --device cuda --particles 1000000 --shake-sweeps 2 --json out.json

(Placement is NumPy on the host: 1e6 particles take ~10 s for the lattice and ~5 s per
shake sweep on this machine's CPU, so a GPU run shakes little; the collisions randomise.)

Prints one JSON object (and writes it with --json): collisions per second,
particle-steps per second, rounds, overlaps, energy drift, and the measured
collision frequency against Enskog's.
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
import time

import numpy as np
import warp as wp

from warpvofdp.scene import Domain
from warpvofdp.scene.particles import CollisionNumerics, CollisionParameters, ParticleSet, RandomParticles, Species
from warpvofdp.stages.particles import ParticleStage


def enskog_frequency(phi: float, d: float, temperature: float) -> float:
    """Collisions per particle per second of elastic hard spheres (Chapman-Enskog, CS g0)."""
    g0 = (1.0 - phi / 2.0) / (1.0 - phi) ** 3
    return 24.0 * phi * g0 / d * math.sqrt(temperature / math.pi)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--particles", type=int, default=100_000)
    ap.add_argument("--solids-fraction", type=float, default=0.3)
    ap.add_argument("--diameter", type=float, default=400e-6)
    ap.add_argument("--temperature", type=float, default=4e-4, help="granular temperature [m^2/s^2]")
    ap.add_argument("--dt", type=float, default=1e-4)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--e-n", type=float, default=1.0)
    ap.add_argument("--mu", type=float, default=0.0)
    ap.add_argument("--safety-hops", type=int, default=2)
    ap.add_argument("--shake-sweeps", type=int, default=20)
    ap.add_argument("--no-graph", action="store_true", help="launch eagerly instead of replaying a graph")
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args(argv)

    wp.config.quiet = True
    wp.init()
    device = wp.get_device(args.device)
    d, phi = args.diameter, args.solids_fraction
    side = (args.particles * math.pi * d ** 3 / 6.0 / phi) ** (1.0 / 3.0)
    t0 = time.perf_counter()
    ps = ParticleSet(
        species=(Species(d, 3000.0),),
        groups=(RandomParticles(lo=(0, 0, 0), hi=(side,) * 3, count=args.particles,
                                granular_temperature=args.temperature, shake_sweeps=args.shake_sweeps, seed=1),),
        collisions=CollisionParameters(args.e_n, 0.33, args.mu), wall_collisions=CollisionParameters(args.e_n, 0.33,
                                                                                                     args.mu),
        numerics=CollisionNumerics(safety_hops=args.safety_hops))
    ps.arrays()
    placement_s = time.perf_counter() - t0
    domain = Domain(lengths=(side,) * 3, cells=(2, 2, 2))
    with wp.ScopedDevice(device):
        dt = wp.array([args.dt], dtype=wp.float64)
        stage = ParticleStage.standalone(ps, domain, (0.0, 0.0, 0.0), dt, device)
        names = stage.diagnostic_names
        rows = wp.zeros((args.steps + 1, len(names)), dtype=wp.float64)
        row = wp.zeros(1, dtype=wp.int32)
        bump = _bump_kernel()

        def one_step():
            stage.step()
            wp.launch(bump, dim=1, inputs=[row])
            stage.record(rows, row, 0)

        t0 = time.perf_counter()
        graph = None
        if not args.no_graph:
            try:
                with wp.ScopedCapture(device=device, force_module_load=True) as capture:
                    one_step()
                graph = capture.graph
            except Exception as exc:  # noqa: BLE001 - report and measure eager launches instead
                print(f"graph capture failed ({exc}); launching eagerly", file=sys.stderr)
        if graph is not None:
            wp.capture_launch(graph)
        else:
            one_step()
        wp.synchronize_device(device)
        startup_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(args.steps):
            if graph is not None:
                wp.capture_launch(graph)
            else:
                one_step()
        wp.synchronize_device(device)
        wall = time.perf_counter() - t0
        table = rows.numpy()[: int(row.numpy()[0])]
    col = {name: table[:, k] for k, name in enumerate(names)}
    timed = slice(1, None)   # the first row is the startup step
    collisions = float(col["particle_collisions"][timed].sum())
    n = ps.count
    sim_time = args.steps * args.dt
    temperature = float(np.mean(col["particle_granular_temperature"][timed]))
    measured = 2.0 * collisions / (n * sim_time)
    enskog = enskog_frequency(phi, d, temperature)
    result = {
        "device": str(device), "device_name": device.name, "particles": n, "solids_fraction": phi,
        "diameter": d, "box": side, "dt": args.dt, "steps": args.steps, "granular_temperature": args.temperature,
        "e_n": args.e_n, "mu": args.mu, "safety_hops": args.safety_hops, "graph": graph is not None,
        "placement_s": placement_s, "startup_s": startup_s, "wall_s": wall, "ms_per_step": 1e3 * wall / args.steps,
        "particle_steps_per_s": n * args.steps / wall, "collisions_per_s": collisions / wall,
        "collisions": collisions, "wall_collisions": float(col["particle_wall_collisions"][timed].sum()),
        "collisions_per_particle": 2.0 * collisions / n,
        "rounds_mean": float(col["particle_rounds"][timed].mean()),
        "rounds_max": float(col["particle_rounds"][timed].max()),
        "max_overlap": float(col["particle_max_overlap"].max()),
        "overlap_pushes": float(col["particle_overlap_pushes"].sum()),
        "round_limit_hits": float(col["particle_round_limit_hits"].sum()),
        "skin_violations": float(col["particle_skin_violations"].sum()),
        "max_candidates": float(col["particle_max_candidates"].max()),
        "energy_drift": float(abs(col["particle_kinetic_energy"][-1] / col["particle_kinetic_energy"][0] - 1.0)),
        "collision_frequency": measured, "enskog_frequency": enskog,
        "collision_frequency_ratio": measured / enskog,
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    return result


_BUMP = None


def _bump_kernel():
    """row[0] += 1 (the solver's record kernel does this in a run)."""
    global _BUMP
    if _BUMP is None:
        @wp.kernel(enable_backward=False)
        def bump(row: wp.array(dtype=wp.int32)):
            row[0] = row[0] + 1

        _BUMP = bump
    return _BUMP


if __name__ == "__main__":
    main()
