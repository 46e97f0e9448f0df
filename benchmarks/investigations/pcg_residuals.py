"""Per-iteration residuals of one pressure solve of the duct, for each preconditioner and precision.

Uses ConjugateGradient internals on purpose: it traces single iterations.

    python benchmarks/investigations/pcg_residuals.py --device cpu --resolution 40 --steps 40
    python benchmarks/investigations/pcg_residuals.py --device cuda --resolution 40 --steps 40 --out gpu_residuals.json

Runs the duct case (float32 unless --set numerics.precision=float64) for --steps steps, keeps the
right-hand side of the next step's pressure solve, and solves that one system again with every
preconditioner of --preconditioners, in the run's precision and in float64 (same right-hand side, rounded from
the run's precision), printing per iteration the recursively updated relative residual the PCG
stops on (||r_k|| / ||r_0||) and the true one (||b - A x_k|| / ||b||).  Then it repeats each
solve --perturb times with the right-hand side perturbed in its last bits (relative 2^-23, a
float32 ulp) and prints the iteration counts: a count that moves by much under such a
perturbation is decided by round-off, not by the preconditioner.  With --noise, each solve is
repeated with that relative noise added to every product A p (rounding without the mirror
symmetries of the duct that the CPU's rounding keeps exactly); with --no-fma every kernel is
compiled without a*b+c contraction (CUDA contracts by default).

It also prints how far the right-hand side departs from the duct's mirror symmetries (x -> W - x,
y -> W - y, and x <-> y): slab's count depends on that, multigrid's does not.  On the CPU a run on
the slab preconditioner keeps the right-hand side bitwise mirror symmetric, so the cross-section
modes odd in x or y (the slowest for Jacobi after the slab averages) are absent: 99 iterations at
40 x 40 x 100.  A run on multigrid (the default), whose red-black V-cycle is not mirror symmetric,
leaves 12 % of the norm odd in x and as much odd in y, and slab needs 162 (93 for the symmetric
part: --symmetrise solves that instead).  That share is float32 rounding of the run's state, no
longer mirror symmetric once the fields are not: the same run in float64
(--set numerics.precision=float64) leaves 1.2e-6 odd, and slab needs 92.  --save-rhs keeps the right-hand side (.npy).

This is a diagnostic: it syncs the host every iteration.
"""
from __future__ import annotations

import argparse
import json
import logging
import pathlib

import numpy as np
import warp as wp

from _poisson_system import System, count, asymmetry, interior, mirror_group_mean  # beside this script
from warpvofdp.drivers.run import build_scene, load_case
from warpvofdp.simulation import Simulation, resolve_device
from warpvofdp.solvers.pressure import PRESSURE_PRECONDITIONERS

ROOT = pathlib.Path(__file__).resolve().parents[2]    # the repository (cases/)


def traced_solve(system, cg, b, exact):
    """Iterations of ``cg`` on ``A x = b`` (host array, ghosted) from x = 0, one host sync each:
    list of (iteration, recursive relative residual, true relative residual); ``exact`` is the
    float64 system that measures the true residual."""
    dev, real = system.device, system.real
    wp.copy(cg.residual, wp.array(b, dtype=real, device=dev))
    x = wp.zeros(system.op.shape, dtype=real, device=dev)
    bb = b.astype(np.float64)
    if cg.singular:
        bb[1:-1, 1:-1, 1:-1] -= interior(bb).mean()
    # ConjugateGradient.solve, unrolled so that the host sees every iteration
    op, r, z, p = cg.op, cg.residual, cg._z, cg._p
    if cg.singular:
        cg._remove_mean()
    cg.pre.apply(r, z)
    wp.launch(cg._copy, dim=op.box, inputs=[z, op.offset, p], device=dev)
    cg.scalars.zero_()
    cg._dot_rz_rr()
    wp.launch(cg._start, dim=1, inputs=[cg.scalars, cg.rtol, cg.max_iter, cg.iteration, cg._active], device=dev)
    r0 = float(np.linalg.norm(interior(r.numpy()).astype(np.float64)))
    b_norm = float(np.linalg.norm(interior(bb)))
    rows = [(0, 1.0, 1.0)]
    while int(cg._active.numpy()[0]) == 1:
        cg._iterate(x)
        rec = float(np.linalg.norm(interior(r.numpy()).astype(np.float64))) / r0
        rows.append((int(cg.iteration.numpy()[0]), rec, exact.true_residual(bb, x) / b_norm))
    traced_solve.last_x = x.numpy().astype(np.float64)
    return rows


def with_noise(cg, amplitude, seed=1):
    """Make every ``A p`` of ``cg`` carry relative noise of ``amplitude`` (uniform, per entry):
    rounding that, unlike the CPU's, does not respect the duct's mirror symmetries."""
    rng = np.random.default_rng(seed)
    op = cg.op
    apply = op.apply

    def noisy(x, y):
        apply(x, y)
        a = y.numpy()
        wp.copy(y, wp.array(a * (1.0 + amplitude * rng.uniform(-1.0, 1.0, a.shape)), dtype=y.dtype, device=y.device))

    op.apply = noisy
    return lambda: setattr(op, "apply", apply)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--resolution", type=int, default=40)
    ap.add_argument("--steps", type=int, default=40, help="steps run before the traced solve")
    ap.add_argument("--preconditioners", nargs="+", default=list(PRESSURE_PRECONDITIONERS),
                    choices=PRESSURE_PRECONDITIONERS)
    ap.add_argument("--perturb", type=int, default=5, help="solves with last-bit perturbed right-hand sides")
    ap.add_argument("--noise", type=float, default=0.0,
                    help="also solve with this relative noise in every A p (e.g. 6e-8, a float32 ulp)")
    ap.add_argument("--no-fma", action="store_true",
                    help="compile every kernel without floating-point contraction (Warp's fuse_fp=False)")
    ap.add_argument("--every", type=int, default=1, help="print every n-th iteration")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="duct case parameters")
    ap.add_argument("--out", default=None, help="write the residual histories as JSON")
    ap.add_argument("--save-rhs", default=None, metavar="FILE.npy",
                    help="save the run's right-hand side (ghosted cell array, the run's precision)")
    ap.add_argument("--symmetrise", action="store_true",
                    help="solve the mirror-symmetric part of the right-hand side instead (x, y mirrors and x <-> y)")
    args = ap.parse_args()
    if hasattr(wp.config, "log_level"):
        wp.config.log_level = logging.WARNING
    else:
        wp.config.quiet = True
    if args.no_fma:
        # a diagnostic switch: every module made from here on compiles with fuse_fp=False (Warp's
        # internal Module class: wp.set_module_options sets one module's options, not every module's)
        from warp._src import context

        module_init = context.Module.__init__

        def no_contraction(self, *a, **k):
            module_init(self, *a, **k)
            self.options["fuse_fp"] = False

        context.Module.__init__ = no_contraction
    device = resolve_device(args.device)
    overrides = {"resolution": str(args.resolution), **dict(s.split("=", 1) for s in args.set)}
    scene, _ = build_scene(load_case(ROOT / "cases" / "duct_flow.py"), overrides)
    sim = Simulation(scene, device)
    with wp.ScopedDevice(device):
        sim.capture()
        sim.advance(args.steps)
        # one more step, eagerly, keeping the pressure solve's right-hand side
        kept = {}
        solve = sim.stage("flow").pressure_cg.solve

        def keep(x):
            kept["b"] = sim.stage("flow").pressure_cg.residual.numpy().copy()
            solve(x)

        sim.stage("flow").pressure_cg.solve = keep
        sim.launch_step()
        sim.stage("flow").pressure_cg.solve = solve
        run_iterations = sim.stage("flow").pressure_cg.result()[0]
        b = kept["b"]
        if args.save_rhs:
            np.save(args.save_rhs, b)
        asym = asymmetry(b)
        if args.symmetrise:
            b = mirror_group_mean(b).astype(b.dtype)
        print(f"device {device} ({wp.get_device(device).name}), duct {scene.domain.cells}, {scene.numerics.precision}, "
              f"{'no FMA, ' if args.no_fma else ''}step {args.steps + 1}: the run's own solve ({scene.numerics.pressure_preconditioner}) took "
              f"{run_iterations} iterations", flush=True)
        print("right-hand side: ||b - M b|| / (2 ||b||) = {:.3e} (x-mirror), {:.3e} (y-mirror), {:.3e} (x <-> y)"
              .format(*asym) + ("; solving its symmetric part (--symmetrise)" if args.symmetrise else ""))
        precisions = [sim.real] + ([wp.float64] if sim.real != wp.float64 else [])
        exact = System(sim, wp.float64)
        rng = np.random.default_rng(0)
        out = {"device": device, "device_name": wp.get_device(device).name, "cells": list(scene.domain.cells),
               "step": args.steps + 1, "run_iterations": run_iterations, "rhs_asymmetry": asym,
               "symmetrised": args.symmetrise, "solves": []}
        for real in precisions:
            system = System(sim, real) if real != wp.float64 else exact
            name_r = "float32" if real == wp.float32 else "float64"
            for name in args.preconditioners:
                cg = system.solver(name)
                rows = traced_solve(system, cg, b, exact)
                print(f"\n{name}, {name_r}: {rows[-1][0]} iterations; final recursive {rows[-1][1]:.3e}, "
                      f"true {rows[-1][2]:.3e}")
                print("  iter  recursive   true")
                for it, rec, tru in rows:
                    if it % args.every == 0 or it == rows[-1][0]:
                        print(f"  {it:4d}  {rec:.3e}  {tru:.3e}")
                counts = []
                for _ in range(args.perturb):
                    pert = b * (1.0 + 2.0 ** -23 * rng.uniform(-1.0, 1.0, b.shape))
                    counts.append(count(system, cg, pert))
                print(f"  iterations with last-bit perturbed right-hand sides: {counts}", flush=True)
                if args.noise > 0.0:
                    restore = with_noise(cg, args.noise)
                    noisy = traced_solve(system, cg, b, exact)
                    restore()
                    print(f"  with relative noise {args.noise:.2g} in every A p: {noisy[-1][0]} iterations")
                    for it, rec, tru in noisy:
                        if it % args.every == 0 or it == noisy[-1][0]:
                            print(f"  {it:4d}  {rec:.3e}  {tru:.3e}")
                out["solves"].append({"preconditioner": name, "precision": name_r, "history": rows,
                                      "perturbed_iterations": counts})
        if sim.real == wp.float32:
            # the float32 floor: the float64 solution (rtol 1e-12) rounded to float32
            cg = exact.solver(args.preconditioners[0])
            cg.rtol = 1e-12
            traced = traced_solve(exact, cg, b, exact)
            x32 = wp.array(traced_solve.last_x.astype(np.float32), dtype=wp.float32, device=device)
            bb = b.astype(np.float64)
            floor = exact.true_residual(bb, x32) / float(np.linalg.norm(interior(bb)))
            print(f"\nfloat32 floor: the float64 solution ({traced[-1][0]} iterations to rtol 1e-12) rounded to "
                  f"float32 has a true relative residual of {floor:.3e}")
            out["float32_floor"] = floor
    if args.out:
        pathlib.Path(args.out).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
