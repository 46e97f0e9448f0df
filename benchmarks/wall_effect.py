"""How much do the column's walls slow the single bubble?  Re against the column width.

The paper computes Re = 46 for its case a (d = 0.02 m, Eo = 38.8, M = 9.71e-4) in a column two
diameters wide and attributes the gap to Grace's ~60 to "the relatively small lateral size of the
container".  This script runs ``cases/single_bubble.py`` in square free-slip columns of several
``--widths`` (cells follow the width at the case's ``resolution``), all of one ``--height``
(taller than the paper's 0.10 m by default, so that the faster bubbles of the wide columns stay
clear of the top wall over the averaging window), and reports the case's own metric
``reynolds`` (time-weighted over 0.15-0.25 s) against D/d, plus the paper's own column (0.04 x
0.10 m) as the first row unless ``--no-paper-column``.  ``--set`` goes to every run (another
bubble: ``--set diameter=0.01 --set sigma=... --end-time 0.12``; the window is then the last
third of the run, as the case says).

Writes ``--out/wall_effect.md`` and ``.json``; each run in ``--out/w<width>/`` (its HDF5 file is
removed).  A run whose ``result.json`` is there is reused (split a long set over calls).

    python benchmarks/wall_effect.py --device cuda --out out/wall       # D/d = 2, 4, 6, 8: ~3 min on a GPU
"""
from __future__ import annotations

import argparse
import json
import pathlib
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]    # the repository (cases/)

GRACE_RE = 60.0     # the paper's reading of Grace's diagram for case a
PAPER_RE = 46.0     # the paper's result in the 0.04 m column


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="auto")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/wall_effect"))
    ap.add_argument("--widths", type=float, nargs="+", default=[0.04, 0.08, 0.12, 0.16], help="column widths [m]")
    ap.add_argument("--height", type=float, default=0.16, help="column height of the width series [m]")
    ap.add_argument("--no-paper-column", action="store_true", help="leave out the 0.04 x 0.10 m run")
    ap.add_argument("--end-time", type=float, default=None, help="[s] (the case's 0.3 s by default)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a parameter of every run")
    args = ap.parse_args()

    import logging
    import warp as wp
    wp.config.quiet = True
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from warpvofdp.drivers.run import run_case

    common = dict(s.split("=", 1) for s in args.set)
    columns = [] if args.no_paper_column else [(0.04, 0.10)]
    columns += [(w, args.height) for w in args.widths]
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for width, height in columns:
        folder = args.out / f"w{width:g}_h{height:g}"
        overrides = {**common, "width": repr(width), "height": repr(height), "field_interval": "0"}
        done = folder / "result.json"
        if done.exists():
            row = json.loads(done.read_text())
            if row.get("overrides") == overrides and row.get("end_time") == args.end_time:
                rows.append(row)
                print(f"{folder.name}: reused", flush=True)
                continue
        t0 = time.perf_counter()
        summary = run_case(str(ROOT / "cases" / "single_bubble.py"), overrides, folder, device=args.device,
                           end_time=args.end_time, rrd=False, overwrite=True)
        wall = time.perf_counter() - t0
        for h5 in folder.glob("*.h5"):
            h5.unlink()
        m = summary["metrics"]
        diameter = summary["parameters"]["diameter"]
        row = {"width": width, "height": height, "width_over_d": width / diameter, "grid": summary["grid"],
               "reynolds": m.get("reynolds"), "window": [m.get("reynolds_window_start"), m.get("reynolds_window_end")],
               "aspect_ratio": m.get("aspect_ratio"), "final_height": m.get("final_height"),
               "bubble_count": m.get("bubble_count"), "gas_volume_drift": m.get("gas_volume_drift"),
               "eotvos": m.get("eotvos"), "morton": m.get("morton"), "steps": summary["steps"], "wall_s": wall,
               "device": summary["device"], "device_name": wp.get_device(summary["device"]).name,
               "overrides": overrides, "end_time": args.end_time}
        done.write_text(json.dumps(row, indent=1))
        rows.append(row)
        print(f"{folder.name}: Re = {row['reynolds']:.2f}, {wall:.0f} s", flush=True)

    (args.out / "wall_effect.json").write_text(json.dumps(rows, indent=1))
    first = rows[0] if rows else {}
    # the paper's and Grace's values belong to case a; another bubble (fluids or size set) has its own
    physics = {"diameter", "sigma", "mu_liquid", "mu_gas", "rho_liquid", "rho_gas", "gravity"}
    references = ("" if physics & set(common) else
                  f"Paper (0.04 x 0.10 m): {PAPER_RE:g}; Grace's diagram (unbounded): ~{GRACE_RE:g}.  ")
    lines = ["# Single bubble: Re against the column width", "",
             f"`cases/single_bubble.py`{' with ' + ', '.join(f'{k} = {v}' for k, v in common.items()) if common else ''}"
             f"; Eo = {first.get('eotvos', float('nan')):.3g}, M = {first.get('morton', float('nan')):.3g}; Re = rho_l "
             f"U d_e / mu_l time-weighted over the window shown (the case's metric).  {references}Device: "
             f"{', '.join(sorted({r['device_name'] for r in rows}))}.", "",
             "| column W x H [m] | D/d | grid | Re | window [s] | aspect ratio | final height [m] | steps | wall |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['width']:g} x {r['height']:g} | {r['width_over_d']:.3g} | {' x '.join(map(str, r['grid']))} "
                     f"| {r['reynolds']:.2f} | {r['window'][0]:.3g}-{r['window'][1]:.3g} | {r['aspect_ratio']:.3f} "
                     f"| {r['final_height']:.4f} | {r['steps']} | {r['wall_s']:.0f} s |")
    (args.out / "wall_effect.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
