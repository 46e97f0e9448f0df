"""Resolution study driver, with a fake run_case (no solver needed)."""
from __future__ import annotations

import csv
import importlib.util
import json
import math
import sys
import types

import pytest

from warpvofdp.drivers.study import observed_orders, richardson_extrapolation, run_study

HAVE_MPL = importlib.util.find_spec("matplotlib") is not None
RES = [8, 16, 32, 64]


class FakeRunCase:
    """e = C r^-2 (two metrics), e = r^-1 (one), wall time ∝ r^4."""

    def __init__(self):
        self.calls = []

    def __call__(self, case_path, *, overrides, out_dir, device, end_time, rrd, overwrite=False):
        self.calls.append(
            dict(case_path=case_path, overrides=overrides, out_dir=out_dir,
                 device=device, end_time=end_time, rrd=rrd)
        )
        r = int(overrides["resolution"])
        metrics = {
            "velocity_l2_error": 3.0 * r**-2.0,
            "velocity_max_error": 0.7 * r**-2.0,
            "pressure_drop_error": r**-1.0,
            "pressure_gradient": 71135.0,  # not an error: no order
        }
        if r == 16:
            metrics["late_metric"] = 1.0  # only one run reports it
        return {
            "case": "square_duct", "device": device, "precision": "float64",
            "cells": r**3, "steps": 10 * r, "wall_time_s": 1e-4 * r**4,
            "metrics": metrics,
        }


@pytest.fixture
def study(tmp_path):
    fake = FakeRunCase()
    overrides = {"mu": "1.0"}
    rows = run_study(
        "cases/square_duct.toml", [32, 8, 64, 16], tmp_path / "study",
        device="cpu", overrides=overrides, end_time=0.5, rrd=True, run_case=fake,
    )
    return rows, fake, tmp_path / "study", overrides


def test_calls_and_return(study):
    rows, fake, out, overrides = study
    assert [c["overrides"]["resolution"] for c in fake.calls] == ["8", "16", "32", "64"]
    for c, r in zip(fake.calls, RES):
        assert c["case_path"] == "cases/square_duct.toml"
        assert c["overrides"] == {"mu": "1.0", "resolution": str(r)}
        assert c["out_dir"] == out / f"res{r}"
        assert (c["device"], c["end_time"], c["rrd"]) == ("cpu", 0.5, True)
    assert overrides == {"mu": "1.0"}  # caller's dict untouched
    assert [row["resolution"] for row in rows] == RES
    assert rows[0]["cells"] == 512 and rows[0]["case"] == "square_duct"


def test_csv(study):
    _, _, out, _ = study
    with open(out / "study.csv", newline="") as fh:
        table = list(csv.reader(fh))
    metrics = sorted(["velocity_l2_error", "velocity_max_error", "pressure_drop_error",
                      "pressure_gradient", "late_metric"])
    assert table[0] == ["resolution", "cells", "steps", "wall_time_s", "device_name", *metrics]
    assert len(table) == 1 + len(RES)
    for line, r in zip(table[1:], RES):
        row = dict(zip(table[0], line))
        assert int(row["resolution"]) == r
        assert int(row["cells"]) == r**3
        assert int(row["steps"]) == 10 * r
        assert float(row["wall_time_s"]) == 1e-4 * r**4  # repr round-trips exactly
        assert row["device_name"] == "cpu"   # the fake's summary has no machine record: its device
        assert float(row["velocity_l2_error"]) == 3.0 * r**-2.0
        assert row["late_metric"] == ("1.0" if r == 16 else "")


def test_orders(study):
    # Exact power laws: the only error is round-off in log() of O(1) numbers,
    # ~1e-16 relative, divided by log(2) = 0.69 or by sum (log r - mean)^2
    # = 2.4: far below 1e-9.
    _, _, out, _ = study
    orders = json.loads((out / "study_orders.json").read_text())
    assert set(orders) == {"velocity_l2_error", "velocity_max_error", "pressure_drop_error"}
    for name, p in [("velocity_l2_error", 2.0), ("velocity_max_error", 2.0),
                    ("pressure_drop_error", 1.0)]:
        assert abs(orders[name]["fit"] - p) < 1e-9
        assert len(orders[name]["pairwise"]) == len(RES) - 1
        assert all(abs(q - p) < 1e-9 for q in orders[name]["pairwise"])


@pytest.mark.skipif(not HAVE_MPL, reason="matplotlib not installed")
def test_png(study):
    _, _, out, _ = study
    png = out / "study.png"
    assert png.exists() and png.stat().st_size > 1000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*tmp*"))  # no temporaries left


def test_png_skipped_without_matplotlib(tmp_path, monkeypatch, caplog):
    # A None entry in sys.modules makes `import matplotlib...` raise ImportError.
    for mod in ("matplotlib", "matplotlib.figure", "matplotlib.backends.backend_agg"):
        monkeypatch.setitem(sys.modules, mod, None)
    with caplog.at_level("WARNING", logger="warpvofdp.drivers.study"):
        run_study("c", [4, 8], tmp_path, run_case=FakeRunCase())
    assert not (tmp_path / "study.png").exists()
    assert (tmp_path / "study.csv").exists()
    assert "matplotlib" in caplog.text


def test_orders_logged(tmp_path, caplog):
    with caplog.at_level("INFO", logger="warpvofdp.drivers.study"):
        run_study("c", [4, 8], tmp_path, run_case=FakeRunCase())
    assert "observed order of velocity_l2_error" in caplog.text


def test_default_run_case_is_imported_lazily(tmp_path, monkeypatch):
    fake = FakeRunCase()
    mod = types.ModuleType("warpvofdp.drivers.run")
    mod.run_case = fake
    monkeypatch.setitem(sys.modules, "warpvofdp.drivers.run", mod)
    run_study("c", [4], tmp_path, overrides=None)
    assert fake.calls[0]["overrides"] == {"resolution": "4"}
    assert fake.calls[0]["device"] == "auto"
    orders = json.loads((tmp_path / "study_orders.json").read_text())
    assert orders["velocity_l2_error"] == {"pairwise": [], "fit": None}


def test_observed_orders_missing_values():
    od = observed_orders([10, 20, 40], [1e-2, None, 1e-2 / 16])
    assert math.isnan(od["pairwise"][0]) and math.isnan(od["pairwise"][1])
    assert abs(od["fit"] - 2.0) < 1e-12
    od = observed_orders([10, 20], [0.0, 1e-3])  # non-positive: no log
    assert math.isnan(od["pairwise"][0]) and math.isnan(od["fit"])
    with pytest.raises(ValueError):
        observed_orders([1, 2], [1.0])


def test_richardson_extrapolation_recovers_a_manufactured_sequence():
    # q(h) = 45.5 + 80 h^1.5 on unequal refinements (20, 30, 40): exact up to the bisection
    # (200 halvings of [0.05, 8]: p to round-off) and float round-off in q
    res = [20, 30, 40]
    q = [45.5 + 80.0 * (1.0 / r) ** 1.5 for r in res]
    e = richardson_extrapolation(res, q)
    assert abs(e["p"] - 1.5) < 1e-9 and abs(e["q_inf"] - 45.5) < 1e-9 and abs(e["C"] - 80.0) < 1e-6
    # converging from below (C < 0) and a second order
    q = [2.0 - 3.0 * (1.0 / r) ** 2 for r in (10, 20, 40)]
    e = richardson_extrapolation([10, 20, 40], q)
    assert abs(e["p"] - 2.0) < 1e-9 and abs(e["q_inf"] - 2.0) < 1e-12
    # oscillating differences: no estimate
    e = richardson_extrapolation([10, 20, 40], [1.0, 0.9, 0.95])
    assert math.isnan(e["p"]) and math.isnan(e["q_inf"]) and e["note"] == "not monotone"
    with pytest.raises(ValueError):
        richardson_extrapolation([10, 20], [1.0, 0.9])
    with pytest.raises(ValueError):
        richardson_extrapolation([10, 40, 20], [1.0, 0.9, 0.8])


@pytest.mark.parametrize("bad", [[], [8, 8], [0, 8], [8.5]])
def test_bad_resolutions(tmp_path, bad):
    fake = FakeRunCase()
    with pytest.raises(ValueError):
        run_study("c", bad, tmp_path / "s", run_case=fake)
    assert fake.calls == [] and not (tmp_path / "s").exists()


def test_csv_valid_after_failed_run(tmp_path):
    fake = FakeRunCase()

    def flaky(case_path, **kw):
        if kw["overrides"]["resolution"] == "16":
            raise RuntimeError("solver blew up")
        return fake(case_path, **kw)

    with pytest.raises(RuntimeError):
        run_study("c", [8, 16], tmp_path, run_case=flaky)
    with open(tmp_path / "study.csv", newline="") as fh:
        table = list(csv.reader(fh))
    assert len(table) == 2 and table[1][0] == "8"
    assert not (tmp_path / "study_orders.json").exists()
