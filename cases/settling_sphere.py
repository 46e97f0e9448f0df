"""One sphere released from rest in a quiescent liquid: terminal velocity of the drag law used.

The particle model of the paper (eq. 6) for a lone particle: gravity, the far-field pressure
(buoyancy), the drag of eq. 7b at eps_f -> 1 (Wen & Yu with the Schiller-Naumann C_d: then
K = 3 pi mu d (1 + 0.15 Re^0.687), Re = rho |v| d / mu; C_d = 0.44 above Re = 1000) and
the virtual mass (C_VM = 0.5).  The analytic reference is solved here from the same law:
the terminal velocity from the force balance (rho_p - rho) V g = K(v_t) v_t (bisection) and
the approach to it from (m + m_a) dv/dt = (m - rho V) g - K(v) v (RK4), whose time to 99 %
of v_t is compared with the run's.

The default is a 1 mm glass bead (2500 kg/m^3) in water: Re_t = 146, where C_d(Re) matters.
The paper's particles (400 um, 3000 kg/m^3, in its liquid of 0.1 Pa s: Re_t = 7e-6, Stokes
flow) are ``--set diameter=4e-4 --set density=3000 --set mu=0.1 --set end_time=0.2``.

``two_way`` (default) maps the particle's volume into eps_f and its reaction force into the
liquid: the particle then drags liquid along and settles faster, and sees its own volume in
eps_f (which adds drag through eps^-2.65); the difference from the analytic terminal
velocity is this self-disturbance of a point particle, a function of the cell size over the
diameter ``cell_ratio`` (the paper's is 2.5) and of Re.  ``two_way=false`` leaves the liquid
at rest: the run must then reproduce the analytic terminal velocity to round-off.
Measured (float32, 16 cells across, cell = cell_ratio d, t = 0.4 s):

    glass bead, Re_t = 146:  cell_ratio 2.5: -0.46 %   4: +0.07 %   8: +0.06 %
    paper's particle, Stokes: cell_ratio 2.5: +22 %   4: +16 %  (and slowly changing: the
    Stokeslet spreads over the whole box by diffusion; see the README)

``resolution`` is the number of cells across the box, ``cell_ratio`` the cell size in
diameters; the box is ``resolution * cell_ratio * d`` wide and twice as tall, free-slip
walls, the particle released at 85 % of the height slightly off the cell centres.  A
``study`` over resolutions widens the box at a fixed cell_ratio (the wall effect falls).
"""
import math

import numpy as np

from warpvofdp.scene.params import Param
from warpvofdp.scene.particles import ExplicitParticles, ForceModel, ParticleSet, Species
from warpvofdp.scene.coupling import Coupling
from warpvofdp.scene import Boundaries, Domain, FreeSlip, Fluid, Numerics, OutputControl, Scene, TimeControl

#: the parameter `python -m warpvofdp study` refines (its description says what it counts)
STUDY_PARAMETER = "resolution"

PARAMETERS = (
    Param("resolution", 16, "cells", "cells across the box (twice as many in height)", int, minimum=2),
    Param("cell_ratio", 4.0, "-", "cell size over the particle diameter, Delta/d_p", minimum=0.0,
          exclusive_minimum=True),
    Param("diameter", 1e-3, "m", "particle diameter", minimum=0.0, exclusive_minimum=True),
    Param("density", 2500.0, "kg/m^3", "particle density", minimum=0.0, exclusive_minimum=True),
    Param("rho", 1000.0, "kg/m^3", "liquid density", minimum=0.0, exclusive_minimum=True),
    Param("mu", 1e-3, "Pa s", "liquid viscosity", minimum=0.0, exclusive_minimum=True),
    Param("gravity", 9.81, "m/s^2", "gravity along -z", minimum=0.0, exclusive_minimum=True),
    Param("two_way", True, "-", "two-way coupling (false: the liquid does not see the particle)", bool),
    Param("lift_coefficient", 0.5, "-", "C_L of eq. 6", minimum=0.0),
    Param("virtual_mass_coefficient", 0.5, "-", "C_VM of eq. 6", minimum=0.0),
    Param("end_time", 0.4, "s", "simulated time", minimum=0.0, exclusive_minimum=True),
    Param("dt_per_tau", 0.05, "-", "largest time step in relaxation times tau_p = (m + m_a)/K(v_t)", minimum=0.0,
          exclusive_minimum=True),
    Param("cfl", 0.3, "-", "convective Courant number", minimum=0.0, exclusive_minimum=True, maximum=1.0),
    Param("field_interval", 0.0, "s", "time between snapshots; 0: first and last only", minimum=0.0),
)


def volume(p) -> float:
    return math.pi / 6.0 * p.diameter ** 3


def drag_coefficient(p, v: float) -> float:
    """K(v) [kg/s] of eq. 7b at eps = 1: 3/4 C_d rho |v| V / d, Schiller-Naumann C_d (0.44 above Re 1000)."""
    re = p.rho * v * p.diameter / p.mu
    if re < 1000.0:
        return 3.0 * math.pi * p.mu * p.diameter * (1.0 + 0.15 * re ** 0.687)
    return 0.75 * 0.44 * p.rho * v / p.diameter * volume(p)


def terminal_velocity(p) -> float:
    """|v_t| [m/s]: (rho_p - rho) V g = K(v_t) v_t, by bisection (K v grows monotonically with v)."""
    weight = abs(p.density - p.rho) * volume(p) * p.gravity
    lo, hi = 0.0, 1.0
    while drag_coefficient(p, hi) * hi < weight:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if drag_coefficient(p, mid) * mid < weight else (lo, mid)
    return 0.5 * (lo + hi)


def relaxation_time(p) -> float:
    """tau_p = (m + m_a) / K(v_t) [s]."""
    m = p.density * volume(p)
    return (m + p.virtual_mass_coefficient * p.rho * volume(p)) / drag_coefficient(p, terminal_velocity(p))


def analytic_time_to(p, fraction: float) -> float:
    """Time [s] at which |v| reaches ``fraction`` v_t from rest: (m + m_a) dv/dt = (m - rho V) g - K(v) v,
    RK4 at tau_p/2000 with linear interpolation of the crossing."""
    V, m = volume(p), p.density * volume(p)
    M = m + p.virtual_mass_coefficient * p.rho * V
    force = abs(m - p.rho * V) * p.gravity
    target = fraction * terminal_velocity(p)
    f = lambda v: (force - drag_coefficient(p, v) * v) / M
    h = relaxation_time(p) / 2000.0
    t, v = 0.0, 0.0
    while v < target:
        k1 = f(v)
        k2 = f(v + 0.5 * h * k1)
        k3 = f(v + 0.5 * h * k2)
        k4 = f(v + h * k3)
        v_new = v + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if v_new >= target:
            return t + h * (target - v) / (v_new - v)
        t, v = t + h, v_new
    return t


def build(p) -> Scene:
    n = p.resolution
    h = p.cell_ratio * p.diameter
    L = n * h
    release = (0.5 * L + 0.3 * h, 0.5 * L + 0.2 * h, 1.7 * L)   # off the cell centres: no symmetry by luck
    particles = ParticleSet(
        species=(Species(diameter=p.diameter, density=p.density),),
        groups=(ExplicitParticles(positions=[release]),),
        forces=ForceModel(lift_coefficient=p.lift_coefficient, virtual_mass_coefficient=p.virtual_mass_coefficient),
        coupling=Coupling(two_way=p.two_way))
    return Scene(
        name="settling_sphere",
        domain=Domain(lengths=(L, L, 2 * L), cells=(n, n, 2 * n)),
        liquid=Fluid(density=p.rho, viscosity=p.mu),
        boundaries=Boundaries(*[FreeSlip()] * 6),
        gravity=(0.0, 0.0, -p.gravity),
        particles=particles,
        time=TimeControl(end_time=p.end_time, cfl=p.cfl, dt_max=p.dt_per_tau * relaxation_time(p),
                         viscous="implicit"),
        numerics=Numerics(),
        output=OutputControl(field_interval=p.field_interval or None, sync_interval=2),
    )


def speed_history(sim, p) -> tuple[np.ndarray, np.ndarray]:
    """(times [s], |v| [m/s]) of the particle at every sync, from its kinetic energy, with (0, 0) first."""
    stage = sim.stage("particles")
    m = p.density * volume(p)
    t = np.array([0.0] + [h["time"] for h in stage.history])
    v = np.array([0.0] + [math.sqrt(2.0 * h["kinetic_energy"] / m) for h in stage.history])
    return t, v


def crossing(t: np.ndarray, v: np.ndarray, target: float) -> float:
    k = int(np.argmax(v >= target))
    if v[k] < target:
        return float("nan")
    return float(t[k - 1] + (t[k] - t[k - 1]) * (target - v[k - 1]) / (v[k] - v[k - 1]))


def metrics(sim, p) -> dict:
    t, v = speed_history(sim, p)
    vt = terminal_velocity(p)
    final = float(v[-1])
    velocity = -sim.stage("particles").v.numpy()[0, 2]
    t99 = crossing(t, v, 0.99 * final)
    t99_exact = analytic_time_to(p, 0.99)
    return {
        "terminal_velocity": float(velocity),
        "analytic_terminal_velocity": vt,
        "terminal_velocity_error": abs(velocity / vt - 1.0),
        "terminal_velocity_rel_diff": velocity / vt - 1.0,
        "time_to_99": t99,
        "analytic_time_to_99": t99_exact,
        "time_to_99_rel_diff": t99 / t99_exact - 1.0,
        "cell_to_diameter": p.cell_ratio,
        "reynolds": p.rho * vt * p.diameter / p.mu,
        "relaxation_time": relaxation_time(p),
        "fall_distance": float(np.trapezoid(v, t)),
    }
