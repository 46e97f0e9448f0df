"""Dense and extreme particle systems (CPU): no overlap, no hang, repeatable, alarms raised."""
import math
import time

import numpy as np
import pytest
import warp as wp

from support.particle_helpers import make_stage, run
from warpvofdp.scene.particles import (CollisionNumerics, CollisionParameters, ParticleSet, RandomParticles,
                                      Species)
from warpvofdp.stages.particles import NeighbourListOverflow, ParticleStage
from warpvofdp.scene import Domain

D = 400e-6


def box_stage(phi, count, temperature, dt, pp=(0.9, 0.33, 0.1), pw=(0.9, 0.33, 0.1), gravity=(0, 0, 0), seed=3,
              **numerics):
    side = (count * math.pi * D ** 3 / 6 / phi) ** (1 / 3)
    ps = ParticleSet(species=(Species(D, 3000.0),),
                     groups=(RandomParticles(lo=(0, 0, 0), hi=(side,) * 3, count=count,
                                             granular_temperature=temperature, seed=seed),),
                     collisions=CollisionParameters(*pp), wall_collisions=CollisionParameters(*pw),
                     numerics=CollisionNumerics(**numerics))
    dt_arr = wp.array([dt], dtype=wp.float64, device="cpu")
    return ParticleStage.standalone(ps, Domain(lengths=(side,) * 3, cells=(2, 2, 2)), gravity, dt_arr, "cpu")


def test_dense_box_no_overlap_and_repeatable():
    # solids fraction 0.3, 2000 particles, T = 1e-4 m^2/s^2 and dt = 1 ms: the Enskog rate
    # (252 /s per particle) gives ~0.25 collisions per particle per step
    runs = []
    for _ in range(2):
        st = box_stage(0.3, 2000, 1e-4, 1e-3)
        infos = run(st, 8)
        runs.append((st.host_state(), infos))
    (s1, i1), (s2, i2) = runs
    for key in ("positions", "velocities", "angular_velocities"):
        assert np.array_equal(s1[key], s2[key]), key
    assert [i["collisions"] for i in i1] == [i["collisions"] for i in i2]
    assert sum(i["collisions"] for i in i1) > 0.2 * 2000 * 8 / 2
    assert max(i["max_overlap"] for i in i1) <= 1e-6
    assert not any(i["round_limit_hit"] for i in i1)
    assert sum(i["skin_violations"] for i in i1) == 0


def test_dense_suspension_055_many_collisions_per_step():
    # solids fraction 0.55 (lattice + shake), ~1.8 collisions per particle per step
    st = box_stage(0.55, 1500, 1e-4, 1e-3)
    infos = run(st, 5)
    per_particle = [2 * i["collisions"] / 1500 for i in infos]
    assert min(per_particle) > 0.5
    assert max(i["max_overlap"] for i in infos) <= 1e-6
    assert not any(i["round_limit_hit"] for i in infos)


def test_inelastic_collapse_bounded():
    # e_n = 0.1 at solids fraction 0.35, no gravity: the gas cools within a few collision
    # times and forms clusters in which a plain hard-sphere model collapses (infinitely many
    # collisions in finite time); the guard (elastic below 1e-4 m/s) keeps each step finite
    t0 = time.perf_counter()
    st = box_stage(0.35, 1500, 1e-4, 1e-3, pp=(0.1, 0.33, 0.1), pw=(0.1, 0.33, 0.1))
    rows = wp.zeros((1, len(st.diagnostic_names)), dtype=wp.float64, device="cpu")
    row = wp.array([1], dtype=wp.int32, device="cpu")
    st.record(rows, row, 0)
    ke0 = rows.numpy()[0, st.diagnostic_names.index("particle_kinetic_energy")]
    infos = run(st, 40)
    st.record(rows, row, 0)
    ke1 = rows.numpy()[0, st.diagnostic_names.index("particle_kinetic_energy")]
    assert time.perf_counter() - t0 < 60.0
    assert max(i["max_overlap"] for i in infos) <= 1e-6
    assert not any(i["round_limit_hit"] for i in infos)
    assert sum(i["collisions"] for i in infos) > 10 * 1500
    assert ke1 < 0.2 * ke0   # it cooled (Haff: T0 / (1 + t/tau)^2), far from a hang


def test_round_bound_undoes_the_step_and_is_reported(caplog):
    # the dense suspension (it needs ~70 rounds a step) under gravity with a bound of 4 rounds:
    # every step stops at the bound and is undone (no overlap, no energy added), the
    # particles left with events stopped, and the sync warns
    st = box_stage(0.55, 1000, 1e-4, 1e-3, gravity=(0, 0, -9.81), max_rounds=4)
    before = st.host_state()
    infos = run(st, 3)
    assert all(i["round_limit_hit"] and i["rounds"] == 4 for i in infos)
    assert all(i["max_overlap"] == 0.0 for i in infos) and infos[-1]["stopped"] > 0
    after = st.host_state()
    assert np.array_equal(after["positions"], before["positions"])
    assert np.sum(after["velocities"] ** 2) <= np.sum(before["velocities"] ** 2)
    with caplog.at_level("WARNING"):
        st.on_sync(0.003, 3)
    assert "max_rounds" in caplog.text


def test_neighbour_overflow_stops_with_the_fix_named():
    # a step that overflows is undone (the state unchanged) and the next sync stops the run
    st = box_stage(0.3, 500, 1e-4, 1e-3, max_neighbours=1)
    before = st.host_state()
    info = run(st, 1)[0]
    assert info["max_candidates"] > 1 and info["collisions"] == 0
    for key in ("positions", "velocities", "angular_velocities"):
        assert np.array_equal(st.host_state()[key], before[key])
    with pytest.raises(NeighbourListOverflow, match="particles.numerics.max_neighbours"):
        st.on_sync(0.001, 1)


def test_skin_violation_is_counted():
    # a heavy sphere (100x denser) hits a light one at rest: the light one leaves at ~2 m/s,
    # beyond its reach of skin_factor dt max(|v|, v_rms) = 1 x 1 ms x 0.71 m/s
    from warpvofdp.scene.particles import Species as S
    st = make_stage([[0.009, 0.01, 0.01], [0.0101, 0.01, 0.01]], [[1.0, 0, 0], [0, 0, 0]], dt=1e-3,
                    species=[0, 1], species_list=(S(1e-3, 250000.0), S(1e-3, 2500.0)), skin_factor=1.0,
                    skin_reference=1.0)
    info = run(st)[0]
    assert info["collisions"] == 1
    assert info["skin_violations"] == 1


def test_momentum_conserved_in_a_cluster():
    # a cloud far from the walls: pair collisions only, total momentum and angular momentum
    # (orbital + spin) conserved to round-off, kinetic energy not increasing
    rng = np.random.default_rng(7)
    g = np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = 0.008 + g * 1.1e-3 + rng.uniform(-4e-5, 4e-5, size=g.shape)
    v = rng.normal(size=x.shape) * 0.05
    w = rng.normal(size=x.shape) * 20
    st = make_stage(x, v, w, diameter=1e-3, pp=(0.7, 0.33, 0.2), dt=5e-4, box=(0.02, 0.02, 0.02))
    m = 2500.0 * math.pi * 1e-9 / 6
    inertia = m * 1e-6 / 10

    def totals(s):
        p = m * s["velocities"].sum(axis=0)
        L = (m * np.cross(s["positions"], s["velocities"])).sum(axis=0) + inertia * s["angular_velocities"].sum(axis=0)
        e = 0.5 * m * np.sum(s["velocities"] ** 2) + 0.5 * inertia * np.sum(s["angular_velocities"] ** 2)
        return p, L, e

    p0, L0, e0 = totals(st.host_state())
    infos = run(st, 8)
    assert sum(i["collisions"] for i in infos) > 30 and sum(i["wall_collisions"] for i in infos) == 0
    assert sum(i["overlap_pushes"] for i in infos) == 0   # pushes move particles and would change L
    p1, L1, e1 = totals(st.host_state())
    # scales: |p| ~ m sum|v| ~ 125 m 0.05; |L| ~ 0.01 m x |p|
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-13 * m * 125 * 0.1)
    np.testing.assert_allclose(L1, L0, rtol=0, atol=1e-13 * m * 125 * 0.1 * 0.02)
    assert e1 <= e0
