"""Slab and multigrid PCG counts on duct right-hand sides of chosen mirror symmetry.

    python benchmarks/investigations/pcg_residuals.py --device cpu --steps 40 --perturb 0 \\
        --preconditioners slab --set numerics.pressure_preconditioner=slab --save-rhs rhs_slab_run.npy
    python benchmarks/investigations/pcg_residuals.py --device cpu --steps 40 --perturb 0 \\
        --preconditioners slab --save-rhs rhs_multigrid_run.npy
    python benchmarks/investigations/rhs_symmetry.py rhs_slab_run.npy rhs_multigrid_run.npy

Takes the right-hand side of a run on slab (mirror symmetric) and of a run on multigrid (not), both
at 40 x 40 x 100, and counts the PCG iterations (pressure_rtol, float64 system) of slab and
multigrid for: each as it is, the multigrid run's symmetrised, the slab run's plus the multigrid
run's non-symmetric part scaled to a fraction of its norm, and plus white noise.  The operator of
the single-phase duct does not depend on the state (constant rho), so a right-hand side saved on
any device can be solved here.
"""
from __future__ import annotations

import argparse
import pathlib

import numpy as np
import warp as wp

from _poisson_system import System, count, asymmetry, interior, mirror_group_mean  # beside this script
from warpvofdp.drivers.run import build_scene, load_case
from warpvofdp.simulation import Simulation

ROOT = pathlib.Path(__file__).resolve().parents[2]    # the repository (cases/)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("symmetric", help="right-hand side of a run on slab (.npy from pcg_residuals.py --save-rhs)")
    ap.add_argument("asymmetric", help="right-hand side of a run on multigrid")
    ap.add_argument("--device", default="cpu")
    args = ap.parse_args()
    wp.config.quiet = True
    bs = np.load(args.symmetric).astype(np.float64)
    bm = np.load(args.asymmetric).astype(np.float64)
    n = interior(bs).shape[0]
    scene, _ = build_scene(load_case(ROOT / "cases" / "duct_flow.py"), {"resolution": str(n)})
    sim = Simulation(scene, args.device, use_graph=False)
    with wp.ScopedDevice(args.device):
        system = System(sim, wp.float64)
        slab, mg = system.solver("slab"), system.solver("multigrid")

        def row(b, label):
            a = asymmetry(b)
            print(f"{label:58s} odd x {a[0]:.1e} y {a[1]:.1e} x<->y {a[2]:.1e}   slab {count(system, slab, b):4d}"
                  f"   multigrid {count(system, mg, b):2d}", flush=True)

        row(bs, "slab run's b")
        row(bm, "multigrid run's b")
        row(mirror_group_mean(bm), "multigrid run's b, symmetrised")
        anti = interior(bm) - interior(mirror_group_mean(bm))
        scale = np.linalg.norm(interior(bs))
        for rel in (1e-6, 1e-4, 1e-3, 1e-2, 1e-1):
            b = bs.copy()
            b[1:-1, 1:-1, 1:-1] += rel * scale * anti / np.linalg.norm(anti)
            row(b, f"slab run's b + multigrid run's odd part at {rel:.0e}")
        rng = np.random.default_rng(5)
        for rel in (1e-6, 1e-5, 1e-3):
            noise = rng.standard_normal(anti.shape)
            b = bs.copy()
            b[1:-1, 1:-1, 1:-1] += rel * scale * noise / np.linalg.norm(noise)
            row(b, f"slab run's b + white noise at {rel:.0e}")


if __name__ == "__main__":
    main()
