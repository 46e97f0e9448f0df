"""Throughput of the VOF stage: the deformation case's step, timed without syncs.

    python benchmarks/vof_throughput.py --device cuda --resolutions 64 128 --steps 200

For each resolution, normal (youngs, myc) and flux layout (``recompute``: each face flux
computed by both cells of the face inside the one update kernel per sweep; ``faces``: written
once to a face array by a flux kernel, then applied by an update kernel) it builds the
advection_deformation scene, takes one step (compilation, graph capture), then times
``--steps`` replayed steps (the whole step: dt choice, prescribed velocity, VOF, reductions,
diagnostics row) and, separately, the VOF stage's own launches; prints one JSON line per
run with ms/step and cell-steps/s, and checks that both layouts give the same F bit for bit.
Compare ratios measured in one invocation, on one device.
"""
import argparse
import json
import pathlib
import time

import numpy as np
import warp as wp

from warpvofdp.drivers.run import build_scene, load_case
from warpvofdp.simulation import Simulation, resolve_device
from warpvofdp.stages.vof import VOFStage

ROOT = pathlib.Path(__file__).resolve().parents[1]    # the repository (cases/)


def timed(fn, device, reps):
    wp.synchronize_device(device)
    t = time.perf_counter()
    for _ in range(reps):
        fn()
    wp.synchronize_device(device)
    return (time.perf_counter() - t) / reps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--resolutions", type=int, nargs="+", default=[32, 64])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--normals", nargs="+", default=["youngs", "myc"])
    ap.add_argument("--precision", default="float32")
    args = ap.parse_args()
    device = resolve_device(args.device)
    case = load_case(ROOT / "cases" / "advection_deformation.py")
    for n in args.resolutions:
        for normal in args.normals:
            result = {}
            for layout in ("recompute", "faces"):
                VOFStage.face_fluxes = layout == "faces"
                scene, _ = build_scene(case, {"resolution": str(n), "normal": normal,
                                              "numerics.precision": args.precision})
                sim = Simulation(scene, device)
                vof = sim.stage("vof")
                sim.capture()
                sim.advance(1)
                sim.read_diagnostics()
                # replay up to ~T/4 (the sheet forms) in batches that fit the diagnostics buffer
                step_s = 0.0
                done = 0
                while done < args.steps:
                    batch = min(scene.output.sync_interval, args.steps - done)
                    step_s += timed(lambda: sim.advance(1), device, batch) * batch
                    sim.read_diagnostics()
                    done += batch
                step_s /= args.steps
                with wp.ScopedDevice(device):
                    stage_s = timed(vof.step, device, 10)
                cells = sim.grid.num_cells
                row = {"device": device, "precision": args.precision, "resolution": n, "normal": normal,
                       "layout": layout, "ms_per_step": 1e3 * step_s, "vof_ms_per_step_eager": 1e3 * stage_s,
                       "cell_steps_per_s": cells / step_s}
                print(json.dumps(row), flush=True)
                result[layout] = vof.fraction()
            VOFStage.face_fluxes = False
            same = bool(np.array_equal(result["recompute"], result["faces"]))
            print(json.dumps({"resolution": n, "normal": normal, "layouts_bit_identical": same}), flush=True)


if __name__ == "__main__":
    main()
