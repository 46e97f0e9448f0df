"""A granular gas in a closed box: the hard-sphere collision machinery alone (no fluid).

``particles`` spheres of ``diameter`` and ``density`` fill a cube at ``solids_fraction``
(lattice + Monte-Carlo shake above 0.25, random sequential addition below), with a
Maxwellian start of ``granular_temperature`` T [m^2/s^2] (velocity variance per component,
sample mean removed, sample T exact).  No liquid: the flow stage is not built; no gravity
unless ``gravity`` is set.  Collisions: Hoomans' three-parameter model, ``e_n``, ``e_t``,
``mu`` between particles and ``wall_e_n``, ``e_t``, ``mu`` at the six walls.

Metrics (summary.json):

- ``energy_error``: |E(end) - E(0)| / E(0), E the translational plus rotational kinetic
  energy.  With e_n = wall_e_n = 1 and mu = 0 (or e_t = 1) the collisions conserve it,
  so this is round-off (~1e-15 per collision, float64); otherwise it is the dissipation
  and ``energy_ratio`` E(end)/E(0) says how much.
- ``collision_frequency``: particle-particle collisions per particle per second (each
  collision counts for both partners), over the second half of the run, when the pair
  correlation has relaxed from the lattice start.
- ``collision_frequency_error``: against the Chapman-Enskog frequency of elastic hard spheres
  omega_E = 24 phi g0 / d sqrt(T / pi), g0 = (1 - phi/2) / (1 - phi)^3 (Carnahan-Starling),
  integrated over the same window with the T of each sync (so a cooling gas is compared
  with its own temperature), phi = N V_p / L^3.  Enskog's rate is that of an unbounded gas;
  the walls of a closed box change it (measured at phi = 0.3, T = 4e-4 m^2/s^2, 0.04 s:
  +8.6 % for a box of 12.6 d, 2000 particles; +4.7 % for 27 d, 20,000 particles), so this
  error falls with the box size: ``resolution`` sets the box edge in diameters, for
  ``python -m warpvofdp study cases/granular_box.py --resolutions 10 20 40``.
- ``max_overlap``: the largest overlap / contact distance after any step (the stage
  guarantees none above round-off unless a round bound or a reach violation is reported,
  both in summary.json under stages.particles).
"""
import math

from warpvofdp.scene.params import Param
from warpvofdp.scene.particles import (CollisionNumerics, CollisionParameters, ParticleSet, RandomParticles,
                                      Species)
from warpvofdp.scene import Domain, Numerics, OutputControl, Scene, TimeControl

PARAMETERS = (
    Param("particles", 2000, "-", "number of particles (unless resolution is set)", int, minimum=2),
    Param("resolution", 0, "-", "box edge in particle diameters; 0: from particles and solids_fraction", int,
          minimum=0),
    Param("solids_fraction", 0.3, "-", "solids volume fraction of the box", minimum=0.0, exclusive_minimum=True,
          maximum=0.6),
    Param("diameter", 400e-6, "m", "particle diameter", minimum=0.0, exclusive_minimum=True),
    Param("density", 3000.0, "kg/m^3", "particle density", minimum=0.0, exclusive_minimum=True),
    Param("e_n", 1.0, "-", "normal restitution, particle-particle", minimum=0.0, maximum=1.0),
    Param("e_t", 0.33, "-", "tangential restitution (beta0), particles and walls", minimum=0.0, maximum=1.0),
    Param("mu", 0.0, "-", "friction coefficient, particles and walls", minimum=0.0),
    Param("wall_e_n", 1.0, "-", "normal restitution at the walls", minimum=0.0, maximum=1.0),
    Param("granular_temperature", 4e-4, "m^2/s^2", "initial velocity variance per component", minimum=0.0,
          exclusive_minimum=True),
    Param("gravity", 0.0, "m/s^2", "gravity along -z", minimum=0.0),
    Param("end_time", 0.02, "s", "simulated time", minimum=0.0, exclusive_minimum=True),
    Param("dt", 1e-4, "s", "time step (fixed)", minimum=0.0, exclusive_minimum=True),
    Param("seed", 1, "-", "seed of the placement and the velocities", int, minimum=0),
    Param("field_interval", 0.0, "s", "time between particle snapshots; 0: first and last only", minimum=0.0),
)


def count(p) -> int:
    """Number of particles: ``particles``, or those of a box ``resolution`` diameters wide."""
    if p.resolution > 0:
        return max(2, int(round(p.solids_fraction * p.resolution ** 3 * 6.0 / math.pi)))
    return p.particles


def side(p) -> float:
    """Edge of the cube [m] that holds the particles at the solids fraction asked."""
    return (count(p) * math.pi * p.diameter ** 3 / 6.0 / p.solids_fraction) ** (1.0 / 3.0)


def build(p) -> Scene:
    L = side(p)
    particles = ParticleSet(
        species=(Species(diameter=p.diameter, density=p.density),),
        groups=(RandomParticles(lo=(0.0, 0.0, 0.0), hi=(L, L, L), count=count(p),
                                granular_temperature=p.granular_temperature, seed=p.seed),),
        collisions=CollisionParameters(e_n=p.e_n, e_t=p.e_t, mu=p.mu),
        wall_collisions=CollisionParameters(e_n=p.wall_e_n, e_t=p.e_t, mu=p.mu),
        numerics=CollisionNumerics())
    return Scene(
        name="granular_box",
        domain=Domain(lengths=(L, L, L), cells=(2, 2, 2)),
        liquid=None,
        particles=particles,
        gravity=(0.0, 0.0, -p.gravity),
        time=TimeControl(end_time=p.end_time, dt=p.dt),
        numerics=Numerics(precision="float64"),   # the dt array; the particle state is float64 anyway
        output=OutputControl(field_interval=p.field_interval or None, sync_interval=10),
    )


def enskog_frequency(phi: float, d: float, temperature: float) -> float:
    """Collisions per particle per second of elastic hard spheres at solids fraction phi,
    diameter d [m], granular temperature T [m^2/s^2]: 24 phi g0 / d sqrt(T / pi), with the
    Carnahan-Starling contact value g0 = (1 - phi/2) / (1 - phi)^3."""
    g0 = (1.0 - phi / 2.0) / (1.0 - phi) ** 3
    return 24.0 * phi * g0 / d * math.sqrt(temperature / math.pi)


def metrics(sim, p) -> dict:
    stage = sim.stage("particles")
    history = stage.history
    last = history[-1]
    energy = last["kinetic_energy"] + last["rotational_energy"]
    e0 = stage.initial_energy
    n = stage.count
    phi = n * math.pi * p.diameter ** 3 / 6.0 / side(p) ** 3
    # second half of the run: collisions counted against omega_E(T) integrated over the syncs
    half = [h for h in history if h["time"] >= 0.5 * last["time"]]
    measured = expected = span = 0.0
    for a, b in zip(half, half[1:]):
        dt = b["time"] - a["time"]
        measured += b["collisions"] - a["collisions"]
        omega = 0.5 * (enskog_frequency(phi, p.diameter, a["granular_temperature"])
                       + enskog_frequency(phi, p.diameter, b["granular_temperature"]))
        expected += 0.5 * n * omega * dt
        span += dt
    totals = stage.summary()
    return {
        "energy_error": abs(energy - e0) / e0,
        "energy_ratio": energy / e0,
        "collision_frequency": 2.0 * measured / (n * span) if span > 0 else float("nan"),
        "enskog_frequency": 2.0 * expected / (n * span) if span > 0 else float("nan"),
        "collision_frequency_error": abs(measured / expected - 1.0) if expected > 0 else float("nan"),
        "collisions_per_particle": 2.0 * totals["collisions"] / n,
        "max_overlap": totals["max_overlap"],
    }
