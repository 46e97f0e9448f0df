"""Time the surface-tension step's kernels: separable smoothing passes against one 3-D stencil.

    python benchmarks/smoothing_throughput.py [--device cpu|cuda] [--cells 64] [--repeat 50]
                                              [--precision float32|float64] [--width 2]

A sphere of radius cells/4 in a cube of ``cells``^3 cells; prints the mean time of each
launch group (smoothing, curvature, force) per step and the whole step, for both
smoothing variants and both surface-force options.  On CUDA the step is timed inside a
captured graph (how the solver runs it) and eagerly.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import warp as wp

from warpvofdp.grid import Grid
from warpvofdp.scene.shapes import Sphere, liquid_fraction
from warpvofdp.scene.surface import SurfaceTensionOptions
from warpvofdp.stages.surface_tension import SurfaceTension


class _Faces:
    """The part of the flow stage the surface force needs: face_force and the unknown-face boxes (walls)."""

    def __init__(self, grid, real, device):
        self.face_force = [wp.zeros(grid.face_shape(c), dtype=real, device=device) for c in range(3)]
        self.boxes = [(wp.vec3i(*[2 if d == c else 1 for d in range(3)]),
                       tuple(n - 1 if d == c else n for d, n in enumerate(grid.cells))) for c in range(3)]

    def request_face_force(self):
        return self.face_force


def drop_fraction(grid, centre, radius) -> np.ndarray:
    """Ghosted liquid fraction of a drop (liquid inside the sphere, gas outside; ghosts zero)."""
    F = np.zeros(tuple(n + 2 for n in grid.cells))
    F[1:-1, 1:-1, 1:-1] = 1.0 - liquid_fraction((Sphere(centre, radius),), grid.cells, grid.lengths)
    return F


def timed(fn, repeat, device):
    fn()
    wp.synchronize_device(device)
    t = time.perf_counter()
    for _ in range(repeat):
        fn()
    wp.synchronize_device(device)
    return (time.perf_counter() - t) / repeat


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--cells", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--precision", default="float32")
    ap.add_argument("--width", type=float, default=2.0)
    a = ap.parse_args()
    wp.config.quiet = True
    real = wp.float32 if a.precision == "float32" else wp.float64
    n = a.cells
    grid = Grid((n, n, n), (1.0, 1.0, 1.0))
    F = wp.array(drop_fraction(grid, (0.5 + 0.013, 0.5 - 0.007, 0.5), 0.25), dtype=real, device=a.device)
    print(f"device {a.device}, {n}^3 cells, {a.precision}, h = {a.width} dx")
    for force in ("csf", "balanced"):
        for separable in (True, False):
            st = SurfaceTension.standalone(F, grid, 0.07, _Faces(grid, real, a.device),
                                           SurfaceTensionOptions(surface_force=force, smoothing_width=a.width),
                                           real=real, device=a.device, separable=separable)
            groups = {"smoothing": [], "curvature": [], "force": []}
            # the stage's launch list (private): no public way to time its kernel groups apart
            for launch in st._launches:
                key = launch[0].key
                g = "smoothing" if "smooth" in key else ("force" if "force" in key else "curvature")
                groups[g].append(launch)

            def run(ls):
                for k, dim, inputs in ls:
                    wp.launch(k, dim=dim, inputs=inputs, device=a.device)

            times = {g: timed(lambda ls=ls: run(ls), a.repeat, a.device) for g, ls in groups.items()}
            step = timed(st.step, a.repeat, a.device)
            line = (f"{force:9s} {'separable' if separable else 'direct   '}  "
                    + "  ".join(f"{g} {1e3 * t:8.3f} ms" for g, t in times.items())
                    + f"  step {1e3 * step:8.3f} ms ({len(st._launches)} launches)")
            if a.device.startswith("cuda"):
                with wp.ScopedCapture(device=a.device) as cap:
                    st.step()
                graph = timed(lambda: wp.capture_launch(cap.graph), a.repeat, a.device)
                line += f"  graph {1e3 * graph:8.3f} ms"
            print(line)
            ref = st.smoothed.numpy().copy()
            if separable:
                sep_ref = ref
            else:
                print(f"{'':20s}max |F~ direct - F~ separable| = {np.abs(ref - sep_ref).max():.2e}")


if __name__ == "__main__":
    main()
