"""The particle set of a scene: validation naming the field, and the placements."""
import math
import time

import numpy as np
import pytest

from warpvofdp.scene.particles import (CollisionNumerics, CollisionParameters, ExcludedSphere, ExplicitParticles,
                                      ForceModel, LatticeParticles, ParticleSet, RandomParticles, Species,
                                      check_placement, pairs_within)
from warpvofdp.scene import Domain, Scene, SceneError, TimeControl

SP = Species(400e-6, 3000.0)


def one(**kw):
    args = dict(species=(SP,), groups=(ExplicitParticles(positions=[[0.01, 0.01, 0.01]]),))
    args.update(kw)
    return ParticleSet(**args)


@pytest.mark.parametrize("make, field", [
    (lambda: one(species=(Species(-1.0, 3000.0),)), "particles.species[0].diameter"),
    (lambda: one(species=(Species(1e-3, 0.0),)), "particles.species[0].density"),
    (lambda: one(collisions=CollisionParameters(e_n=1.2)), "particles.collisions.e_n"),
    (lambda: one(wall_collisions=CollisionParameters(e_t=-0.1)), "particles.wall_collisions.e_t"),
    (lambda: one(collisions=CollisionParameters(mu=-1.0)), "particles.collisions.mu"),
    (lambda: one(forces=ForceModel(drag="stokes")), "particles.forces.drag"),
    (lambda: one(forces=ForceModel(lift_coefficient=-0.5)), "particles.forces.lift_coefficient"),
    (lambda: one(numerics=CollisionNumerics(max_neighbours=0)), "particles.numerics.max_neighbours"),
    (lambda: one(numerics=CollisionNumerics(safety_hops=3)), "particles.numerics.safety_hops"),
    (lambda: one(groups=(ExplicitParticles(positions=[[0, 0]]),)), "particles.groups[0].positions"),
    (lambda: one(groups=(ExplicitParticles(positions=[[0.01] * 3], species=2),)), "particles.groups[0].species"),
    (lambda: one(groups=(ExplicitParticles(positions=[[0.01] * 3], velocities=[[1, 2, np.nan]]),)),
     "particles.groups[0].velocities"),
    (lambda: one(groups=(RandomParticles(lo=(0, 0, 0), hi=(1, 1, 1)),)), "particles.groups[0].count"),
    (lambda: one(groups=(RandomParticles(lo=(0, 0, 0), hi=(1, 0, 1), count=3),)), "particles.groups[0].hi"),
    (lambda: one(groups=(RandomParticles(lo=(0, 0, 0), hi=(1, 1, 1), count=3, granular_temperature=-1),)),
     "particles.groups[0].granular_temperature"),
    (lambda: one(groups=(RandomParticles(lo=(0, 0, 0), hi=(1, 1, 1), count=3,
                                         exclude=(ExcludedSphere((0, 0, 0), -1.0),)),)),
     "particles.groups[0].exclude[0].radius"),
    (lambda: one(groups=(LatticeParticles(origin=(0, 0, 0), spacing=(1, 1, 1), counts=(2, 0, 2)),)),
     "particles.groups[0].counts[1]"),
])
def test_errors_name_the_field(make, field):
    with pytest.raises(SceneError) as err:
        make()
    assert err.value.field == field and field in str(err.value)


def scene_with(ps, lengths=(0.02, 0.02, 0.02)):
    return Scene(name="p", domain=Domain(lengths=lengths, cells=(2, 2, 2)), liquid=None, particles=ps,
                 time=TimeControl(end_time=1e-3, dt=1e-4))


def test_scene_refuses_overlap_and_outside_naming_the_group_row():
    overlapping = one(groups=(ExplicitParticles(positions=[[0.01, 0.01, 0.01]]),
                              ExplicitParticles(positions=[[0.005, 0.005, 0.005], [0.0103, 0.01, 0.01]])))
    with pytest.raises(SceneError) as err:
        scene_with(overlapping)
    assert err.value.field == "particles.groups[1] (particle 1)" and "overlaps particle 0" in str(err.value)
    outside = one(groups=(ExplicitParticles(positions=[[0.0199, 0.01, 0.01]]),))
    with pytest.raises(SceneError, match="not inside the domain"):
        scene_with(outside)
    scene_with(one())   # a valid one passes


def test_touching_lattice_is_not_an_overlap():
    ps = ParticleSet(species=(Species(1e-3, 2500.0),),
                     groups=(LatticeParticles(origin=(5e-4,) * 3, spacing=(1e-3,) * 3, counts=(4, 4, 4)),))
    check_placement(ps, (0, 0, 0), (4e-3,) * 3)
    a = ps.arrays()
    assert a.fixed.all() and len(a.positions) == 64
    np.testing.assert_allclose(a.positions.max(axis=0), [3.5e-3] * 3)


def test_random_dilute_100k_fast_with_bubble_excluded():
    # the paper's suspension: 100,000 particles of 400 um (eps_s ~ 0.05) in a 0.04 m cube,
    # here around a 0.01 m bubble at (0.02, 0.02, 0.02)
    bubble = ExcludedSphere((0.02, 0.02, 0.02), 0.01)
    t0 = time.perf_counter()
    ps = ParticleSet(species=(SP,), groups=(RandomParticles(lo=(0, 0, 0), hi=(0.04,) * 3, count=100_000,
                                                            exclude=(bubble,), seed=4),))
    x = ps.arrays().positions
    assert time.perf_counter() - t0 < 20.0   # ~1.5 s here; bounded RSA work
    assert len(x) == 100_000
    assert np.min(np.linalg.norm(x - 0.02, axis=1)) >= 0.01 + 200e-6
    check_placement(ps, (0, 0, 0), (0.04,) * 3)
    phi = 100_000 * SP.volume / RandomParticles(lo=(0, 0, 0), hi=(0.04,) * 3, count=1,
                                                exclude=(bubble,)).free_volume()
    assert 0.05 < phi < 0.06


# at 0.55 in a box of 14 d the walls cost a layer each side: the centres fill their reachable
# volume at 0.69, near close packing, so the shake can only rattle them (the dynamics melt it)
@pytest.mark.parametrize("phi, spread", [(0.3, 0.02), (0.55, 0.002)])
def test_dense_lattice_shake_places_exactly_and_randomises(phi, spread):
    n = 3000
    L = (n * SP.volume / phi) ** (1 / 3)
    g = RandomParticles(lo=(0, 0, 0), hi=(L,) * 3, solids_fraction=phi, seed=2)
    ps = ParticleSet(species=(SP,), groups=(g,))
    x = ps.arrays().positions
    assert abs(len(x) - n) <= 1
    check_placement(ps, (0, 0, 0), (L,) * 3)
    # randomised: the nearest-neighbour distances spread (a lattice has a single value)
    i, j, d = pairs_within(x, x, 3 * 400e-6)
    nearest = np.full(len(x), np.inf)
    np.minimum.at(nearest, i[i != j], d[i != j])
    assert np.std(nearest) / np.mean(nearest) > spread


def test_maxwellian_has_the_temperature_asked_and_no_drift():
    g = RandomParticles(lo=(0, 0, 0), hi=(0.01,) * 3, count=2000, granular_temperature=4e-4, seed=5)
    v = ParticleSet(species=(SP,), groups=(g,)).arrays().velocities
    np.testing.assert_allclose(v.mean(axis=0), 0.0, atol=1e-15)
    assert np.sum(v ** 2) / (3 * len(v)) == pytest.approx(4e-4, rel=1e-12)
    # Gaussian per component: kurtosis 3 within sampling error (sd ~ sqrt(24/6000) = 0.06)
    k = np.mean(v ** 4) / np.mean(v ** 2) ** 2
    assert abs(k - 3.0) < 0.3


def test_groups_avoid_each_other_and_species_mix():
    small, big = Species(200e-6, 2500.0), Species(600e-6, 2500.0)
    ps = ParticleSet(species=(small, big),
                     groups=(LatticeParticles(origin=(1e-3, 1e-3, 1e-3), spacing=(2e-3,) * 3, counts=(3, 3, 3)),
                             RandomParticles(lo=(0, 0, 0), hi=(6e-3,) * 3, count=400, species=(0.5, 0.5), seed=1)))
    a = ps.arrays()
    assert ps.group_sizes == (27, 400)
    assert set(np.unique(a.species[27:])) == {0, 1}
    check_placement(ps, (0, 0, 0), (6e-3,) * 3)


def test_placement_that_cannot_fit_fails_fast():
    # 0.7 is beyond what an FCC lattice of this small box holds (the walls cost a layer)
    t0 = time.perf_counter()
    with pytest.raises(SceneError, match="do not fit") as err:
        ParticleSet(species=(SP,), groups=(RandomParticles(lo=(0, 0, 0), hi=(4e-3,) * 3, solids_fraction=0.7),)
                    ).arrays()
    assert err.value.field == "particles.groups[0].count"
    # RSA forced at 0.45, beyond its jamming fraction 0.38: refused before any placement work
    with pytest.raises(SceneError, match="random sequential addition jams at 0.38: at most ~") as err:
        ParticleSet(species=(SP,), groups=(RandomParticles(lo=(0, 0, 0), hi=(4e-3,) * 3, solids_fraction=0.45,
                                                           method="rsa"),)).arrays()
    assert err.value.field == "particles.groups[0].count"
    # RSA at 0.34 (below jamming, beyond what its budget of candidates reaches in this box): stops
    # after its bounded number of candidates, saying how many it placed
    with pytest.raises(SceneError, match="random sequential addition placed"):
        ParticleSet(species=(SP,), groups=(RandomParticles(lo=(0, 0, 0), hi=(4e-3,) * 3, solids_fraction=0.34,
                                                           method="rsa"),)).arrays()
    assert time.perf_counter() - t0 < 30.0


def test_an_impossible_count_is_refused_at_once():
    """Ten million 0.4 mm spheres in a 0.04 m column: more than close packing could hold, refused
    from the volumes alone (the placement would otherwise run for minutes and eat memory)."""
    t0 = time.perf_counter()
    with pytest.raises(SceneError, match="would fill .* close packing is 0.7405"):
        ParticleSet(species=(SP,), groups=(RandomParticles(lo=(0, 0, 0), hi=(0.04,) * 3, count=10_000_000,
                                                           method="lattice"),)).arrays()
    assert time.perf_counter() - t0 < 5.0


def test_force_coefficients_carried():
    f = ForceModel(drag="none", lift_coefficient=0.0, virtual_mass_coefficient=0.0, pressure_gradient=False)
    ps = one(forces=f)
    assert ps.forces.drag == "none" and ps.to_dict()["forces"]["lift_coefficient"] == 0.0
    assert math.isclose(ps.to_dict()["species"][0]["diameter"], 400e-6)
