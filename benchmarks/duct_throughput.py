"""Throughput of the duct case: cell-steps per second and Poisson iterations per step.

    python benchmarks/duct_throughput.py --device cuda --resolutions 20 40 80 --viscous explicit

Runs each resolution to steady state (or --end-time) without Rerun output and
prints one line per run; also writes benchmarks/results/<tag>.json when --tag is given.
Timings include the first (graph-capture / compile-cache) step; compare ratios
measured in one invocation, on one device.
"""
import argparse
import json
import pathlib
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]    # the repository (cases/, benchmarks/results/)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--resolutions", type=int, nargs="+", default=[20, 40])
    ap.add_argument("--viscous", default="implicit", choices=("implicit", "explicit"))
    ap.add_argument("--end-time", type=float, default=None)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--tag", default=None)
    args = ap.parse_args()
    from warpvofdp.drivers.run import run_case

    extra = dict(s.split("=", 1) for s in args.set)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.resolutions:
            s = run_case(str(ROOT / "cases" / "duct_flow.py"), {"resolution": str(n), "viscous": args.viscous, **extra},
                         pathlib.Path(tmp) / f"n{n}", device=args.device, end_time=args.end_time, rrd=False,
                         overwrite=True)
            row = {k: s[k] for k in ("device", "precision", "viscous", "cells", "steps", "wall_time_s",
                                     "cell_steps_per_s", "mean_pressure_iterations", "end_time", "steady")}
            row["resolution"] = n
            row["metrics"] = s["metrics"]
            rows.append(row)
            print(json.dumps(row), flush=True)
    if args.tag:
        out = ROOT / "benchmarks" / "results"
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{args.tag}.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
