"""Mirror-odd content of the duct's pressure right-hand side, step by step (CPU, eager steps).

    python benchmarks/investigations/rhs_symmetry_history.py multigrid
    python benchmarks/investigations/rhs_symmetry_history.py slab

Runs the duct at 40 x 40 x 100 (float32) with that pressure preconditioner for 41 steps and prints,
at some steps, ||b||, the run's pressure iterations and ||b - M b|| / (2 ||b||) for M the x-mirror,
the y-mirror and x <-> y.
"""
from __future__ import annotations

import argparse
import pathlib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]    # the repository (cases/)
PRINTED = (1, 2, 3, 4, 5, 6, 8, 10, 15, 20, 25, 30, 35, 40, 41)


def interior(a):
    return a[1:-1, 1:-1, 1:-1]


def asymmetry(b):
    """||b - M b|| / (2 ||b||) over the interior for M = x-mirror, y-mirror, transpose (as pcg_residuals.py)."""
    s = interior(b).astype(np.float64)
    n = 2.0 * np.linalg.norm(s)
    return tuple(float(np.linalg.norm(s - m) / n) for m in (s[::-1], s[:, ::-1], s.transpose(1, 0, 2)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("preconditioner", choices=("multigrid", "slab", "jacobi"),
                    help="the run's pressure preconditioner")
    ap.add_argument("--resolution", type=int, default=40, help="duct cells across")
    ap.add_argument("--steps", type=int, default=41)
    args = ap.parse_args()

    import warp as wp
    wp.config.quiet = True
    from warpvofdp.drivers.run import build_scene, load_case
    from warpvofdp.simulation import Simulation

    pre = args.preconditioner
    scene, _ = build_scene(load_case(ROOT / "cases" / "duct_flow.py"),
                           {"resolution": str(args.resolution), "numerics.pressure_preconditioner": pre})
    sim = Simulation(scene, "cpu", use_graph=False)
    flow = sim.stage("flow")
    solve = flow.pressure_cg.solve
    kept = {}

    def keep(x):
        kept["b"] = flow.pressure_cg.residual.numpy().astype(np.float64)
        solve(x)

    flow.pressure_cg.solve = keep
    with wp.ScopedDevice("cpu"):
        for n in range(1, args.steps + 1):
            sim.advance(1)
            b = kept["b"]
            if n in PRINTED or n == args.steps:
                a = asymmetry(b)
                print(f"{pre} step {n:2d}: ||b|| {np.linalg.norm(interior(b)):.3e}, "
                      f"it {flow.pressure_cg.result()[0]:3d}, odd parts x {a[0]:.2e} y {a[1]:.2e} x<->y {a[2]:.2e}", flush=True)


if __name__ == "__main__":
    main()
