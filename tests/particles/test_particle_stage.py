"""The particle stage inside the solver (a dry granular gas), its output and its case."""
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

from warpvofdp.scene.particles import CollisionParameters, ParticleSet, RandomParticles, Species
from warpvofdp.drivers.run import run_case
from warpvofdp.scene import Domain, OutputControl, Scene, TimeControl
from warpvofdp.simulation import Simulation

CASE = Path(__file__).resolve().parents[2] / "cases" / "granular_box.py"


def dry_scene(n=400, phi=0.3, steps=20, pp=(0.9, 0.33, 0.1)):
    d = 400e-6
    L = (n * np.pi * d ** 3 / 6 / phi) ** (1 / 3)
    ps = ParticleSet(species=(Species(d, 3000.0),),
                     groups=(RandomParticles(lo=(0, 0, 0), hi=(L,) * 3, count=n, granular_temperature=4e-4, seed=3),),
                     collisions=CollisionParameters(*pp), wall_collisions=CollisionParameters(*pp))
    return Scene(name="dry", domain=Domain(lengths=(L,) * 3, cells=(2, 2, 2)), liquid=None, particles=ps,
                 gravity=(0, 0, -9.81), time=TimeControl(end_time=steps * 1e-4, dt=1e-4),
                 output=OutputControl(sync_interval=5))


def test_dry_scene_builds_only_the_particle_stage_and_graph_replay_is_bit_identical():
    states = []
    for use_graph in (True, False):
        sim = Simulation(dry_scene(), "cpu", use_graph=use_graph)
        assert [s.name for s in sim.stages] == ["particles"] and not sim.has_stage("flow")
        status = sim.run()
        assert status.step == 20
        stage = sim.stages[0]
        states.append(stage.host_state())
        totals = stage.summary()
        assert totals["collisions"] > 0 and totals["max_overlap"] <= 1e-6 and totals["round_limit_hits"] == 0
        assert stage.history[-1]["step"] == 20 and stage.history[-1]["steps"] == 20
    for key in ("positions", "velocities", "angular_velocities"):
        assert np.array_equal(states[0][key], states[1][key]), key


def test_particle_snapshots_hdf5_and_xdmf(tmp_path):
    summary = run_case(str(CASE), {"particles": "300", "end_time": "0.002", "field_interval": "0.001"}, tmp_path,
                       device="cpu", rrd=True)
    assert summary["completed"] and summary["stages"]["particles"]["particles"] == 300
    with h5py.File(tmp_path / "granular_box.h5") as f:
        times = f["particles/times"][()]
        np.testing.assert_allclose(times, [0.0, 0.001, 0.002], atol=1e-12)
        g = f["particles/000002"]
        assert g.attrs["step"] == 20
        assert g["positions"].shape == (300, 3) and g["velocities"].shape == (300, 3)
        assert g["diameters"].shape == (300,) and g["species"].dtype.kind == "i"
        cols = f["diagnostics"]
        assert cols["particle_collisions"].shape == (20,)
        assert np.all(cols["particle_max_overlap"][()] <= 1e-6)
        # every HDF reference of the sidecar exists with the dimensions it states
        root = ET.parse(tmp_path / "granular_box.xdmf").getroot()
        sets = [g for g in root.iter("Grid") if g.get("Name") == "particles"]
        assert len(sets) == 1
        frames = sets[0].findall("Grid")
        assert len(frames) == 3
        for frame in frames:
            assert frame.find("Topology").get("TopologyType") == "Polyvertex"
            for item in frame.iter("DataItem"):
                path = item.text.split(":", 1)[1]
                dims = tuple(int(k) for k in item.get("Dimensions").split())
                assert f[path].shape == dims
    assert (tmp_path / "granular_box.rrd").stat().st_size > 0


def test_granular_box_elastic_conserves_energy_to_round_off(tmp_path):
    summary = run_case(str(CASE), {"particles": "500", "end_time": "0.005", "e_n": "1", "wall_e_n": "1", "mu": "0"},
                       tmp_path, device="cpu", rrd=False)
    m = summary["metrics"]
    # ~1e-16 per collision, ~2500 collisions: far below 1e-12
    assert m["collisions_per_particle"] > 2.0
    assert m["energy_error"] < 1e-12
    assert m["max_overlap"] <= 1e-6
    # the Enskog comparison is meaningful, if with the small box's wall effect (~10 %)
    assert m["collision_frequency_error"] < 0.3


def test_granular_box_inelastic_dissipates(tmp_path):
    summary = run_case(str(CASE), {"particles": "500", "end_time": "0.005", "e_n": "0.8", "wall_e_n": "0.8",
                                   "mu": "0.1"}, tmp_path, device="cpu", rrd=False)
    assert summary["metrics"]["energy_ratio"] < 0.9


@pytest.mark.parametrize("bad, field", [({"solids_fraction": "0.7"}, "solids_fraction"),
                                        ({"e_n": "1.5"}, "e_n")])
def test_granular_box_bad_parameters(bad, field, tmp_path):
    from warpvofdp.drivers.run import InputError
    with pytest.raises(InputError, match=field):
        run_case(str(CASE), bad, tmp_path, device="cpu", rrd=False)
