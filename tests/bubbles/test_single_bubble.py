"""The main job, cases/single_bubble.py, through the command line: the outputs a user opens
(HDF5 with F snapshots and the per-bubble series, XDMF with F, Rerun with the interface
points, summary.json with the metrics), its derived numbers, and the issue's acceptance
command."""
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np
import pytest

from warpvofdp.scene.params import resolve
from warpvofdp.drivers.run import load_case

ROOT = Path(__file__).resolve().parents[2]
CASE = ROOT / "cases" / "single_bubble.py"


def cli(*args):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, "-m", "warpvofdp", str(CASE), *args], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=900)


def test_paper_numbers_are_derived():
    """Table 3 case a: Eo = 38.8 and M = 9.71e-4 (eqs 19-20, as the paper states them), 40 x 40 x
    100 cells at the default 20 cells per diameter, an adaptive dt capped by the capillary limit
    sqrt(1010 * 1e-9 / (4 pi 0.1)) = 8.97e-4 s, the paper's dt = 1e-4 s accepted under it;
    cells scale with the width."""
    case = load_case(CASE)
    p = resolve(case.PARAMETERS, {})
    groups = case.dimensionless(p)
    assert groups["eotvos"] == pytest.approx(38.8, abs=0.05) and groups["morton"] == pytest.approx(9.71e-4, rel=1e-3)
    scene = case.build(p)
    assert scene.domain.cells == (40, 40, 100) and scene.time.dt is None
    assert scene.capillary_dt_limit() == pytest.approx(math.sqrt(1010 * 1e-9 / (4 * math.pi * 0.1)), rel=1e-12)
    assert scene.time.dt_max == pytest.approx(scene.capillary_dt_limit())
    wide = case.build(resolve(case.PARAMETERS, {"width": "0.06", "resolution": "10"}))
    assert wide.domain.cells == (30, 30, 50)
    assert case.build(resolve(case.PARAMETERS, {"dt": "1e-4"})).time.dt == 1e-4


def test_terminal_window_is_the_papers_or_the_last_third():
    case = load_case(CASE)
    assert case.terminal_window(np.array([0.1, 0.2, 0.3])) == (0.15, 0.25)
    assert case.terminal_window(np.array([0.01, 0.03, 0.06])) == pytest.approx((0.04, 0.06))


def check_outputs(out: Path, snapshots: int):
    summary = json.loads((out / "summary.json").read_text())
    m = summary["metrics"]
    for key in ("reynolds", "reynolds_error", "rise_velocity", "gas_volume_drift", "eotvos", "morton",
                "aspect_ratio"):
        assert key in m and math.isfinite(m[key]), key
    assert m["reynolds"] > 0 and abs(m["gas_volume_drift"]) < 1e-5
    with h5py.File(out / "single_bubble.h5") as f:
        assert len(f["fields/times"]) == snapshots
        F = f["fields"][sorted(k for k in f["fields"] if k != "times")[-1]]["liquid_fraction"][()]
        assert F.min() < 0.5 < F.max() and F.min() >= -1e-6 and F.max() <= 1 + 1e-6
        ids, z = f["bubbles/id"][()], f["bubbles/z"][()]
        assert len(ids) == len(f["bubble_counts/count"]) and np.all(ids == 0)
        assert z[-1] > z[0]  # it rose
    assert "liquid_fraction" in (out / "single_bubble.xdmf").read_text()
    from rerun.chunk import RrdReader
    rows = {}
    for chunk in RrdReader(out / "single_bubble.rrd").stream().to_chunks():
        if not chunk.is_static:
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    assert rows.get("/interface", 0) == snapshots
    assert any(path.endswith("bubbles/rise_velocity/0") for path in rows), sorted(rows)


def test_acceptance_command_writes_everything_a_user_opens(tmp_path):
    """The issue's acceptance command, as a user types it: resolution 10 (20 x 20 x 50), 0.05 s
    (56 adaptive steps, ~10 s).  Exit 0; the HDF5 file holds F snapshots and one bubble row per
    sync; the XDMF names F; the .rrd has interface points at each snapshot and the bubble's
    series; summary.json has the issue's metrics."""
    out = tmp_path / "X"
    proc = cli("--set", "resolution=10", "--end-time", "0.05", "--out", str(out), "--device", "cpu")
    assert proc.returncode == 0, proc.stderr
    check_outputs(out, snapshots=2)


def test_time_average_weights_by_time_not_by_row():
    """Syncs crowd before each snapshot (single steps): the average is the trapezoidal one over
    the window, so ten rows packed at the end weigh what their span weighs.  y = t on
    [0, 1]: exactly 0.5 whatever the sampling; a plain row mean gives 0.81 here."""
    from warpvofdp.analysis.bubble_series import time_average
    t = np.concatenate([np.linspace(0.0, 0.9, 4), np.linspace(0.91, 1.0, 10)])
    assert time_average(t, t, 0.0, 1.0) == pytest.approx(0.5, rel=1e-12)
    assert np.mean(t) > 0.6
    assert math.isnan(time_average(t, t, 0.455, 0.456))  # no sample inside
