"""The paper's suspension under rising bubbles: scene building and the drift-volume metrics.

Deen, van Sint Annaland & Kuipers, "Single gas bubbles" (Table 3) and "Multiple gas
bubbles": N_p solid particles, initially at rest, "randomly distributed over the bottom
section of the domain, excluding the volume occupied by the gas bubble", in a quiescent
liquid; 400 um, 3000 kg/m^3, collision parameters e_n = 0.9, e_t = 0.33, mu = 0.10; the
bottom section is 0.04 m high (so that 100,000 particles give the paper's solids fraction
0.0525 in the 0.04 m x 0.04 m column).  The bubble cases call :func:`scene_particles` with
their parameters and bubbles, and add :func:`drift_metrics` to their metrics; the shared
parameters are :data:`PARAMETERS`.

Definitions used everywhere (cases, the ``paper`` report):

- ``V_s``, the suspension volume of eq 22, is the whole bottom layer, height x cross-section
  (6.4e-5 m^3 in the paper's column).  The paper's solids fraction of case f,
  eps_s = N_p V_p / V_s = 0.0525, is only reproduced with this V_s (the layer minus the
  bubble, 5.98e-5 m^3, would give 0.056), so eq 22 uses the same V_s.
- ``V_b`` is the initial volume of ONE bubble, pi d^3 / 6 (the paper's bubbles of a case all
  have the same d): with two bubbles X_d is still the drift per bubble volume, so the three
  coalescence cases compare N_d directly.
- ``N_d`` counts the particles whose centre is above the initial top of the suspension.

The particles interact with the bubbles through the fluid only, as in the paper: they feel
the local mixture (a particle in a gas cell feels the gas: eq 6 with rho, mu interpolated),
their volume enters eps_f and their reaction force the momentum equation, and the VOF
advection carries the fluid fraction (:mod:`warpvofdp.kernels.vof_fraction`); there is no
contact force between a particle and the interface (no capillary or film model).
"""
from __future__ import annotations

import math

import numpy as np

from warpvofdp.scene.drift import DriftZone
from warpvofdp.scene.params import Param
from warpvofdp.scene.particles import CollisionParameters, ExcludedSphere, ParticleSet, RandomParticles, Species

PAPER_DIAMETER = 400e-6          # [m]
PAPER_DENSITY = 3000.0           # [kg/m^3]
PAPER_COLLISIONS = CollisionParameters(e_n=0.9, e_t=0.33, mu=0.10)
PAPER_HEIGHT = 0.04              # [m] the suspension layer
PAPER_COUNTS = {"a": 0, "b": 20_000, "c": 40_000, "d": 60_000, "e": 80_000, "f": 100_000}

PARAMETERS = (
    Param("particles", 0, "-", "N_p, particles of the suspension (paper cases a-f: 0, 20000, 40000, 60000, 80000, "
                               "100000); 0: no particles", int, minimum=0),
    Param("particle_diameter", PAPER_DIAMETER, "m", "particle diameter (paper: 400e-6)", minimum=0.0,
          exclusive_minimum=True),
    Param("particle_density", PAPER_DENSITY, "kg/m^3", "particle density (paper: 3000)", minimum=0.0,
          exclusive_minimum=True),
    Param("suspension_height", PAPER_HEIGHT, "m", "the suspension fills the column up to this height (paper: 0.04)",
          minimum=0.0, exclusive_minimum=True),
    Param("particle_seed", 0, "-", "seed of the random placement", int, minimum=0),
)


def sphere_volume(diameter: float) -> float:
    """pi d^3 / 6 [m^3]."""
    return math.pi * diameter ** 3 / 6.0


def suspension_volume(lengths, height: float) -> float:
    """V_s = height x cross-section [m^3] of a column of ``lengths`` (x, y, z) [m]."""
    return float(height) * float(lengths[0]) * float(lengths[1])


def solids_fraction(count: int, diameter: float, volume: float) -> float:
    """eps_s = N_p V_p / V_s [-]."""
    return count * sphere_volume(diameter) / volume


def make_particles(count: int, lengths, height: float, bubbles, bubble_volume: float,
                   diameter: float = PAPER_DIAMETER, density: float = PAPER_DENSITY, seed: int = 0,
                   origin=(0.0, 0.0, 0.0)) -> ParticleSet:
    """``count`` particles at rest, random and non-overlapping over the bottom ``height`` [m] of
    the column ``origin`` .. ``origin + lengths``, outside the spheres ``bubbles`` ((centre, radius)
    pairs [m]), with the paper's collision parameters (particle-particle and wall) and the eq-22
    drift zone above ``height``.  Random sequential addition (``method="rsa"``: the paper's
    solids fractions are below 0.06)."""
    o = np.asarray(origin, dtype=np.float64)
    lo = tuple(o)
    hi = (o[0] + lengths[0], o[1] + lengths[1], o[2] + height)
    exclude = tuple(ExcludedSphere(tuple(map(float, c)), float(r)) for c, r in bubbles)
    group = RandomParticles(lo=lo, hi=hi, count=int(count), exclude=exclude, method="rsa", seed=int(seed))
    zone = DriftZone(top=float(o[2] + height), suspension_volume=suspension_volume(lengths, height),
                     bubble_volume=float(bubble_volume))
    return ParticleSet(species=(Species(diameter, density, name="solid"),), groups=(group,),
                       collisions=PAPER_COLLISIONS, wall_collisions=PAPER_COLLISIONS, drift_zone=zone)


def scene_particles(p, lengths, bubbles, bubble_volume: float, origin=(0.0, 0.0, 0.0)) -> dict:
    """The scene fields of the suspension of the case parameters ``p`` (:data:`PARAMETERS`):
    ``{"particles": ParticleSet}``, or ``{}`` when ``p.particles`` is 0."""
    if not p.particles:
        return {}
    return {"particles": make_particles(p.particles, lengths, p.suspension_height, bubbles, bubble_volume,
                                        p.particle_diameter, p.particle_density, p.particle_seed, origin)}


def drift_count(positions: np.ndarray, top: float, axis: int = 2) -> int:
    """N_d: the particles of ``positions`` (n, 3) [m] whose centre lies above ``top`` [m]."""
    return int(np.count_nonzero(np.asarray(positions)[:, axis] > top))


def drift_volume(positions: np.ndarray, zone: DriftZone) -> float:
    """X_d = N_d V_s / (N_p V_b) of ``positions`` (n, 3) (eq 22), N_p = len(positions)."""
    return drift_count(positions, zone.top, zone.axis) * zone.scale(len(positions))


def value_at(times: np.ndarray, values: np.ndarray, t: float) -> float:
    """``values`` at time ``t`` [s], linear between the two samples around it; NaN outside."""
    times, values = np.asarray(times, float), np.asarray(values, float)
    if times.size == 0 or t < times[0] - 1e-12 or t > times[-1] + 1e-12:
        return math.nan
    return float(np.interp(t, times, values))


def drift_metrics(sim, p, at_time: float | None = None) -> dict:
    """The case metrics of the drift stage of ``sim`` (empty without particles): ``particles``
    N_p, ``solids_fraction`` eps_s = N_p V_p / V_s, ``drift_particles`` and ``drift_volume`` at the
    end, and ``drift_volume_at`` X_d at ``at_time`` [s] (NaN if the run ended before)."""
    if not sim.has_stage("drift"):
        return {}
    stage = sim.stage("drift")
    end = stage.summary()
    out = {"particles": float(stage.count),
           "solids_fraction": solids_fraction(stage.count, p.particle_diameter, stage.zone.suspension_volume),
           "drift_particles": end["drift_particles"], "drift_volume": end["drift_volume"]}
    if at_time is not None:
        h = stage.history
        out["drift_volume_at"] = value_at([r["time"] for r in h], [r["drift_volume"] for r in h], at_time)
        out["drift_volume_time"] = float(at_time)
    return out
