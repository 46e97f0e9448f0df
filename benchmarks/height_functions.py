"""Where do the height functions fail?  The balanced force's curvature on the leading bubble.

Runs the leading bubble of ``cases/coalescence.py`` with ``surface_force=balanced`` and, at
t = 0 and every ``--interval`` seconds, counts the interface cells (tol < F < 1 - tol) whose
height-function curvature failed in both directions tried (the stage then uses the mean of the
neighbours' heights, else the eq 9 curvature), how many of those lie on the rim (horizontal
distance from the bubble's axis over 0.7 of the largest one), the bubble's gas thickness on
its axis and at 0.8 of its radius [cells], and kappa R (R = d/2; -2 on the initial sphere,
negative: the sign convention of the stage) from the heights and from the fallbacks.  After t = 0
the census pairs F with the curvature the last step computed (from F one step earlier).

    python benchmarks/height_functions.py --resolution 10 --intervals 14     # CPU, ~10 min
    python benchmarks/height_functions.py --resolution 20 --intervals 8      # CPU, ~40 min
"""
from __future__ import annotations

import argparse
import pathlib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]    # the repository (cases/)


def census(stage, tol: float, radius: float) -> dict:
    """The failure census of the stage's current curvature (see the module docstring)."""
    from warpvofdp.kernels.smoothing import NO_CURVATURE
    no_curvature = float(NO_CURVATURE.val if hasattr(NO_CURVATURE, "val") else NO_CURVATURE)
    F = stage.F.numpy()[1:-1, 1:-1, 1:-1]
    kappa = stage.curvature.numpy()[1:-1, 1:-1, 1:-1]
    fallback = stage.curvature_raw.numpy()[1:-1, 1:-1, 1:-1]
    interface = (F > tol) & (F < 1.0 - tol)
    failed = interface & (kappa >= 0.5 * no_curvature)
    gas = F < 0.5
    centre = np.argwhere(gas).mean(axis=0)
    cells = np.argwhere(interface)
    r = np.hypot(cells[:, 0] - centre[0], cells[:, 1] - centre[1])
    rim = r >= 0.7 * r.max()
    on_rim = rim & failed[interface]
    i, j = int(round(centre[0])), int(round(centre[1]))
    i_rim = min(gas.shape[0] - 1, int(round(centre[0] + 0.8 * r.max())))
    k_heights = kappa[interface & ~failed] * radius
    k_fallback = fallback[failed] * radius
    return {"interface": int(interface.sum()), "failed": int(failed.sum()), "failed_on_rim": int(on_rim.sum()),
            "thickness_axis": int(gas[i, j, :].sum()), "thickness_rim": int(gas[i_rim, j, :].sum()),
            "kR_heights_median": float(np.median(k_heights)) if k_heights.size else float("nan"),
            "kR_fallback": (float(np.min(k_fallback)), float(np.median(k_fallback)), float(np.max(k_fallback)))
            if k_fallback.size else (float("nan"),) * 3}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--resolution", type=int, default=10, help="cells per bubble diameter")
    ap.add_argument("--interval", type=float, default=0.005, help="[s] between censuses")
    ap.add_argument("--intervals", type=int, default=14)
    args = ap.parse_args()

    import warp as wp
    wp.config.quiet = True
    from warpvofdp.drivers.run import build_scene, load_case
    from warpvofdp.simulation import Simulation
    from warpvofdp.stages.surface_tension import INTERFACE_TOL

    case = load_case(ROOT / "cases" / "coalescence.py")
    scene, p = build_scene(case, {"layout": "leading", "surface_force": "balanced",
                                  "resolution": str(args.resolution), "field_interval": "0"})
    sim = Simulation(scene, args.device)
    stage = sim.stage("surface_tension")
    if not p.dt:
        ap.error("the case's dt must be fixed (its default, 5e-5 s)")
    steps = max(1, int(round(args.interval / p.dt)))
    radius = 0.5 * p.diameter
    print(f"leading bubble, balanced force, {args.resolution} cells per d ({' x '.join(map(str, scene.domain.cells))}), "
          f"dt {p.dt:g} s; rim = r > 0.7 r_max", flush=True)
    print("| t [s] | interface cells | failed | on the rim | gas thickness axis / 0.8 R [cells] | "
          "kappa R heights (median) | kappa R fallbacks (min / median / max) |", flush=True)
    print("| --- | --- | --- | --- | --- | --- | --- |", flush=True)
    stage.step()
    wp.synchronize()
    for n in range(args.intervals + 1):
        if n:
            sim.advance(steps)
            wp.synchronize()
        c = census(stage, INTERFACE_TOL, radius)
        lo, med, hi = c["kR_fallback"]
        print(f"| {n * steps * p.dt:.3f} | {c['interface']} | {c['failed']} ({100 * c['failed'] / c['interface']:.1f} %) "
              f"| {c['failed_on_rim']} | {c['thickness_axis']} / {c['thickness_rim']} | {c['kR_heights_median']:.2f} "
              f"| {lo:.1f} / {med:.2f} / {hi:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
