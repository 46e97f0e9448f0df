"""The viewer's default layout (a Rerun blueprint stored in the .rrd): what it shows follows the
scene's stages, and it is written into the recording file."""
from types import SimpleNamespace

import pytest

from warpvofdp.drivers.run import _rerun_layout
from warpvofdp.stages.drift import DriftStage
from warpvofdp.stages.flow import FlowStage
from warpvofdp.stages.particles import ParticleStage
from warpvofdp.stages.surface_tension import SurfaceTension
from warpvofdp.stages.vof import VOFStage

pytest.importorskip("rerun")


def fake_sim(stage_classes, diagnostics):
    """The stages' own ``rerun_layout`` (it reads nothing of an instance) on bare instances."""
    return SimpleNamespace(stages=[cls.__new__(cls) for cls in stage_classes],
                           diagnostic_names=("step", "time", *diagnostics))


def test_bubbles_in_a_suspension_show_both_clouds_and_their_series():
    points, key, names = _rerun_layout(fake_sim((VOFStage, SurfaceTension, ParticleStage, DriftStage, FlowStage),
                                                ("dt", "gas_volume", "drift_volume")))
    assert points == ["interface", "particles"]
    origins = [origin for origin, _ in key]
    assert origins == ["/diagnostics/bubbles/z", "/diagnostics/bubbles/rise_velocity", "/diagnostics/drift_volume"]
    assert names == ["dt", "gas_volume", "drift_volume"]  # every column, no step/time


def test_single_phase_shows_its_convergence_series_and_no_clouds():
    points, key, _ = _rerun_layout(fake_sim((FlowStage,), ("change_rate", "dt", "cfl")))
    assert points == [] and [origin for origin, _ in key] == ["/diagnostics/change_rate", "/diagnostics/dt"]


def test_the_layout_is_stored_in_the_recording(tmp_path):
    from rerun.chunk import RrdReader

    from warpvofdp.output.rerun_log import RerunLogger

    path = tmp_path / "run.rrd"
    with RerunLogger(path) as rec:
        rec.send_layout(["interface"], [("/diagnostics/bubbles/z", "bubble heights [m]")], ["dt"], with_slice=True)
        rec.log_scalars(0.0, 0, {"dt": 1e-3})
    reader = RrdReader(path)
    assert len(reader.blueprints()) == 1 and len(reader.recordings()) == 1
