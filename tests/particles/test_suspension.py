"""The paper's suspension: the drift volume X_d (eq 22) and the suspension initialiser."""
import math

import numpy as np
import pytest

from warpvofdp.scene.drift import DriftZone
from warpvofdp.scene.particles import ExplicitParticles, ParticleSet, Species, pairs_within
from warpvofdp.scene import Domain, Scene, SceneError, TimeControl
from warpvofdp.simulation import Simulation
from warpvofdp.paper.suspension import (PAPER_COUNTS, drift_count, drift_volume, make_particles, solids_fraction,
                                  sphere_volume, suspension_volume)

COLUMN = (0.04, 0.04, 0.10)            # the paper's column [m]
BUBBLE = ((0.02, 0.02, 0.02), 0.01)    # centre, radius [m]


def _hand_built():
    """Ten particles, three of them above the top 0.04 m (one exactly on it: not above)."""
    z = np.array([0.005, 0.01, 0.02, 0.03, 0.039, 0.04, 0.041, 0.05, 0.08, 0.035])
    x = np.column_stack([np.linspace(0.005, 0.035, len(z)), np.full(len(z), 0.02), z])
    return x


def test_drift_volume_hand_built():
    """N_d = 3 of N_p = 10; X_d = N_d V_s / (N_p V_b) with V_s = 0.04 x 0.04 x 0.04 m^3 and
    V_b = pi 0.02^3 / 6 m^3: 3 x 6.4e-5 / (10 x 4.18879e-6) = 4.58366 (exact arithmetic)."""
    x = _hand_built()
    zone = DriftZone(top=0.04, suspension_volume=suspension_volume(COLUMN, 0.04), bubble_volume=sphere_volume(0.02))
    assert drift_count(x, 0.04) == 3
    assert drift_volume(x, zone) == pytest.approx(3 * 6.4e-5 / (10 * math.pi * 0.02 ** 3 / 6), rel=1e-14)
    assert drift_volume(x, zone) == pytest.approx(4.58366, rel=1e-5)


def test_drift_stage_counts_on_the_device():
    """The drift stage's per-step columns on the same hand-built set (particles at rest, no
    gravity, no fluid: nothing moves), against the NumPy count; the Rerun colours mark
    exactly the drift zone; a DriftZone with a bad value is refused naming its field."""
    x = _hand_built()
    zone = DriftZone(top=0.04, suspension_volume=6.4e-5, bubble_volume=sphere_volume(0.02))
    ps = ParticleSet(species=(Species(4e-4, 3000.0),), groups=(ExplicitParticles(x),), drift_zone=zone)
    scene = Scene(name="drift_test", domain=Domain(COLUMN, (4, 4, 10)), liquid=None, particles=ps,
                  time=TimeControl(end_time=1e-3, dt=1e-4))
    sim = Simulation(scene, "cpu")
    sim.advance(3)
    rows = sim.read_diagnostics()
    cols = list(sim.diagnostic_names)
    assert np.all(rows[:, cols.index("drift_particles")] == 3)
    assert rows[:, cols.index("drift_volume")] == pytest.approx(drift_volume(x, zone), rel=1e-14)
    drift = sim.stage("drift")
    assert drift.history[0]["drift_particles"] == 3      # t = 0, from the scene's positions
    particles = sim.stage("particles")
    colours = particles.point_colours(particles.host_state())
    marked = np.all(colours == np.array([240, 80, 30], np.uint8), axis=1)
    assert np.array_equal(marked, x[:, 2] > 0.04)
    with pytest.raises(SceneError, match="particles.drift_zone.bubble_volume"):
        ParticleSet(species=(Species(4e-4, 3000.0),), groups=(ExplicitParticles(x),),
                    drift_zone=DriftZone(top=0.04, suspension_volume=6.4e-5, bubble_volume=0.0))


def test_solids_fraction_of_case_f():
    """eps_s = N_p V_p / (0.04 m x cross-section): 100,000 x pi (4e-4)^3 / 6 / 6.4e-5 = 0.05236
    (the paper: 0.0525, i.e. 0.3 % above, its rounding)."""
    eps = solids_fraction(PAPER_COUNTS["f"], 4e-4, suspension_volume(COLUMN, 0.04))
    assert eps == pytest.approx(0.0523599, rel=1e-6)
    assert eps == pytest.approx(0.0525, rel=4e-3)


@pytest.mark.parametrize("count", [2000, 20_000])
def test_suspension_initialiser(count):
    """The count asked, every centre in the bottom 0.04 m (one radius from its faces), none
    overlapping another, none within (R_b + r) of the bubble centre, at rest, and the drift
    zone's V_s / V_b and top as eq 22 defines them."""
    ps = make_particles(count, COLUMN, 0.04, [BUBBLE], sphere_volume(0.02), seed=3)
    a = ps.arrays()
    x, r = a.positions, ps.diameters() / 2.0
    assert ps.count == count == len(x)
    assert np.all(x - r[:, None] >= 0.0)
    assert np.all(x + r[:, None] <= np.array([0.04, 0.04, 0.04]))
    i, j, d = pairs_within(x, x, 2.0 * r.max())
    keep = i < j
    assert np.all(d[keep] >= (r[i] + r[j])[keep])
    assert np.all(np.linalg.norm(x - np.array(BUBBLE[0]), axis=1) >= BUBBLE[1] + r)
    assert np.all(a.velocities == 0.0) and np.all(a.angular_velocities == 0.0)
    z = ps.drift_zone
    assert (z.top, z.suspension_volume, z.bubble_volume) == (0.04, pytest.approx(6.4e-5), sphere_volume(0.02))
    assert drift_count(x, z.top) == 0
    # the placement is uniform: the two halves of the layer outside the bubble (equal volumes,
    # the bubble straddles z = 0.02 symmetrically) hold counts within 5 binomial sigmas
    lower = np.count_nonzero(x[:, 2] < 0.02)
    assert abs(lower - count / 2) < 5 * math.sqrt(count / 4)
