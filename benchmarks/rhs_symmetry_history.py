"""Mirror-odd content of the duct's pressure right-hand side, step by step (CPU, eager steps).

    python benchmarks/rhs_symmetry_history.py multigrid
    python benchmarks/rhs_symmetry_history.py slab

Runs the duct at 40 x 40 x 100 (float32) with that pressure preconditioner for 41 steps and prints,
at some steps, ||b||, the run's pressure iterations and ||b - M b|| / (2 ||b||) for M the x-mirror,
the y-mirror and x <-> y.
"""
import pathlib, sys, numpy as np
ROOT = pathlib.Path(__file__).resolve().parents[1]; sys.path.insert(0, str(ROOT)); sys.path.insert(0, str(ROOT / "benchmarks"))
import warp as wp
wp.config.quiet = True
from warpvofdp.drivers.run import build_scene, load_case
from warpvofdp.simulation import Simulation
from pcg_residuals import asymmetry, interior
pre = sys.argv[1]
scene, _ = build_scene(load_case(ROOT / "cases" / "duct_flow.py"), {"resolution": "40", "pressure_preconditioner": pre})
sim = Simulation(scene, "cpu", use_graph=False)
flow = sim.stage("flow"); solve = flow.pressure_cg.solve; kept = {}
def keep(x):
    kept["b"] = flow.pressure_cg.residual.numpy().astype(np.float64); solve(x)
flow.pressure_cg.solve = keep
with wp.ScopedDevice("cpu"):
    for n in range(1, 42):
        sim.advance(1)
        b = kept["b"]
        if n in (1, 2, 3, 4, 5, 6, 8, 10, 15, 20, 25, 30, 35, 40, 41):
            a = asymmetry(b)
            print(f"{pre} step {n:2d}: ||b|| {np.linalg.norm(interior(b)):.3e}, it {flow.pressure_cg.result()[0]:3d}, "
                  f"odd parts x {a[0]:.2e} y {a[1]:.2e} x<->y {a[2]:.2e}", flush=True)
