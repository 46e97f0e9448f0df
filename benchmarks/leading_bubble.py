"""What sets the leading bubble's Re of the coalescence case (paper Figs 7-8: Re = 40)?

Runs the leading bubble of ``cases/coalescence.py`` (d = 0.010 m, Eo = 16, M = 2e-4, ratios 100,
0.04 x 0.04 x 0.08 m free-slip column) in variants that each change one thing against the
paper's set-up (20 cells per diameter, CSF, Youngs normal, float32, dt = 5e-5 s):

- the grid (30 and 40 cells per diameter, adaptive dt) and, from three grids, the Richardson
  estimate Re(h) = Re_inf + C h^p of the grid-converged value;
- the precision (float64), the PLIC normal (MYC), the surface force (balanced, height
  functions, at 20, 30 and 40 cells);
- the wall effect: the same bubble in a column twice as wide (8 d, ``cases/single_bubble.py``
  with the coalescence case's fluids);
- the trailing bubble: the co-axial pair (how much faster the leading bubble rises).

Each run goes to ``--out/<key>/`` (summary.json; the HDF5 file is removed unless ``--keep-h5``,
its bubble table is kept as ``<key>.csv``); a variant whose ``result.json`` is there (same
``--scale`` and ``--end-time``) is reused unless ``--rerun``, so a long set can be split over calls.  The Re of each run is the case's own metric: the
leading bubble's time-weighted mean over 0.05-0.10 s (:func:`cases.coalescence.analyse`), plus
the means over 10 ms bins for the table.  Writes ``--out/leading_bubble.md`` and ``.json``.

    python benchmarks/leading_bubble.py --device cuda --out out/leading        # all (GPU: ~4 min)
    python benchmarks/leading_bubble.py --device cpu --only csf20 --out out/l  # one (CPU: ~1 h)
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]    # the repository (cases/)

PAPER_RE = 40.0
END_TIME = 0.12                  # [s] the window 0.05-0.10 s and two bins after it
BINS = np.round(np.arange(0.02, 0.12, 0.01), 3)   # [s] left edges of the 10 ms bins

COAL = "cases/coalescence.py"
SINGLE = "cases/single_bubble.py"
#: the coalescence case's fluids and bubble for cases/single_bubble.py (values as coalescence.properties)
_FLUIDS = {"diameter": "0.01", "mu_liquid": "0.0463254463962762", "mu_gas": "0.000463254463962762",
           "sigma": "0.060699375", "rho_gas": "10", "release_height": "0.025", "height": "0.08"}

#: key -> (what changes, case, overrides)
VARIANTS = {
    "csf20": ("the paper's set-up (20 cells/d, CSF, Youngs, float32, dt 5e-5 s)", COAL, {}),
    "csf20_f64": ("float64", COAL, {"numerics.precision": "float64"}),
    "csf20_myc": ("MYC normal", COAL, {"normal": "myc"}),
    "csf30": ("30 cells/d, adaptive dt", COAL, {"resolution": "30", "dt": "0"}),
    "csf40": ("40 cells/d, adaptive dt", COAL, {"resolution": "40", "dt": "0"}),
    "bal20": ("balanced force", COAL, {"surface_force": "balanced"}),
    "bal30": ("balanced force, 30 cells/d, adaptive dt", COAL, {"surface_force": "balanced", "resolution": "30",
                                                                "dt": "0"}),
    "bal40": ("balanced force, 40 cells/d, adaptive dt", COAL, {"surface_force": "balanced", "resolution": "40",
                                                                "dt": "0"}),
    "wide20": ("column 8 d wide (0.08 m), adaptive dt", SINGLE, {**_FLUIDS, "width": "0.08"}),
    "coaxial20": ("with the trailing bubble (co-axial)", COAL, {"layout": "coaxial"}),
}
#: grid sequences for the Richardson estimate (resolution, key)
SEQUENCES = {"csf": ((20, "csf20"), (30, "csf30"), (40, "csf40")),
             "balanced": ((20, "bal20"), (30, "bal30"), (40, "bal40"))}


def history_from_h5(path: pathlib.Path) -> list[dict[str, np.ndarray]]:
    """The VOF stage's per-sync bubble tables, rebuilt from the HDF5 ``/bubbles`` rows."""
    import h5py
    with h5py.File(path, "r") as h5:
        b = h5["bubbles"]
        cols = {k: b[k][:] for k in b.keys()}
    out = []
    for t in np.unique(cols["time"]):
        sel = cols["time"] == t
        out.append({k: v[sel] for k, v in cols.items()})
    return out


def _plot(out: pathlib.Path, results: dict) -> bool:
    """Re(t) of the leading bubble of every run, with the paper's, the experiment's and Grace's
    values and the averaging window, to ``out/leading_bubble.png``; False without matplotlib."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, ax = plt.subplots(figsize=(8, 5))
    for key in results:
        data = np.loadtxt(out / f"{key}.csv", delimiter=",", skiprows=1, ndmin=2)
        ax.plot(data[:, 0], data[:, 1], label=key, lw=1.2, ls="--" if key.startswith("bal") else "-")
    for value, name in ((PAPER_RE, "paper 40"), (43.0, "experiment 43"), (50.0, "Grace 50")):
        ax.axhline(value, color="0.5", lw=0.8, ls=":")
        ax.text(0.119, value + 0.15, name, color="0.4", fontsize=8, ha="right")
    ax.axhspan(0.85 * PAPER_RE, 1.15 * PAPER_RE, color="0.9", zorder=0)
    ax.axvspan(0.05, 0.10, color="tab:blue", alpha=0.06, zorder=0)
    ax.set_ylim(35, 55)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("Re of the leading bubble")
    ax.set_title("leading bubble, Eo = 16, M = 2e-4 (grey band: 40 +- 15 %, blue: averaging window)", fontsize=9)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(out / "leading_bubble.png", dpi=110)
    plt.close(fig)
    return True


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="auto")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/leading_bubble"))
    ap.add_argument("--only", default=",".join(VARIANTS), help="comma-separated keys: " + ", ".join(VARIANTS))
    ap.add_argument("--end-time", type=float, default=END_TIME)
    ap.add_argument("--keep-h5", action="store_true")
    ap.add_argument("--rerun", action="store_true", help="run again the variants already in --out")
    ap.add_argument("--scale", type=float, default=1.0,
                    help="multiply every run's cells per diameter (20, 30, 40) by this (a cheap look: 0.5)")
    args = ap.parse_args()

    import logging
    import warp as wp
    wp.config.quiet = True
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from warpvofdp.drivers.run import load_case, run_case
    from warpvofdp.analysis.bubble_series import time_average
    from warpvofdp.drivers.study import richardson_extrapolation
    coalescence = load_case(ROOT / COAL)

    keys = [k.strip() for k in args.only.split(",") if k.strip()]
    unknown = [k for k in keys if k not in VARIANTS]
    if unknown:
        ap.error(f"--only: unknown {unknown}; known: {list(VARIANTS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    volume = math.pi * 0.01**3 / 6.0
    results = {}
    for key in keys:
        what, case, overrides = VARIANTS[key]
        folder = args.out / key
        done = folder / "result.json"
        if done.exists() and not args.rerun:
            results[key] = json.loads(done.read_text())
            if results[key].get("scale") == args.scale and results[key].get("end_time") == args.end_time:
                print(f"{key}: reused {done}", flush=True)
                continue
        t0 = time.perf_counter()
        if case == COAL:
            overrides = {"layout": "leading", **overrides}
        resolution = max(2, round(int(overrides.get("resolution", "20")) * args.scale))
        summary = run_case(str(ROOT / case), {**overrides, "resolution": str(resolution), "field_interval": "0"},
                           folder, device=args.device,
                           end_time=args.end_time, rrd=False, overwrite=True)
        wall = time.perf_counter() - t0
        h5 = next(folder.glob("*.h5"))
        history = history_from_h5(h5)
        initial = len(history[0]["id"]) if history else 0
        m = coalescence.analyse(history, volume, initial)
        lead = history[0]["id"][int(np.argmax(history[0]["z"]))]
        t = np.array([float(tb["time"][0]) for tb in history if np.any(tb["id"] == lead)])
        re = np.array([float(tb["reynolds"][tb["id"] == lead][0]) for tb in history if np.any(tb["id"] == lead)])
        bins = [time_average(t, re, b, b + 0.01) for b in BINS]
        rows = np.column_stack([t, re])
        np.savetxt(args.out / f"{key}.csv", rows, delimiter=",", header="time,reynolds_leading", comments="")
        if not args.keep_h5:
            h5.unlink()
        results[key] = {"what": what, "case": case, "overrides": overrides, "resolution": resolution, "cells": summary.get("cells"),
                        "grid": summary.get("grid"), "steps": summary.get("steps"), "wall_s": wall,
                        "pressure_iterations": summary.get("mean_pressure_iterations"), "device": summary.get("device"),
                        "device_name": wp.get_device(summary.get("device")).name,
                        "leading_reynolds": m.get("leading_reynolds"), "window": [m.get("leading_window_start"),
                                                                                  m.get("leading_window_end")],
                        "merge_time": m.get("merge_time"), "bins": dict(zip(map(float, BINS), bins))}
        results[key].update(scale=args.scale, end_time=args.end_time)
        done.write_text(json.dumps(results[key], indent=1, default=str))
        print(f"{key}: Re = {m.get('leading_reynolds'):.3f} ({what}), {wall:.0f} s", flush=True)

    estimates = {}
    for name, seq in SEQUENCES.items():
        if all(k in results for _, k in seq):
            estimates[name] = richardson_extrapolation([results[k]["resolution"] for _, k in seq],
                                         [results[k]["leading_reynolds"] for _, k in seq])
    (args.out / "leading_bubble.json").write_text(json.dumps({"runs": results, "richardson": estimates},
                                                             indent=1, default=str))
    lines = ["# Leading bubble of the coalescence case: Re against the set-up", "",
             f"Re = rho_l U d_e / mu_l of the leading bubble, time-weighted over 0.05-0.10 s (the case's "
             f"metric); the paper: {PAPER_RE:g} (experiment 43, Grace 50).  Device: "
             f"{', '.join(sorted({r.get('device_name', r['device']) for r in results.values()}))}.", "",
             "| run | what changes | Re | vs 40 | Re in 10 ms bins from " + f"{BINS[0]:g} s | steps | wall |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for key, r in results.items():
        re = r["leading_reynolds"]
        bins = " ".join(f"{v:.1f}" for v in r["bins"].values())
        lines.append(f"| {key} | {r['what']} | {re:.2f} | {100 * (re / PAPER_RE - 1):+.1f} % | {bins} | "
                     f"{r['steps']} | {r['wall_s']:.0f} s |")
    for name, e in estimates.items():
        grids = "/".join(str(results[k]["resolution"]) for _, k in SEQUENCES[name])
        if math.isfinite(e["p"]):
            lines += ["", f"Richardson ({name}, {grids} cells/d): p = {e['p']:.2f}, Re_inf = {e['q_inf']:.2f} "
                          f"({100 * (e['q_inf'] / PAPER_RE - 1):+.1f} % vs 40)"]
        else:
            lines += ["", f"Richardson ({name}, {grids} cells/d): {e.get('note')}"]
    if _plot(args.out, results):
        lines += ["", "![Re of the leading bubble against time](leading_bubble.png)"]
    (args.out / "leading_bubble.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
