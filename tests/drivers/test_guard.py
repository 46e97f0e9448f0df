"""The blow-up guard: a scene driven to blow up stops within numerics.guard_interval steps with
a message naming the quantity, the stage and the cell (or particle); a guarded run's results
are those of an unguarded one (the guard only reads)."""
import math
import re

import numpy as np
import pytest
import warp as wp

from warpvofdp.drivers.run import build_scene, load_case, run_case
from warpvofdp.simulation import Simulation, SimulationDiverged

BUBBLE = load_case("cases/single_bubble.py")
# the user's blow-up: a fixed dt 25 times the adaptive one under a strong gravity
BLOW_UP = {"resolution": "6", "dt": "0.0025", "gravity": "200"}


def test_a_too_large_step_stops_at_once_naming_the_fastest_face(tmp_path):
    with pytest.raises(SimulationDiverged) as err:
        run_case("cases/single_bubble.py", BLOW_UP, tmp_path, device="cpu", end_time=0.05, rrd=False)
    message = str(err.value)
    step = int(re.search(r"at step (\d+)", message).group(1))
    assert "cfl = " in message and "numerics.guard_cfl" in message and step <= 5
    assert re.search(r"\|velocity_[xyz]\| = [\d.e+-]+ m/s is at [xyz]-face \(i, j, k\) = \(\d+, \d+, \d+\)", message)


def test_with_checkpoints_the_message_says_where_to_go_back_to(tmp_path):
    """Checkpoints at every step (a sync every step): the blow-up's message names the last
    checkpoint, the last state that passed the guard, and the restart command with half the step."""
    with pytest.raises(SimulationDiverged) as err:
        run_case("cases/single_bubble.py", {**BLOW_UP, "sync_interval": "1"}, tmp_path, device="cpu",
                 end_time=0.05, rrd=False, checkpoint_every=1e-6)
    message = str(err.value)
    assert "The last good state is its checkpoint at t = " in message
    assert f"--restart {tmp_path} --set time.dt=0.00125" in message


def test_a_liquid_fraction_out_of_range_stops_the_run(tmp_path):
    """With the CFL bound lifted the same run goes on until the advection breaks F."""
    with pytest.raises(SimulationDiverged, match=r"vof: the liquid fraction reached .* outside \[-0.001, 1.001\]"):
        run_case("cases/single_bubble.py", {**BLOW_UP, "numerics.guard_cfl": "1e9"}, tmp_path, device="cpu",
                 end_time=0.05, rrd=False)


def test_a_non_finite_velocity_is_located_to_its_face():
    scene, _ = build_scene(BUBBLE, {"resolution": "6", "numerics.guard_interval": "1"}, end_time=0.05)
    sim = Simulation(scene, "cpu", use_graph=False)
    sim.advance(2)
    sim.read_diagnostics()
    w = sim.stage("flow").u[2]
    host = w.numpy().copy()
    host[3, 4, 7] = math.nan
    w.assign(host)
    with pytest.raises(SimulationDiverged) as err:
        sim.advance_guarded(5)
    message = str(err.value)
    assert "flow: velocity_" in message and "(i, j, k)" in message and "nan" in message


def test_a_particle_outside_the_domain_is_named():
    scene, _ = build_scene(load_case("cases/granular_box.py"), {})
    sim = Simulation(scene, "cpu", use_graph=False)
    x = sim.stage("particles").x
    host = x.numpy().copy()
    host[7] = (-1.0, 0.0, 0.0)
    x.assign(host)
    with pytest.raises(SimulationDiverged, match=r"particles: positions = .* \(particle 7\)"):
        sim._guard.check_arrays(0, 0.0)


def test_the_guard_changes_no_result():
    scene, _ = build_scene(BUBBLE, {"resolution": "6"}, end_time=0.01)
    off, _ = build_scene(BUBBLE, {"resolution": "6", "numerics.guard_interval": "0"}, end_time=0.01)
    runs = []
    for s in (scene, off):
        sim = Simulation(s, "cpu")
        sim.run()
        runs.append([a.numpy().copy() for a in (*sim.stage("flow").u, sim.stage("flow").p, sim.stage("vof").F)])
    assert all(np.array_equal(a, b) for a, b in zip(*runs))
