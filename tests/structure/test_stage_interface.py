"""The stage protocol (warpvofdp/stages/stage.py): a stage's face force, diagnostics
columns, per-sync tables and dt limit reach the predictor, the diagnostics buffer, the
HDF5 file and the device-side step choice; planar mode (one cell thick) is the thin slab.
"""
import math

import h5py
import numpy as np
import pytest
import warp as wp

from warpvofdp.kernels.diagnostics import CORE_DIAGNOSTIC_NAMES, FLOW_DIAGNOSTIC_NAMES
from warpvofdp.output.hdf5 import RunWriter
from warpvofdp.scene import Boundaries, Domain, FreeSlip, Fluid, Inflow, Numerics, Outflow, Scene, SceneError, \
    TimeControl
from warpvofdp.simulation import Simulation
from warpvofdp.stages.stage import Stage
from warpvofdp.stages.table import StageKind, with_stage


@wp.kernel
def _add_uniform(force: wp.array3d(dtype=wp.float64), value: wp.float64):
    i, j, k = wp.tid()
    force[i, j, k] = force[i, j, k] + value


@wp.kernel
def _record_dt_times(rows: wp.array2d(dtype=wp.float64), row: wp.array(dtype=wp.int32), column: int,
                     dt: wp.array(dtype=wp.float64), factor: wp.float64):
    rows[row[0] - 1, column] = dt[0] * factor


class BodyForceStage(Stage):
    """A test stage: a uniform force density f_z [N/m^3] on every z face, one diagnostics
    column (1000 dt), one table row per sync and a constant dt limit."""

    name = "body_force"
    diagnostic_names = ("thousand_dt",)
    f_z, limit = 0.0, math.inf

    def __init__(self, context, flow):
        super().__init__(context)
        self.force = flow.request_face_force()

    def step(self):
        wp.launch(_add_uniform, dim=self.force[2].shape, inputs=[self.force[2], self.f_z],
                  device=self.context.device)

    def record(self, rows, row, column):
        wp.launch(_record_dt_times, dim=1, inputs=[rows, row, column, self.context.dt, 1000.0],
                  device=self.context.device)

    def dt_limit(self):
        return self.limit

    def on_sync(self, time, step):
        return {"probe": {"time": np.array([time]), "step": np.array([float(step)])}}


def WithStage(scene, f_z, limit):
    """The scene's run with a :class:`BodyForceStage` of ``f_z`` and ``limit`` before the flow stage."""
    stage = type("BodyForce", (BodyForceStage,), {"f_z": f_z, "limit": limit})
    return Simulation(scene, "cpu", stages=with_stage(scene, StageKind("body_force", stage, needs=("flow",))))


def closed_box(**kw):
    return Scene(name="box", domain=Domain(lengths=(0.02, 0.02, 0.05), cells=(5, 5, 10)),
                 liquid=Fluid(1000.0, 1e-3), time=TimeControl(end_time=0.02, dt_max=1e-3),
                 numerics=Numerics(precision="float64"), **kw)


def test_uniform_face_force_is_balanced_by_the_pressure():
    """A uniform force density f in a closed box acts like gravity: the exact discrete solution
    is u = 0, dp/dz = f (the same argument as tests/flow/test_hydrostatic.py), so after the run
    |u| is round-off (eps * f/rho * dt * steps ~ 1e-16 * 1 * 1e-3 * 20 = 2e-18 m/s; bound 1e-12)
    and the pressure gradient equals f to 1e-9 relative."""
    f_z = 1000.0  # N/m^3: the weight of water under g = 1 m/s^2
    sim = WithStage(closed_box(), f_z, limit=math.inf)
    sim.run()
    assert max(np.abs(sim.stage("flow").u[c].numpy()).max() for c in range(3)) < 1e-12
    dpdz = np.diff(sim.stage("flow").p.numpy()[1:-1, 1:-1, 1:-1], axis=2) / sim.grid.spacing[2]
    assert np.abs(dpdz / f_z - 1.0).max() < 1e-9


def test_stage_columns_tables_and_dt_limit():
    limit = 2.5e-4  # s, below dt_max = 1e-3: every step must take it
    sim = WithStage(closed_box(), 0.0, limit=limit)
    assert sim.diagnostic_names == CORE_DIAGNOSTIC_NAMES + ("thousand_dt",) + FLOW_DIAGNOSTIC_NAMES
    batches, tables = [], []
    sim.run(on_sync=lambda status, rows: (batches.append(rows), tables.append(status.tables)))
    rows = np.concatenate(batches)
    dt = rows[:, CORE_DIAGNOSTIC_NAMES.index("dt")]
    assert np.all(dt <= limit * (1 + 1e-12)) and dt[1:-1].max() == pytest.approx(limit, rel=1e-12)
    np.testing.assert_allclose(rows[:, sim.diagnostic_names.index("thousand_dt")], 1000.0 * dt, rtol=1e-12)
    assert all(t["probe"]["time"].shape == (1,) for t in tables)


def test_append_table_grows_and_checks_columns(tmp_path):
    from warpvofdp.grid import Grid

    with RunWriter(tmp_path, "t", Grid((2, 2, 2), (1.0, 1.0, 1.0)), {}, ["step"]) as w:
        w.append_table("bubbles", {"id": np.array([0, 1]), "volume": np.array([1.0, 2.0])}, units={"volume": "m^3"})
        w.append_table("bubbles", {"id": np.array([], float), "volume": np.array([], float)})
        w.append_table("bubbles", {"id": np.array([0]), "volume": np.array([3.0])})
        with pytest.raises(ValueError):
            w.append_table("bubbles", {"id": np.array([0])})
        with pytest.raises(ValueError):
            w.append_table("grid", {"id": np.array([0])})
        w.write_group("particles/000000", {"position": np.zeros((3, 3))}, {"time": 0.5})
    with h5py.File(tmp_path / "t.h5") as f:
        np.testing.assert_array_equal(f["bubbles/volume"][()], [1.0, 2.0, 3.0])
        assert f["bubbles/volume"].attrs["units"] == "m^3"
        assert f["particles/000000"].attrs["time"] == 0.5


def channel(ny, thickness):
    """Plane Poiseuille development: walls at x, free slip at y, inflow at z_lo."""
    return Scene(name="planar", domain=Domain(lengths=(0.02, thickness, 0.4), cells=(8, ny, 16)),
                 liquid=Fluid(1000.0, 1.0),
                 boundaries=Boundaries(y_lo=FreeSlip(), y_hi=FreeSlip(), z_lo=Inflow((0, 0, 1.0)), z_hi=Outflow()),
                 time=TimeControl(end_time=0.05, viscous="implicit"), numerics=Numerics(precision="float64"))


def test_planar_mode_equals_a_thin_slab():
    """One cell along y with free slip on both y faces is a 2-D planar flow: it must give the
    same w(x, z) as a 3-cell slab of the same physics (which is y-invariant by symmetry), to
    the solver tolerance (pressure rtol 1e-6 relative: bound 1e-6 of max |w|)."""
    planar = Simulation(channel(1, 0.0025), "cpu")
    slab = Simulation(channel(3, 0.0075), "cpu")
    planar.run()
    slab.run()
    w1 = planar.stage("flow").u[2].numpy()[1:-1, 1, 1:-1]
    w3 = slab.stage("flow").u[2].numpy()[1:-1, 1:-1, 1:-1]
    # the slab is y-invariant up to the pressure solve's tolerance (the red-black multigrid
    # smoother is not symmetric in y, so the iterate is y-invariant only to rtol 1e-6)
    assert np.abs(w3 - w3[:, 1:2, :]).max() < 1e-6 * np.abs(w3).max()
    assert np.abs(w1 - w3[:, 1, :]).max() < 1e-6 * np.abs(w3).max()
    assert np.abs(planar.stage("flow").u[1].numpy()).max() == 0.0


def test_planar_mode_needs_free_slip():
    with pytest.raises(SceneError) as err:
        Scene(name="p", domain=Domain(lengths=(1.0, 0.1, 1.0), cells=(4, 1, 4)), liquid=Fluid(1.0, 1.0),
              time=TimeControl(end_time=1.0))
    assert err.value.field == "domain.cells[1]"


@pytest.mark.parametrize("kw, field", [
    (dict(liquid=None), "liquid"),
    (dict(surface_tension=0.07), "surface_tension"),
    (dict(surface_tension=-1.0), "surface_tension"),
])
def test_optional_physics_errors_name_the_field(kw, field):
    args = dict(name="s", domain=Domain(lengths=(1.0, 1.0, 1.0), cells=(4, 4, 4)), liquid=Fluid(1000.0, 1e-3),
                time=TimeControl(end_time=1.0))
    args.update(kw)
    with pytest.raises(SceneError) as err:
        Scene(**args)
    assert err.value.field == field
