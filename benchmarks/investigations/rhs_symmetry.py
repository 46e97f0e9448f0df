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

from warpvofdp.drivers.run import build_scene, load_case
from warpvofdp.simulation import Simulation
from warpvofdp.solvers.linear import ConjugateGradient
from warpvofdp.solvers.pressure import PoissonOperator, make_pressure_preconditioner
from warpvofdp.stages.flow import BoundaryData

ROOT = pathlib.Path(__file__).resolve().parents[2]    # the repository (cases/)


# ---- the same helpers as pcg_residuals.py (kept here so that each script stands alone) ----------
def interior(a):
    return a[1:-1, 1:-1, 1:-1]


class System:
    """The Poisson operator of ``sim`` in precision ``real`` (rho copied, beta recomputed)."""

    def __init__(self, sim, real):
        flow, dev = sim.stage("flow"), sim.device
        self.real, self.device = real, dev
        self.bc = BoundaryData(sim.scene, sim.grid, real, dev)
        self.rho = wp.array(flow.rho.numpy().astype(np.float64), dtype=real, device=dev)
        self.op = PoissonOperator(sim.grid, self.bc, self.rho, real, dev)
        self.op.update_coefficients()
        self.singular = not sim.scene.boundaries.has_pressure_outlet
        self.lengths = sim.scene.domain.lengths
        self.num = sim.scene.numerics

    def solver(self, name):
        pre = make_pressure_preconditioner(name, self.op, self.lengths, self.singular, self.real, self.device)
        pre.setup()
        return ConjugateGradient(self.op, pre, self.real, self.device, self.num.pressure_rtol,
                                 self.num.pressure_max_iter, singular=self.singular)


def mirror_group_mean(a):
    """Mean of the interior of ``a`` (cells, ghosted) over the square duct's mirror group
    (x -> W - x, y -> W - y, x <-> y): its symmetric part; the ghosts are copied unchanged."""
    out = a.astype(np.float64)
    s = interior(out)
    s = 0.5 * (s + s[::-1])
    s = 0.5 * (s + s[:, ::-1])
    out[1:-1, 1:-1, 1:-1] = 0.5 * (s + s.transpose(1, 0, 2))
    return out


def asymmetry(b):
    """||b - M b|| / (2 ||b||) over the interior for M = x-mirror, y-mirror, transpose."""
    s = interior(b).astype(np.float64)
    n = 2.0 * np.linalg.norm(s)
    return tuple(float(np.linalg.norm(s - m) / n) for m in (s[::-1], s[:, ::-1], s.transpose(1, 0, 2)))


def count(system, cg, b):
    wp.copy(cg.residual, wp.array(b, dtype=system.real, device=system.device))
    x = wp.zeros(system.op.shape, dtype=system.real, device=system.device)
    cg.solve(x)
    return cg.result()[0]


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
