"""Compare two folders of runs (baseline_runs.sh) bit for bit: each run's summary metrics and
every dataset of its HDF5 file.  Exit 0 when all are identical, 1 otherwise.

    python benchmarks/regression/compare_runs.py out/regression_base out/regression_new
"""
from __future__ import annotations

import argparse
import pathlib
import sys


def datasets(path: pathlib.Path) -> dict:
    import h5py

    out = {}
    with h5py.File(path) as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("base", type=pathlib.Path)
    ap.add_argument("new", type=pathlib.Path)
    a = ap.parse_args()
    import numpy as np

    from warpvofdp.output.hdf5 import read_summary

    bad = 0
    for run in sorted(p.name for p in a.base.iterdir() if p.is_dir()):
        sa, sb = read_summary(a.base / run / "summary.json"), read_summary(a.new / run / "summary.json")
        ma, mb = sa["metrics"], sb["metrics"]
        diff = {k: (ma.get(k), mb.get(k)) for k in set(ma) | set(mb) if repr(ma.get(k)) != repr(mb.get(k))}
        h5 = next((a.base / run).glob("*.h5")).name
        da, db = datasets(a.base / run / h5), datasets(a.new / run / h5)
        only = sorted(set(da) ^ set(db))
        differ = sorted(n for n in set(da) & set(db) if not np.array_equal(da[n], db[n], equal_nan=True))
        same = not diff and not only and not differ and sa["steps"] == sb["steps"]
        bad += not same
        print(f"{run}: steps {sa['steps']} / {sb['steps']}, {len(da)} datasets, "
              + ("identical" if same else f"metrics differ {diff}, only in one {only[:5]}, different {differ[:5]}"))
    print("IDENTICAL" if not bad else "DIFFERENT")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
