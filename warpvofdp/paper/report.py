"""The report of ``python -m warpvofdp paper``: tables, figures and CSVs from the run folders.

Reads only what :func:`warpvofdp.paper.runs.export` keeps of each run (``summary.json``,
``drift.csv``, ``bubble.csv``), so a report can be made from the union of several
invocations, on any machine (:func:`write_report`).
"""
from __future__ import annotations

import json
import math
import pathlib
from dataclasses import dataclass

import numpy as np

from warpvofdp.output.hdf5 import atomic_write_text, read_summary
from warpvofdp.paper.table import (COALESCENCE_KEYS, PAPER_RE_LEADING, PAPER_RE_SINGLE, PAPER_XD_F, SINGLE_KEYS, XD_TIME, PaperRun,
                    read_csv, write_csv)
from warpvofdp.paper.suspension import value_at


@dataclass
class RunResult:
    """What the report reads of one run folder (summary.json, drift.csv, bubble.csv)."""

    run: PaperRun
    summary: dict
    drift: dict
    bubble: dict

    @property
    def metrics(self) -> dict:
        return self.summary.get("metrics", {})

    @property
    def particles(self) -> int:
        return int(self.summary.get("parameters", {}).get("particles", 0))

    @property
    def solids_fraction(self) -> float:
        return float(self.metrics.get("solids_fraction", 0.0))

    @property
    def reynolds(self) -> float:
        key = "reynolds" if self.run.group == "single" else "leading_reynolds"
        return float(self.metrics.get(key, math.nan))

    def xd_at(self, t: float) -> float:
        return value_at(self.drift.get("time", []), self.drift.get("drift_volume", []), t)

    @property
    def end_time(self) -> float:
        return float(self.summary.get("end_time", math.nan))


def load_results(out: pathlib.Path, runs: list[PaperRun]) -> dict[str, RunResult]:
    """The completed runs of ``runs`` found under ``out/runs``."""
    found = {}
    for run in runs:
        folder = out / "runs" / run.key
        try:
            summary = read_summary(folder / "summary.json")
            if not summary.get("completed"):
                continue
            found[run.key] = RunResult(run, summary, read_csv(folder / "drift.csv"), read_csv(folder / "bubble.csv"))
        except (OSError, json.JSONDecodeError):
            continue
    return found


def _f(x, digits=3) -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(x):
        return "–"
    return f"{x:.{digits}g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.2e}"


def _pct(ours: float, ref: float) -> str:
    if not (math.isfinite(ours) and math.isfinite(ref)) or ref == 0:
        return "–"
    return f"{100.0 * (ours / ref - 1.0):+.1f} %"


def _table(header, rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _device_wall(r: RunResult) -> tuple[str, str]:
    """The card (or CPU) the run's wall time belongs to, and the wall time."""
    s = r.summary
    device = s.get("device", "?")
    name = s.get("machine", {}).get("device_name")
    if name and name.lower() != "cpu":
        device = f"{device} ({name})"
    elif name:
        device = f"cpu ({s['machine'].get('cpu') or 'cpu'})"
    return device, f"{s.get('wall_time_s', math.nan):.1f} s"


def write_report(out: pathlib.Path, runs: list[PaperRun], quick: bool, command: str = "") -> pathlib.Path:
    """report.md, the figures and their CSVs in ``out`` from the completed runs (missing runs are
    listed as such).  Returns the report's path."""
    res = load_results(out, runs)
    single = [res[k] for k in SINGLE_KEYS if k in res]
    coal = [res[k] for k in COALESCENCE_KEYS if k in res]
    xd_time = XD_TIME
    figures = _figures(out, res, single, coal, xd_time)
    md = [f"# The paper's results: bubble-induced particle mixing ({'quick, coarse set' if quick else 'full set'})",
          "",
          "Deen, van Sint Annaland & Kuipers, *Direct numerical simulation of gas-liquid-solid flows* "
          "(\"Results\": Table 3, Figs 4-6, eq 22; Figs 7-9), reproduced by `warpvofdp`.",
          ""]
    made = (out / "commands.txt").read_text().splitlines() if (out / "commands.txt").is_file() else []
    if made:
        md += ["Runs made by:", ""] + [f"    {c}" for c in dict.fromkeys(made)] + [""]
    if command:
        md += [f"Report written by: `{command}`", ""]
    if quick:
        md += ["**Quick set**: every length of the grid and of the particles multiplied by s, N_p divided by s³, "
               "so that ε_s and d_p/Δx are the paper's, with an adaptive time step: s = 2 for the single bubble "
               "(10 cells per diameter, 800 µm), s = 2.5 for the coalescence cases (8 cells per diameter, 1 mm). "
               "A check of the pipeline and of trends, not a reproduction: compare numbers with the full set.", ""]
    missing = [r.key for r in runs if r.key not in res]
    if missing:
        md += [f"**Missing runs** (not completed in this folder): {', '.join(missing)}.", ""]
    md += ["## Runs", "", _runs_table(out, runs, res), ""]
    md += _reynolds_section(single, coal)
    md += _fig5_section(res.get("f"), xd_time)
    md += _fig6_section(single, xd_time)
    md += _fig9_section(coal)
    md += _differences_section(res, single, coal, xd_time, quick)
    if figures:
        md += ["## Figures", ""] + [f"![{name}]({name})" for name in figures] + [""]
    else:
        md += ["(No figures: matplotlib is not installed — `pip install \".[plot]\"`; the CSVs are written.)", ""]
    path = out / "report.md"
    atomic_write_text(path, "\n".join(md) + "\n")
    return path


def _runs_table(out: pathlib.Path, runs: list[PaperRun], res: dict[str, RunResult]) -> str:
    rows, csv_rows = [], []
    for run in runs:
        r = res.get(run.key)
        if r is None:
            rows.append((run.key, run.case, "–", "–", "–", "–", "–", "–", "missing", "–"))
            continue
        s, p = r.summary, r.summary.get("parameters", {})
        grid = " × ".join(str(c) for c in s.get("grid", []))
        dt = p.get("dt", "?")
        dt = "adaptive" if not dt else f"{float(dt):.3g} s"
        device, wall = _device_wall(r)
        rows.append((run.key, run.case, r.particles, _f(r.solids_fraction, 4), grid, dt, s.get("steps"),
                     _f(r.end_time), device, wall))
        csv_rows.append((run.key, run.case, r.particles, r.solids_fraction, grid, dt, s.get("steps"), r.end_time,
                         device, s.get("wall_time_s"), s.get("startup_s"), s.get("precision")))
    write_csv(out / "runs.csv", ("key", "case", "particles", "solids_fraction", "grid", "dt", "steps", "end_time",
                                  "device", "wall_time_s", "startup_s", "precision"), csv_rows)
    return _table(("run", "case", "N_p", "ε_s", "grid", "dt", "steps", "t_end [s]", "device", "wall time"), rows)


def _reynolds_section(single: list[RunResult], coal: list[RunResult]) -> list[str]:
    md = ["## Bubble Reynolds number against N_p (Table 3, eqs 19-21)", "",
          "Re = ρ_l U d_e / μ_l of the pure liquid, U the bubble's gas-volume-weighted rise velocity averaged "
          "over t = 0.15-0.25 s. The paper: Re = 46 in the pure liquid (Grace's diagram: 60, the narrow column "
          "lowers it) and \"the retarding effect of the particles on the rise velocity of the bubble is quite "
          "small\" (no numbers for b-f). Difference: against 46; Δ(a): against our case a.", ""]
    re_a = next((r.reynolds for r in single if r.run.key == "a"), math.nan)
    rows = []
    for r in single:
        device, wall = _device_wall(r)
        rows.append((r.run.key, r.particles, _f(r.solids_fraction, 4), "46" if r.run.key == "a" else "≈ 46 (small)",
                     _f(r.reynolds, 4), _pct(r.reynolds, PAPER_RE_SINGLE), _pct(r.reynolds, re_a), device, wall))
    md += [_table(("case", "N_p", "ε_s", "Re (paper)", "Re (ours)", "difference", "Δ(a)", "device", "wall time"), rows), ""]
    if coal:
        rows = []
        for r in coal:
            device, wall = _device_wall(r)
            rows.append((r.run.key, r.particles, "40 (computed)", _f(r.reynolds, 4),
                         _pct(r.reynolds, PAPER_RE_LEADING), _f(r.metrics.get("merge_time", math.nan)), device, wall))
        md += ["Leading bubble of the coalescence cases (Re over 0.05-0.10 s) and the time the two bubbles merged. "
               "The paper's computed 40 is quoted with its co-axial case 'in an initially quiescent suspension' "
               "(it does not say whether the number is from a run with particles; Grace's diagram: 50, "
               "experiment: 43):", "",
               _table(("case", "N_p", "Re (paper)", "Re (ours)", "difference", "merge [s]", "device", "wall time"),
                      rows), ""]
    return md


def _fig5_section(f: RunResult | None, xd_time: float) -> list[str]:
    md = ["## Drift volume of case f against time (Fig 5, eq 22)", ""]
    if f is None:
        return md + ["Case f is missing.", ""]
    times = [t for t in (0.05, 0.10, 0.15, 0.20, 0.25, 0.30) if t <= f.end_time + 1e-9] or [f.end_time]
    rows = [(f"{t:.2f}", "≈ 2" if abs(t - xd_time) < 1e-9 else "", _f(f.xd_at(t)),
             _pct(f.xd_at(t), PAPER_XD_F) if abs(t - xd_time) < 1e-9 else "") for t in times]
    device, wall = _device_wall(f)
    md += [f"X_d = N_d V_s / (N_p V_b), N_p = {f.particles}, ε_s = {_f(f.solids_fraction, 4)}; the paper: X_d "
           "\"increases steadily and reaches quite high values (corresponding to twice the bubble volume)\" at "
           f"0.3 s (read from the text: ≈ 2). Device {device}, wall time {wall}.", "",
           _table(("t [s]", "X_d (paper)", "X_d (ours)", "difference"), rows), ""]
    return md


def _fig6_section(single: list[RunResult], xd_time: float) -> list[str]:
    md = ["## Drift volume at 0.3 s against the solids fraction (Fig 6, cases b-f)", ""]
    rows = [r for r in single if r.run.key != "a"]
    if not rows:
        return md + ["Cases b-f are missing.", ""]
    values = [r.xd_at(xd_time) for r in rows]
    table = []
    for r, x in zip(rows, values):
        device, wall = _device_wall(r)
        table.append((r.run.key, r.particles, _f(r.solids_fraction, 4), "decreasing with ε_s", _f(x),
                      _pct(x, PAPER_XD_F) if r.run.key == "f" else "", device, wall))
    finite = [x for x in values if math.isfinite(x)]
    trend = "–"
    if len(finite) >= 2:
        slope = np.polyfit([r.solids_fraction for r, x in zip(rows, values) if math.isfinite(x)], finite, 1)[0]
        monotone = all(b <= a for a, b in zip(finite, finite[1:]))
        trend = (f"least-squares slope dX_d/dε_s = {slope:.3g}; "
                 f"{'decreasing monotonically' if monotone else 'not monotone'} over b-f")
    md += ["The paper: \"the bubble becomes less effective with respect to the vertical particle transport with "
           "increasing solids volume fraction\" (Fig 6; no values in the text; case f ≈ 2 from Fig 5).", "",
           _table(("case", "N_p", "ε_s", "X_d(0.3 s) (paper)", "X_d(0.3 s) (ours)", "vs 2 (f)", "device",
                   "wall time"), table), "", f"Trend: {trend}.", ""]
    return md


def _fig9_section(coal: list[RunResult]) -> list[str]:
    md = ["## Coalescence in a suspension: drift volume against time (Fig 9)", ""]
    if not coal:
        return md + ["The coalescence runs are missing.", ""]
    end = min(r.end_time for r in coal)
    times = [t for t in (0.05, 0.10, 0.15, 0.20) if t <= end + 1e-9] or [end]
    header = ("t [s]",) + tuple(f"X_d {r.run.key}" for r in coal) + ("largest (ours)",)
    rows = []
    for t in times:
        vals = [r.xd_at(t) for r in coal]
        best = coal[int(np.nanargmax(vals))].run.key if any(math.isfinite(v) and v > 0 for v in vals) else "–"
        rows.append((f"{t:.2f}",) + tuple(_f(v) for v in vals) + (best,))
    r0 = coal[0]
    md += [f"N_p = {r0.particles} over the bottom {r0.summary.get('parameters', {}).get('suspension_height', '?')} m "
           f"(ε_s = {_f(r0.solids_fraction, 4)}; the paper gives no N_p for these cases: ours is case f's ε_s), "
           "the same for the three; V_b = the volume of one bubble (d = 0.010 m). The paper: \"the case with "
           "co-axial bubble coalescence leads to the most pronounced vertical particle transport\".", "",
           _table(header, rows), ""]
    return md


def _settling_velocity(r: RunResult) -> float:
    """Stokes settling velocity (rho_p - rho_l) g d^2 / (18 mu_l) [m/s] of the run's particles."""
    p = r.summary.get("parameters", {})
    try:
        rho_l = float(p.get("rho_liquid", 1000.0))
        mu = float(p.get("mu_liquid", r.metrics.get("mu_liquid", 0.1)))
        return (float(p["particle_density"]) - rho_l) * float(p.get("gravity", 9.81)) * float(
            p["particle_diameter"]) ** 2 / (18.0 * mu)
    except (KeyError, TypeError, ValueError):
        return math.nan


def _differences_section(res, single, coal, xd_time, quick) -> list[str]:
    md = ["## Differences from the paper and what we believe causes them", ""]
    a = res.get("a")
    if a is not None:
        md.append(f"- **Re of the pure-liquid bubble (case a)**: {_f(a.reynolds, 4)} against 46 "
                  f"({_pct(a.reynolds, PAPER_RE_SINGLE)}): the single-bubble case's own result (CSF surface "
                  "tension" + ("" if quick else ", the paper's grid and dt") + "; README, single bubble)."
                  + (" The quick set has half the paper's resolution (10 cells per diameter) and an adaptive dt."
                     if quick else ""))
    with_p = [r for r in single if r.run.key != "a" and math.isfinite(r.reynolds)]
    if a is not None and with_p:
        change = [100.0 * (r.reynolds / a.reynolds - 1.0) for r in with_p]
        load = [r.xd_at(xd_time) * r.solids_fraction * (float(r.summary.get("parameters", {}).get(
            "particle_density", 3000.0)) / 1000.0 - 1.0) for r in with_p]
        md.append(f"- **Re with particles (b-f)**, against our case a: "
                  f"{', '.join(f'{r.run.key} {c:+.1f} %' for r, c in zip(with_p, change))}. The paper: a 'quite "
                  "small' retardation, no numbers. The bubble leaves the 0.04 m layer before the Re window "
                  "(0.15-0.25 s) and rises with the particles it has drawn into its wake; their submerged weight "
                  "against the bubble's buoyancy, X_d ε_s (ρ_p - ρ_l)/ρ_l, is "
                  f"{', '.join(f'{r.run.key} {100 * l:.0f} %' for r, l in zip(with_p, load) if math.isfinite(l))} "
                  "at 0.3 s, which is what we believe slows it, more with ε_s.")
    f = res.get("f")
    if f is not None:
        x = f.xd_at(xd_time)
        vs = _settling_velocity(f)
        md.append(f"- **X_d of case f at 0.3 s**: {_f(x)} against ≈ 2 ({_pct(x, PAPER_XD_F)}); the paper's value is "
                  "read from its text ('twice the bubble volume'), not from a table. The particles settle at "
                  f"{1e3 * vs:.2g} mm/s (Stokes) against a bubble rising at ~0.2 m/s and relax in < 1 ms, so "
                  "they follow the liquid: X_d is nearly the liquid's drift volume across the top of the layer "
                  "(Darwin's drift, 0.5 V_b for a sphere in potential flow, plus the wake's), set by the "
                  "bubble's rise velocity, shape and wake. So the Re difference above, and the wake's "
                  "resolution, act on it directly; the point-particle model's own error (its self-disturbance "
                  "at d_p/Δx = 0.4) only changes a slip that is small here.")
    rows = [r for r in single if r.run.key != "a"]
    vals = [r.xd_at(xd_time) for r in rows]
    finite = [v for v in vals if math.isfinite(v)]
    if len(finite) >= 2:
        monotone = all(b <= a_ for a_, b in zip(finite, finite[1:]))
        slope = np.polyfit([r.solids_fraction for r, v in zip(rows, vals) if math.isfinite(v)], finite, 1)[0]
        md.append(f"- **Trend with ε_s (Fig 6)**: X_d(0.3 s) = "
                  f"{', '.join(f'{r.run.key} {_f(v)}' for r, v in zip(rows, vals))} (least-squares slope "
                  f"{slope:.3g} per unit ε_s): "
                  + ("decreasing, as in the paper." if monotone else
                     ("decreasing on the whole, as in the paper, but not monotone: neighbouring cases differ by "
                      "less than the spread from the random placement (README: seeds of case f)." if slope < 0 else
                      "not decreasing, unlike the paper.")))
    if coal:
        end = min(r.end_time for r in coal)
        vals = {r.run.key: r.xd_at(end) for r in coal}
        order = sorted(vals, key=lambda k: -vals[k] if math.isfinite(vals[k]) else math.inf)
        merged = {r.run.key: r.metrics.get("merge_time", math.nan) for r in coal if r.run.key != "leading"}
        md.append(f"- **Coalescence (Fig 9)** at t = {end:.2f} s: X_d {', '.join(f'{k} {_f(vals[k])}' for k in order)}. "
                  + ("Co-axial transports the most, as in the paper" if order and order[0] == "coaxial" else
                     f"{order[0]} transports the most, not co-axial as in the paper")
                  + f"; merge times {', '.join(f'{k} {_f(t)} s' for k, t in merged.items())} (the paper: co-axial "
                  "between its 0.10 and 0.15 s snapshots).")
        lead = vals.get("leading", math.nan)
        if math.isfinite(lead) and lead > 0:
            ratios = {k: vals[k] / lead for k in ("coaxial", "oblique") if k in vals and math.isfinite(vals[k])}
            md.append(f"  Against the leading bubble alone: {', '.join(f'{k} {q:.2f}×' for k, q in ratios.items())}: "
                      "the second bubble adds its own drift." + _coaxial_lead_sentence(coal, end))
    md += ["", "Interaction of particles and interface: through the fluid only, as in the paper (mixture "
           "properties at the particle, ε_f and the reaction force in the flow, F advected with the fluid "
           "fraction); no contact force between particles and the interface.", ""]
    return md


def _coaxial_lead_sentence(coal, end: float) -> str:
    """Over which part of the run the co-axial pair's X_d leads the oblique pair's (from the drift series)."""
    runs = {r.run.key: r for r in coal}
    if "coaxial" not in runs or "oblique" not in runs:
        return ""
    times = np.linspace(0.0, end, 401)[1:]
    diff = np.array([runs["coaxial"].xd_at(t) - runs["oblique"].xd_at(t) for t in times])
    ok = np.isfinite(diff)
    if not ok.any():
        return ""
    t_ok, d_ok = times[ok], diff[ok]
    lead = d_ok > 0
    if lead[-1]:
        behind = np.nonzero(~lead)[0]
        since = float(t_ok[behind[-1] + 1]) if behind.size else float(t_ok[0])
        return (f" The co-axial pair leads from t = {since:.3f} s to the end: rising in line and merging into one "
                "bubble of twice the volume, its trailing bubble's drift and the leading bubble's wake act on the "
                "same column of suspension.")
    if not lead.any():
        return " The co-axial pair never leads the oblique one."
    last = float(t_ok[np.nonzero(lead)[0][-1]])
    t_merge = {k: runs[k].metrics.get("merge_time", math.nan) for k in ("coaxial", "oblique")}
    return (f" The co-axial pair leads until t = {last:.3f} s; then the oblique pair overtakes it. The co-axial "
            f"pair has merged (at {_f(t_merge['coaxial'])} s) into one bubble that rises on the axis, while the "
            f"oblique pair rises as two bubbles over a wider part of the layer until it merges "
            f"(at {_f(t_merge['oblique'])} s); we believe this later, off-axis lift is what carries it past. "
            "The paper's Fig 9 ranks co-axial first over its whole run.")


def _figures(out: pathlib.Path, res: dict[str, RunResult], single, coal, xd_time) -> list[str]:
    """The figure CSVs (always) and PNGs (with matplotlib); returns the PNG names."""
    f = res.get("f")
    if f is not None:
        write_csv(out / "fig5_xd_case_f.csv", ("time", "drift_volume"),
                   zip(f.drift.get("time", []), f.drift.get("drift_volume", [])))
    rows = [r for r in single if r.run.key != "a"]
    write_csv(out / "fig6_xd_vs_solids.csv", ("case", "particles", "solids_fraction", "drift_volume_0.3s"),
               [(r.run.key, r.particles, r.solids_fraction, r.xd_at(xd_time)) for r in rows])
    write_csv(out / "reynolds_vs_particles.csv", ("case", "particles", "solids_fraction", "reynolds"),
               [(r.run.key, r.particles, r.solids_fraction, r.reynolds) for r in single])
    if coal:
        grid = np.unique(np.concatenate([r.drift.get("time", np.zeros(0)) for r in coal]))
        cols = [np.interp(grid, r.drift["time"], r.drift["drift_volume"], right=np.nan) for r in coal]
        write_csv(out / "fig9_xd_coalescence.csv", ("time",) + tuple(f"drift_volume_{r.run.key}" for r in coal),
                   zip(grid, *cols))
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    names = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(out / name, dpi=120)
        plt.close(fig)
        names.append(name)

    if f is not None:
        fig, ax = plt.subplots(figsize=(5, 3.6))
        ax.plot(f.drift["time"], f.drift["drift_volume"], label=f"ours, N_p = {f.particles}")
        ax.plot([xd_time], [PAPER_XD_F], "s", color="k", label="paper: ≈ 2 at 0.3 s (text)")
        ax.set(xlabel="t [s]", ylabel="X_d [-]", title="Fig 5: drift volume, case f")
        ax.legend()
        save(fig, "fig5_xd_case_f.png")
    if rows:
        fig, ax = plt.subplots(figsize=(5, 3.6))
        ax.plot([r.solids_fraction for r in rows], [r.xd_at(xd_time) for r in rows], "o-", label="ours")
        ax.plot([f.solids_fraction if f else 0.0525], [PAPER_XD_F], "s", color="k", label="paper, case f (text)")
        for r in rows:
            ax.annotate(r.run.key, (r.solids_fraction, r.xd_at(xd_time)), textcoords="offset points", xytext=(4, 4))
        ax.set(xlabel="ε_s [-]", ylabel="X_d(0.3 s) [-]", title="Fig 6: drift volume at 0.3 s")
        ax.legend()
        save(fig, "fig6_xd_vs_solids.png")
    if single:
        fig, ax = plt.subplots(figsize=(5, 3.6))
        ax.plot([r.particles for r in single], [r.reynolds for r in single], "o-", label="ours")
        ax.axhline(PAPER_RE_SINGLE, color="k", ls="--", label="paper: 46 (pure liquid)")
        ax.set(xlabel="N_p", ylabel="Re_b", title="Bubble Reynolds number against N_p")
        ax.legend()
        save(fig, "reynolds_vs_particles.png")
    if coal:
        fig, ax = plt.subplots(figsize=(5, 3.6))
        for r, mark in zip(coal, ("s-", "o-", "^-")):
            t, x = r.drift["time"], r.drift["drift_volume"]
            step = max(1, len(t) // 25)
            ax.plot(t, x, mark, markevery=step, label=r.run.key)
        ax.set(xlabel="t [s]", ylabel="X_d [-]", title="Fig 9: drift volume, coalescence")
        ax.legend()
        save(fig, "fig9_xd_coalescence.png")
    return names
