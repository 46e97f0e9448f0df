"""A bubble released in the paper's suspension (cases/single_bubble.py with particles), a
coarse coupled run of a few steps on the CPU: everything coupled at once (VOF with the
fluid fraction, surface tension, particles with collisions, two-way coupling, drift zone)."""
from pathlib import Path

import numpy as np
import pytest

from warpvofdp.scene.particles import pairs_within
from warpvofdp.drivers.run import build_scene, load_case
from warpvofdp.simulation import Simulation

CASES = Path(__file__).resolve().parents[2] / "cases"
STEPS = 60


@pytest.fixture(scope="module")
def run():
    """16 x 16 x 40 cells (8 per bubble diameter), 4000 particles of 400 um in the bottom
    0.04 m, the paper's dt = 1e-4 s, 60 steps (6 ms: the bubble accelerates from rest)."""
    case = load_case(CASES / "single_bubble.py")
    scene, p = build_scene(case, {"resolution": "8", "particles": "4000", "particle_seed": "2",
                                  "dt": "1e-4", "field_interval": "0"})
    sim = Simulation(scene, "cpu")
    stage = {s.name: s for s in sim.stages}
    x0 = stage["particles"].host_state()["positions"]
    sim.capture()
    rows = []
    for _ in range(STEPS // 10):
        sim.advance(10)
        rows.append(sim.read_diagnostics())
    rows = np.concatenate(rows)
    return sim, stage, dict(zip(sim.diagnostic_names, rows.T)), x0, p


def test_stages_and_no_nan(run):
    sim, stage, d, _, _ = run
    assert [s.name for s in sim.stages] == ["vof", "surface_tension", "particles", "coupling", "drift", "flow"]
    assert all(np.all(np.isfinite(v)) for v in d.values())
    assert np.all(d["eps_floor_cells"] == 0)


def test_particles_kept_and_no_overlap(run):
    """Every particle still there, inside the box, and no overlap beyond the collision stage's
    tolerance (1e-10 of the contact distance) in any step, nor at the end."""
    sim, stage, d, x0, _ = run
    s = stage["particles"].host_state()
    x, r = s["positions"], 0.5 * s["diameters"]
    assert len(x) == len(x0) == 4000 and np.all(np.isfinite(x))
    lengths = np.array(sim.scene.domain.lengths)
    assert np.all(x - r[:, None] >= -1e-12) and np.all(x + r[:, None] <= lengths + 1e-12)
    assert d["particle_max_overlap"].max() <= 1e-10
    i, j, dist = pairs_within(x, x, 2 * r.max())
    keep = i < j
    assert np.all(dist[keep] >= (r[i] + r[j])[keep] * (1 - 1e-10))
    assert np.all(d["particle_skin_violations"] == 0) and np.all(d["particle_round_limit_hits"] == 0)


def test_gas_volume_of_the_fluid_conserved(run):
    """The gas volume of the fluid, sum e (1 - F) V, from the first step on (the first step
    takes the particles' volume mapped into the bubble's cells at t = 0 off the placed
    sphere's volume): it may change only by what was clipped and by the continuity residual
    the projection leaves in the gas cells, each step at most (gas cells) x max|div(eps u) +
    d eps/dt| dt (the max_divergence_dt column), plus float32 rounding of F (2^-24 per
    interface-cell update, a random walk over ~200 cells x 3 sweeps x 60 steps: ~1e-5 cell
    volumes, 1e-7 of the gas)."""
    sim, stage, d, _, p = run
    gas = d["gas_volume"]
    cell = float(np.prod(sim.grid.spacing))
    gas_cells = gas[0] / cell
    bound = np.sum(d["vof_clipped_volume"][1:]) + cell * gas_cells * np.sum(d["max_divergence_dt"][1:]) \
        + 1e-7 * gas[0]
    assert abs(gas[-1] - gas[0]) <= bound
    assert bound < 1e-3 * gas[0]                      # and that bound is tight enough to mean something
    sphere = np.pi * p.diameter ** 3 / 6
    assert gas[0] == pytest.approx(sphere, rel=5e-3)  # the mapped particle volume inside: < 0.5 %


def test_particles_above_the_bubble_pushed_aside(run):
    """The particles in the cap above the bubble (within 4 mm of the axis, between its top and
    6 mm above it) move up and outward as the bubble accelerates: their mean radial and
    vertical velocities are positive, and so is their mean radial displacement."""
    sim, stage, _, x0, p = run
    s = stage["particles"].host_state()
    axis = np.array([0.5 * p.width, 0.5 * p.width])
    top = p.release_height + 0.5 * p.diameter
    r0 = np.linalg.norm(x0[:, :2] - axis, axis=1)
    cap = (r0 < 0.004) & (x0[:, 2] > top) & (x0[:, 2] < top + 0.006)
    assert cap.sum() >= 10
    x, v = s["positions"][cap], s["velocities"][cap]
    radial = (x[:, :2] - axis) / np.linalg.norm(x[:, :2] - axis, axis=1)[:, None]
    assert np.mean(np.sum(v[:, :2] * radial, axis=1)) > 0
    assert np.mean(v[:, 2]) > 0
    assert np.mean(np.linalg.norm(x[:, :2] - axis, axis=1) - r0[cap]) > 0
    # nothing reached the drift zone yet in 6 ms
    assert stage["drift"].summary()["drift_particles"] == 0


def test_cli_run_writes_drift_volume_and_the_cloud(tmp_path):
    """The acceptance command, shortened (0.02 s): exit 0, X_d and the bubble's Re in
    summary.json, and the particle cloud and the interface points in the .rrd (two field
    outputs each: t = 0 and the end) beside the X_d series."""
    import json
    import os
    import subprocess
    import sys

    pytest.importorskip("rerun")
    from rerun.chunk import RrdReader

    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "X"
    r = subprocess.run([sys.executable, "-m", "warpvofdp", "cases/single_bubble.py", "--set", "particles=2000",
                        "--set", "resolution=10", "--end-time", "0.02", "--out", str(out), "--quiet"],
                       cwd=root, env={**os.environ, "PYTHONPATH": str(root)}, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "summary.json").read_text())["metrics"]
    assert {"drift_volume", "drift_particles", "solids_fraction", "reynolds", "rise_velocity"} <= set(m)
    assert m["particles"] == 2000
    rows = {}
    for c in RrdReader(out / "single_bubble.rrd").stream().to_chunks():
        if not c.is_static:
            rows[c.entity_path] = rows.get(c.entity_path, 0) + c.num_rows
    assert rows["/particles"] == rows["/interface"] == 2
    assert rows["/diagnostics/drift_volume"] >= 2
