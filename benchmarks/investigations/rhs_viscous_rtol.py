"""Is the duct's pressure right-hand side set by the viscous solves' error or by round-off?

    python benchmarks/investigations/rhs_viscous_rtol.py [STEPS [RESOLUTION]]     (default 40 40, CPU)

Runs the duct (float32, multigrid) STEPS steps, then repeats the next step from that state
(all of the simulation's and the flow stage's arrays restored) with the implicit viscous CG's
rtol at 1e-3 ... 1e-7 (the scene's 1e-6 first), and counts slab and multigrid PCG iterations
(pressure_rtol, float32 and float64 systems) on each step's right-hand side b; also on b
symmetrised over the duct's mirror group, plus white noise, and plus the divergence of white
velocity noise (relative to |u*| per face, at float32 round-off and above).  Prints the change
of b with each change.  Saves b to /tmp/gap_b_cpu_RES_STEPS.npy.
"""
from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np
import warp as wp

from _poisson_system import System, count, interior  # beside this script
from warpvofdp.drivers.run import build_scene, load_case
from warpvofdp.simulation import Simulation

ROOT = pathlib.Path(__file__).resolve().parents[2]    # the repository (cases/)


def arrays(obj):
    out = {}
    for k, v in vars(obj).items():
        if isinstance(v, wp.array):
            out[k] = v
        elif isinstance(v, list) and v and all(isinstance(a, wp.array) for a in v):
            for i, a in enumerate(v):
                out[f"{k}[{i}]"] = a
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("steps", type=int, nargs="?", default=40, help="steps run before the repeated step")
    ap.add_argument("resolution", type=int, nargs="?", default=40, help="duct cells across")
    args = ap.parse_args()
    wp.config.quiet = True
    steps, res = args.steps, args.resolution
    device = "cpu"
    scene, _ = build_scene(load_case(ROOT / "cases" / "duct_flow.py"), {"resolution": str(res)})
    sim = Simulation(scene, device)
    t0 = time.time()
    with wp.ScopedDevice(device):
        sim.capture()
        sim.advance(steps)
        print(f"{steps} steps in {time.time() - t0:.0f} s", flush=True)
        snap = {(id(o), k): a.numpy().copy() for o in (sim, sim.stage("flow")) for k, a in arrays(o).items()}
        flow = sim.stage("flow")

        def restore():
            for o in (sim, sim.stage("flow")):
                for k, a in arrays(o).items():
                    a.assign(snap[(id(o), k)])

        def step_rhs(viscous_rtol=None):
            restore()
            old = [cg.rtol for cg in flow.viscous_cg]
            if viscous_rtol is not None:
                for cg in flow.viscous_cg:
                    cg.rtol = viscous_rtol
            kept = {}
            solve = flow.pressure_cg.solve

            def keep(x):
                kept["b"] = flow.pressure_cg.residual.numpy().astype(np.float64)
                kept["ustar"] = [u.numpy().astype(np.float64) for u in flow.u_star]
                kept["visc"] = [(cg.result()) for cg in flow.viscous_cg]
                solve(x)

            flow.pressure_cg.solve = keep
            sim.launch_step()
            flow.pressure_cg.solve = solve
            for cg, r in zip(flow.viscous_cg, old):
                cg.rtol = r
            kept["run"] = flow.pressure_cg.result()[0]
            return kept

        k0 = step_rhs()
        b0 = k0["b"]
        np.save(f"/tmp/gap_b_cpu_{res}_{steps}.npy", b0)
        dt = float(sim.dt.numpy()[0])
        print(f"dt {dt:.4e}, run's own pressure iterations {k0['run']}, viscous (it, rel) {k0['visc']}")
        B = interior(b0)
        print(f"||b|| {np.linalg.norm(B):.4e}, max |b| {np.abs(B).max():.4e}, mean {B.mean():.3e}")
        # mirror symmetries: x -> W - x, y -> W - y, x <-> y
        for name, m in (("x-mirror", B[::-1]), ("y-mirror", B[:, ::-1]), ("transpose", B.transpose(1, 0, 2))):
            print(f"  {name}: ||b - Mb|| / ||b|| = {np.linalg.norm(B - m) / np.linalg.norm(B):.3e}")

        s32 = System(sim, wp.float32)
        s64 = System(sim, wp.float64)
        solvers = {(p, r): (s, s.solver(p)) for p in ("slab", "multigrid") for r, s in (("f32", s32), ("f64", s64))}

        def counts(b, label):
            c = {key: count(s, cg, b) for key, (s, cg) in solvers.items()}
            print(f"{label:60s} slab f32 {c[('slab', 'f32')]:4d} f64 {c[('slab', 'f64')]:4d}   "
                  f"multigrid f32 {c[('multigrid', 'f32')]:2d} f64 {c[('multigrid', 'f64')]:2d}", flush=True)
            return c

        counts(b0, "b0 (CPU)")
        # symmetric part only
        Bs = (B + B[::-1]) / 2
        Bs = (Bs + Bs[:, ::-1]) / 2
        Bs = (Bs + Bs.transpose(1, 0, 2)) / 2
        bs = b0.copy()
        bs[1:-1, 1:-1, 1:-1] = Bs
        counts(bs, "b0 symmetrised")
        rng = np.random.default_rng(3)
        nb = np.linalg.norm(B)
        for rel in (1e-6, 1e-5, 1e-4, 1e-3, 1e-2):
            n = rng.standard_normal(B.shape)
            bb = b0.copy()
            bb[1:-1, 1:-1, 1:-1] += rel * nb * n / np.linalg.norm(n)
            counts(bb, f"b0 + white noise, ||n||/||b|| = {rel:.0e}")
        # divergence of white velocity noise on the unknown faces, relative to |u| per face
        for rel in (1e-8, 6e-8, 1e-7, 1e-6):
            bb = b0.copy()
            div = np.zeros_like(B)
            inv = [1.0 / d for d in sim.grid.spacing]
            for c in range(3):
                (o, e) = flow.boxes[c]
                o = tuple(int(v) for v in o)
                uc = k0["ustar"][c]
                noise = np.zeros_like(uc)
                sl = tuple(slice(o[d], o[d] + e[d]) for d in range(3))
                noise[sl] = rel * np.abs(uc[sl]) * rng.uniform(-1, 1, noise[sl].shape) * np.sqrt(3)
                hi = [slice(1, -1)] * 3
                lo = [slice(1, -1)] * 3
                hi[c] = slice(2, -1)
                lo[c] = slice(1, -2)
                div += (noise[tuple(hi)] - noise[tuple(lo)]) * inv[c]
            bb[1:-1, 1:-1, 1:-1] += -div / dt
            print(f"  velocity noise {rel:.0e}: ||div n/dt|| / ||b|| = {np.linalg.norm(div / dt) / nb:.3e}")
            counts(bb, f"b0 + div(white velocity noise {rel:.0e} |u|)/dt")
        for vr in (1e-3, 1e-4, 1e-5, 1e-7):
            k = step_rhs(vr)
            d = np.linalg.norm(interior(k["b"]) - B) / nb
            print(f"  viscous rtol {vr:.0e}: viscous (it, rel) {k['visc']}, ||b - b0|| / ||b0|| = {d:.3e}")
            counts(k["b"], f"b with viscous_rtol {vr:.0e}")
        print(f"total {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
