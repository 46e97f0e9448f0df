"""Every case in cases/ builds, validates and runs a few steps on the CPU."""
from pathlib import Path

import pytest

from warpvofdp.drivers.run import build_scene, load_case, run_case

CASES = sorted((Path(__file__).resolve().parents[2] / "cases").glob("*.py"))


def test_there_are_cases():
    assert CASES


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_case_smoke_runs(path, tmp_path):
    case = load_case(path)
    names = {p.name for p in case.PARAMETERS}
    overrides = {"resolution": "4"} if "resolution" in names else {}
    scene, _ = build_scene(case, overrides)
    end = min(scene.time.end_time, 3 * (scene.time.dt or scene.time.end_time / 50))
    summary = run_case(str(path), overrides, tmp_path, device="cpu", end_time=end, rrd=False)
    assert summary["steps"] >= 1 and summary["completed"]
    assert (tmp_path / f"{scene.name}.h5").is_file() and (tmp_path / "summary.json").is_file()
