"""Restart reproducibility and the guard's cost on one device.

1. Runs a case uninterrupted (U), then again with ``--checkpoint-every`` killed by SIGKILL
   after its first checkpoint and continued with ``--restart`` (A), and compares the two HDF5
   files dataset by dataset: identical ones, and the largest difference of the others.  On
   the CPU every dataset is identical (deterministic kernels); on a GPU the float atomics
   of the reductions may sum in another order.
2. Times the same case with the guard (``numerics.guard_interval`` 5) and without (0):
   ``wall_time_s`` of each and their ratio.

Writes ``OUT/restart_reproducibility.json`` and prints it.

    python benchmarks/restart_reproducibility.py --device cuda --out out/restart_gpu
"""
from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import signal
import subprocess
import sys
import time


def run(args: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "warpvofdp", *args], capture_output=True, text=True, **kw)


def datasets(path: pathlib.Path) -> dict:
    import h5py

    out = {}
    with h5py.File(path) as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", default="cases/single_bubble.py")
    ap.add_argument("--set", action="append", default=None, metavar="NAME=VALUE", help="[resolution=10]")
    ap.add_argument("--end-time", type=float, default=0.1)
    ap.add_argument("--checkpoint-every", type=float, default=0.05)
    ap.add_argument("--timing-set", action="append", default=None, metavar="NAME=VALUE",
                    help="overrides of the guard timing runs  [resolution=20]")
    ap.add_argument("--timing-end-time", type=float, default=0.05)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/restart_reproducibility"))
    a = ap.parse_args()
    a.set = a.set or ["resolution=10"]
    a.timing_set = a.timing_set or ["resolution=20"]
    import numpy as np

    out = a.out
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    common = [a.case, *[f"--set={s}" for s in a.set], "--end-time", str(a.end_time), "--device", a.device,
              "--no-rrd", "--quiet"]
    r = run(common + ["--out", str(out / "U")], timeout=3600)
    assert r.returncode == 0, r.stderr
    proc = subprocess.Popen([sys.executable, "-m", "warpvofdp", *common, "--out", str(out / "A"),
                             "--checkpoint-every", str(a.checkpoint_every)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    while not (out / "A" / "checkpoint.h5").exists():
        if proc.poll() is not None:
            raise SystemExit("the run ended before its first checkpoint")
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    r = run(["--restart", str(out / "A"), "--device", a.device, "--no-rrd", "--quiet"], timeout=3600)
    assert r.returncode == 0, r.stderr
    name = json.loads((out / "U" / "summary.json").read_text())["case"]
    du, da = datasets(out / "U" / f"{name}.h5"), datasets(out / "A" / f"{name}.h5")
    same = sorted(k for k in du if k in da and np.array_equal(du[k], da[k], equal_nan=True))
    differ = {k: float(np.max(np.abs(np.asarray(du[k], float) - np.asarray(da[k], float))))
              for k in du if k in da and k not in same and du[k].shape == da[k].shape and du[k].dtype.kind == "f"}
    su = json.loads((out / "U" / "summary.json").read_text())
    sa = json.loads((out / "A" / "summary.json").read_text())
    timing = {}
    for label, interval in (("guard", 5), ("no_guard", 0)):
        r = run([a.case, *[f"--set={s}" for s in a.timing_set], f"--set=numerics.guard_interval={interval}",
                 "--end-time", str(a.timing_end_time), "--device", a.device, "--no-rrd", "--quiet", "--out",
                 str(out / f"timing_{label}")], timeout=3600)
        assert r.returncode == 0, r.stderr
        s = json.loads((out / f"timing_{label}" / "summary.json").read_text())
        timing[label] = {"wall_time_s": s["wall_time_s"], "startup_s": s["startup_s"], "steps": s["steps"],
                         "ms_per_step": 1e3 * (s["wall_time_s"] - s["startup_s"]) / max(s["steps"] - 1, 1)}
    result = {
        "device": a.device, "device_name": su.get("machine", {}).get("device_name"), "case": a.case, "set": a.set,
        "end_time": a.end_time, "checkpoint": sa.get("restarted_from"),
        "datasets": len(du), "identical": len(same), "different": differ,
        "metrics_uninterrupted": su["metrics"], "metrics_restarted": sa["metrics"],
        "guard_timing": timing,
        "guard_ratio": timing["guard"]["ms_per_step"] / timing["no_guard"]["ms_per_step"],
    }
    (out / "restart_reproducibility.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
