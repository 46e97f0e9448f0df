"""The time loop: graph replay, device-side time step, end-time landing."""
import numpy as np
import pytest

from warpvofdp.kernels.diagnostics import CORE_DIAGNOSTIC_NAMES
from warpvofdp.drivers.run import build_scene, load_case
from warpvofdp.simulation import Simulation

DUCT = load_case("cases/duct_flow.py")


@pytest.mark.parametrize("viscous", ["implicit", "explicit"])
def test_graph_replay_is_bit_identical_to_eager_launches(viscous):
    """The step is captured once and replayed (CUDA graph, or Warp's API capture on the CPU);
    replaying must do exactly what launching the kernels one by one does."""
    scene, _ = build_scene(DUCT, {"resolution": "6", "viscous": viscous})
    eager = Simulation(scene, "cpu", use_graph=False)
    graph = Simulation(scene, "cpu", use_graph=True)
    graph.capture()
    assert graph._graph is not None
    eager.advance(12)
    graph.advance(12)
    for c in range(3):
        assert np.array_equal(eager.stage("flow").u[c].numpy(), graph.stage("flow").u[c].numpy())
    assert np.array_equal(eager.stage("flow").p.numpy(), graph.stage("flow").p.numpy())
    assert np.array_equal(eager.read_diagnostics(), graph.read_diagnostics())


def test_adaptive_step_respects_cfl_and_lands_on_end_time():
    """dt is chosen on the device: every step's convective Courant number stays <= cfl
    (computed from the velocities at its start), growth per step <= 5 %, and the last step
    is clamped so the run ends exactly at end_time."""
    scene, _ = build_scene(DUCT, {"resolution": "6", "cfl": "0.4", "steady_tol": "1e-12"}, end_time=0.37)
    sim = Simulation(scene, "cpu")
    rows = []
    sim.run(on_sync=lambda status, r: rows.append(r))
    rows = np.concatenate(rows)
    assert CORE_DIAGNOSTIC_NAMES == ("step", "time", "dt", "cfl")
    step, time, dt, cfl = (rows[:, i] for i in range(4))
    assert np.all(cfl <= 0.4 * (1 + 1e-12))
    assert np.all(dt[1:] <= 1.05 * dt[:-1] * (1 + 1e-12))
    assert np.array_equal(step, np.arange(1, len(step) + 1))
    assert time[-1] == pytest.approx(0.37, abs=1e-12)
