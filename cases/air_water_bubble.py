"""An air bubble rising in water: the stiff case, density ratio 1000.

A bubble of d = 3 mm (``diameter``) released from rest in a free-slip column of water,
``width`` diameters wide and ``height`` diameters tall (18: the bubble rises ~11 d by 0.12 s and must stay
clear of the lid over the averaging window), 1.5 d above the floor; water
rho_l = 1000 kg/m^3, mu_l = 1e-3 Pa s, air rho_g = 1.0 kg/m^3 (``rho_gas``; ratio 1000),
mu_g = 1.8e-5 Pa s (ratio 56), sigma = 0.072 N/m, g = 9.81 m/s^2.  Eo = 1.2, M = 2.6e-11:
an ellipsoidal bubble at Re ~ 750.

The reference is Mendelson's wave-analogy velocity U_M = sqrt(2 sigma / (rho_l d) + g d / 2)
(Mendelson 1967, AIChE J. 13, 250), which Clift, Grace & Weber (1978, ch. 7) show follows
the terminal velocities measured in pure water for d above ~1.3 mm: 0.250 m/s at 3 mm.
(Contaminated water gives ~0.15-0.2 m/s at this size, and a 3 mm bubble in pure water
zig-zags; a coarse grid rises straight.)  The run checks that the paper's velocity-form
momentum update holds at this ratio -- known to blow up where a heavy-fluid velocity is
convected into light cells -- and measures how close the rise velocity comes.

Time step: adaptive (the capillary limit sqrt((rho_l + rho_g) dx^3 / (4 pi sigma)),
1.7e-4 s at 10 cells per diameter, and the convective cfl); the viscous stress explicit (the
paper's), its limit (set by the air, whose kinematic viscosity is 18x the water's) 7.5e-4 s.

Metrics: ``rise_velocity`` [m/s], the mean gas-volume-weighted vertical velocity of the
bubble, time-averaged over the last ``window`` seconds; ``mendelson_velocity``; ``rise_velocity_error`` =
|U / U_M - 1|; ``reynolds`` (rho_l U d / mu_l); ``max_speed_end`` [m/s], the largest face
speed at the end (over the run: the per-step ``cfl`` diagnostics); ``gas_volume_drift``;
``aspect_ratio`` at the end.
"""
import logging
import math

import numpy as np

from warpvofdp.analysis.bubble_series import largest_bubble_series, time_average
from warpvofdp.scene.params import Param
from warpvofdp.scene import Boundaries, Domain, FreeSlip, Fluid, Numerics, OutputControl, Scene, TimeControl
from warpvofdp.scene.shapes import Sphere
from warpvofdp.scene.surface import SurfaceTensionOptions

logger = logging.getLogger(__name__)

#: the parameter `python -m warpvofdp study` refines (its description says what it counts)
STUDY_PARAMETER = "resolution"

PARAMETERS = (
    Param("resolution", 10, "cells", "cells per bubble diameter", int, minimum=2),
    Param("diameter", 3e-3, "m", "bubble diameter d", minimum=0.0, exclusive_minimum=True),
    Param("width", 4.0, "diameters", "side of the square column", minimum=1.5),
    Param("height", 18.0, "diameters", "height of the column (the bubble rises ~11 d in 0.12 s)", minimum=3.0),
    Param("end_time", 0.12, "s", "simulated time", minimum=0.0, exclusive_minimum=True),
    Param("window", 0.03, "s", "the rise velocity is averaged over the last window of the run", minimum=0.0,
          exclusive_minimum=True),
    Param("rho_gas", 1.0, "kg/m^3", "air density (1000 / rho_gas is the density ratio)", minimum=0.0,
          exclusive_minimum=True),
    Param("mu_gas", 1.8e-5, "Pa s", "air viscosity", minimum=0.0, exclusive_minimum=True),
    Param("sigma", 0.072, "N/m", "surface tension", minimum=0.0, exclusive_minimum=True),
    Param("surface_force", "csf", "-", "csf (the paper, eq 8) or balanced (height functions)", str,
          choices=("csf", "balanced")),
    Param("viscous", "explicit", "-", "viscous stress: explicit (paper) or implicit (backward Euler)", str,
          choices=("explicit", "implicit")),
    Param("cfl", 0.5, "-", "convective Courant number", minimum=0.0, exclusive_minimum=True, maximum=0.5),
    Param("field_interval", 0.02, "s", "time between field snapshots; 0: first and last only", minimum=0.0),
)

RHO_L, MU_L, G = 1000.0, 1e-3, 9.81


def mendelson_velocity(p) -> float:
    """U_M = sqrt(2 sigma / (rho_l d) + g d / 2) [m/s] (Mendelson 1967)."""
    return math.sqrt(2.0 * p.sigma / (RHO_L * p.diameter) + G * p.diameter / 2.0)


def build(p) -> Scene:
    d, n = p.diameter, p.resolution
    W, H = p.width * d, p.height * d
    cells = (int(round(p.width * n)), int(round(p.width * n)), int(round(p.height * n)))
    drho = RHO_L - p.rho_gas
    logger.info("air-water bubble: d = %.3g m, %d x %d x %d cells, density ratio %.4g, viscosity ratio %.3g, "
                "Eo = %.3g, M = %.3g; Mendelson's U = %.4g m/s", d, *cells, RHO_L / p.rho_gas, MU_L / p.mu_gas,
                G * drho * d**2 / p.sigma, G * MU_L**4 * drho / (RHO_L**2 * p.sigma**3), mendelson_velocity(p))
    return Scene(
        name="air_water_bubble",
        domain=Domain(lengths=(W, W, H), cells=cells),
        liquid=Fluid(density=RHO_L, viscosity=MU_L),
        gas=Fluid(density=p.rho_gas, viscosity=p.mu_gas),
        surface_tension=p.sigma,
        interface=(Sphere(centre=(W / 2, W / 2, 1.5 * d), radius=d / 2),),
        surface=SurfaceTensionOptions(surface_force=p.surface_force),
        boundaries=Boundaries(*(FreeSlip() for _ in range(6))),
        gravity=(0.0, 0.0, -G),
        time=TimeControl(end_time=p.end_time, cfl=p.cfl, viscous=p.viscous),
        numerics=Numerics(),
        output=OutputControl(field_interval=p.field_interval or None, sync_interval=20),
    )


def metrics(sim, p) -> dict:
    vof = sim.stage("vof")
    series = largest_bubble_series(vof.bubble_history)
    t, ar = series["time"], series["aspect_ratio"]
    rise = time_average(t, series["rise_velocity"], float(t[-1]) - p.window, float(t[-1]))
    um = mendelson_velocity(p)
    speed = max(float(np.abs(a.numpy()).max()) for a in sim.stage("flow").u)
    out = {"rise_velocity": rise, "mendelson_velocity": um, "rise_velocity_error": abs(rise / um - 1.0),
           "reynolds": RHO_L * rise * p.diameter / MU_L, "max_speed_end": speed,
           "gas_volume_drift": vof.summary()["gas_volume_drift"],
           "max_abs_gas_volume_drift": vof.summary()["max_abs_gas_volume_drift"], "aspect_ratio": float(ar[-1])}
    logger.info("air-water bubble: U = %.4g m/s over the last %.3g s (Mendelson %.4g m/s, %.1f %% off), Re = %.0f; "
                "max face speed at the end %.3g m/s; gas volume drift %.2e", rise, p.window, um,
                100 * out["rise_velocity_error"], out["reynolds"], speed, out["gas_volume_drift"])
    return out


def slice_field(sim, fields):
    F = fields["liquid_fraction"]
    return "liquid_fraction_xz_mid", F[:, F.shape[1] // 2, :]
