"""python -m warpvofdp bench: the step of a scene timed and broken down by stage, on the CPU at a
small size (the figures themselves are the GPU's business; here: that they are there and add up)."""
import json
import subprocess
import sys


def test_bench_of_the_swarm_writes_its_table_and_figures(tmp_path):
    out = tmp_path / "bench.json"
    r = subprocess.run([sys.executable, "-m", "warpvofdp", "bench", "--grid", "8", "--set", "bubbles=2",
                        "--set", "particles=40", "--device", "cpu", "--warmup", "1", "--steps", "2", "--profile", "1",
                        "--json", str(out), "--quiet"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "cell-steps/s" in r.stdout and "launches per step" in r.stdout
    result = json.loads(out.read_text())["results"][0]
    assert result["grid"] == [8, 8, 8] and result["particles"] == 40 and result["device_name"] == "CPU"
    stages = {s["stage"]: s for s in result["stages"]}
    assert set(stages) == {"vof", "surface_tension", "particles", "coupling", "flow", "loop"}
    assert result["launches_per_step"] == sum(s["launches"] for s in stages.values()) > 0
    assert abs(sum(s["share"] for s in stages.values()) - 1.0) < 0.05   # the parts make up the eager step
    assert result["ms_per_step"] > 0 and result["cell_steps_per_s"] > 0 and result["particle_steps_per_s"] > 0
    assert result["pressure_iterations"] >= 1 and result["bytes_per_cell_step"] > 0
