"""A single gas bubble rising in a quiescent viscous liquid: the project's main job.

Deen, van Sint Annaland & Kuipers, "Single gas bubbles", Table 3 case a (no particles):
a column of 0.04 m x 0.04 m x 0.10 m on 40 x 40 x 100 cells (dx = 1 mm), a spherical
bubble of diameter d = 0.02 m released at (0.02, 0.02, 0.02) m in liquid at rest,
rho_l = 1000 kg/m^3, mu_l = 0.1 Pa s, rho_g = 10 kg/m^3, mu_g = 0.001 Pa s (density and
viscosity ratios 100), sigma = 0.1 N/m, g = 9.81 m/s^2, free-slip walls, to t = 0.3 s.

Dimensionless groups (eqs 19-20, derived here from the parameters and logged):
Eo = g (rho_l - rho_g) d^2 / sigma = 38.8 and M = g mu_l^4 (rho_l - rho_g) / (rho_l^2 sigma^3)
= 9.71e-4.  Grace's diagram gives Re = rho_l U d / mu_l of about 60 for an unbounded liquid;
the paper computes Re = 46 on this grid, lower because the column is only two diameters
wide.  That is the reference of ``reynolds_error``.

Parameters: ``resolution`` is the number of cells per bubble diameter (20 in the paper:
dx = d / resolution), and the cells follow the lengths (2 x 2 x 5 resolution at the
default ``width`` 0.04 m and ``height`` 0.10 m).

Time step.  Default: adaptive, the device-side step limited by the convective ``cfl`` (0.5,
the split VOF's bound), the explicit viscous limit and the capillary limit
sqrt((rho_l + rho_g) dx^3 / (4 pi sigma)) times ``capillary_safety`` (9.0e-4 s on the paper's
grid).  ``--set dt=1e-4`` is the paper's fixed step.  Why adaptive: on the paper's grid the
convective limit binds (dt ~ 4-5e-4 s once the bubble rises), the run takes 733 steps instead of
3000, and Re agrees within 0.2 % (46.65 adaptive, 46.55 at dt = 1e-4; README), so the paper's
step buys no accuracy for 4x the work.  A fixed dt over the capillary or the explicit viscous
limit is refused with the limit in the message.

Metrics (summary.json):
- ``reynolds``: rho_l U d_e / mu_l, U the bubble's gas-volume-weighted vertical velocity
  and d_e its equivalent diameter, time-averaged over t in [0.15, 0.25] s (the paper's
  terminal window); a run that ends before 0.25 s averages over the last third of the run
  instead (``reynolds_window_start`` / ``_end`` say which window was used);
- ``reynolds_error`` = |Re / 46 - 1| (for ``study``: error against run time);
- ``reynolds_initial_diameter``: rho_l U d / mu_l with the initial diameter d (the two differ
  where the bubble has shed satellites: coarse grids pinch small bubbles off its rim);
- ``main_bubble_volume_fraction``: the largest bubble's share of the gas at the end;
- ``rise_velocity`` [m/s] over the same window; ``rise_velocity_centroid`` [m/s], the
  slope of the centroid height over the window (a check of the volume-weighted velocity);
- ``gas_volume_drift`` (V - V_0) / V_0 at the end, ``max_abs_gas_volume_drift``;
- ``eotvos``, ``morton`` of the parameters; ``aspect_ratio`` (vertical over horizontal
  semi-axis from the second moments, < 1 for the oblate bubble) and ``final_height`` [m]
  of the centroid at the end; ``bubble_count`` at the end (1 unless the bubble broke up).

Particles (cases b-f): ``particles`` = N_p (20,000 ... 100,000) solid spheres of
400 um and 3000 kg/m^3, at rest and random over the bottom ``suspension_height`` = 0.04 m
outside the bubble (:mod:`warpvofdp.paper.suspension`, which also defines V_s and V_b); then the
metrics add ``drift_volume`` X_d (eq 22) at the end and ``drift_volume_at`` at 0.3 s,
``drift_particles`` N_d, ``solids_fraction`` eps_s = N_p V_p / V_s and ``particles``.

The scene is built in :func:`make_scene` so that a later variant (particles) adds
to the same scene.
"""
import logging
import math

import numpy as np

from warpvofdp.paper import suspension
from warpvofdp.analysis.bubble_series import largest_bubble_series, time_average
from warpvofdp.scene.params import Param
from warpvofdp.scene import Boundaries, Domain, FreeSlip, Fluid, Numerics, OutputControl, Scene, TimeControl
from warpvofdp.scene.shapes import Sphere, VOFOptions
from warpvofdp.scene.surface import SurfaceTensionOptions

logger = logging.getLogger(__name__)

PAPER_REYNOLDS = 46.0   # computed by the paper on 40 x 40 x 100 (Grace's diagram: ~60)
WINDOW = (0.15, 0.25)   # [s] terminal-velocity window of the reynolds metric

#: the parameter `python -m warpvofdp study` refines (its description says what it counts)
STUDY_PARAMETER = "resolution"

PARAMETERS = (
    Param("resolution", 20, "cells", "cells per bubble diameter (paper: 20, dx = 1 mm)", int, minimum=2),
    Param("end_time", 0.3, "s", "simulated time", minimum=0.0, exclusive_minimum=True),
    Param("diameter", 0.02, "m", "initial bubble diameter d", minimum=0.0, exclusive_minimum=True),
    Param("width", 0.04, "m", "side of the square column (cells scale with it)", minimum=0.0,
          exclusive_minimum=True),
    Param("height", 0.10, "m", "height of the column", minimum=0.0, exclusive_minimum=True),
    Param("release_height", 0.02, "m", "initial height of the bubble centre", minimum=0.0,
          exclusive_minimum=True),
    Param("rho_liquid", 1000.0, "kg/m^3", "liquid density", minimum=0.0, exclusive_minimum=True),
    Param("mu_liquid", 0.1, "Pa s", "liquid viscosity", minimum=0.0, exclusive_minimum=True),
    Param("rho_gas", 10.0, "kg/m^3", "gas density", minimum=0.0, exclusive_minimum=True),
    Param("mu_gas", 0.001, "Pa s", "gas viscosity", minimum=0.0, exclusive_minimum=True),
    Param("sigma", 0.1, "N/m", "surface tension", minimum=0.0, exclusive_minimum=True),
    Param("gravity", 9.81, "m/s^2", "gravitational acceleration (along -z)", minimum=0.0, exclusive_minimum=True),
    Param("dt", 0.0, "s", "fixed time step (the paper's: 1e-4); 0: adaptive (cfl, viscous, capillary limits)",
          minimum=0.0),
    Param("cfl", 0.5, "-", "convective Courant number of the adaptive step", minimum=0.0,
          exclusive_minimum=True, maximum=0.5),
    Param("capillary_safety", 1.0, "-", "adaptive dt at most this fraction of the capillary limit", minimum=0.0,
          exclusive_minimum=True, maximum=1.0),
    Param("viscous", "explicit", "-", "viscous stress: explicit (paper) or implicit (backward Euler)", str,
          choices=("explicit", "implicit")),
    Param("surface_force", "csf", "-", "csf (the paper, eq 8) or balanced (height functions)", str,
          choices=("csf", "balanced")),
    Param("smoothing_kernel", "polynomial", "-", "D of eq 14: polynomial (eq 16), cosine (eq 15), biweight", str,
          choices=("polynomial", "cosine", "biweight")),
    Param("smoothing_width", 2.0, "cells", "h / dx of the smoothing kernel", minimum=1.0, maximum=8.0),
    Param("normal", "youngs", "-", "PLIC normal: youngs (the paper, eq 10) or myc", str, choices=("youngs", "myc")),
    Param("viscosity_average", "harmonic", "-", "mixture viscosity: harmonic (eq 5) or linear", str,
          choices=("harmonic", "linear")),
    Param("field_interval", 0.05, "s", "time between field snapshots; 0: first and last only", minimum=0.0),
    Param("sync_interval", 20, "steps", "steps between diagnostics syncs (bubble table rows)", int, minimum=1),
) + suspension.PARAMETERS   # particles, particle_diameter, particle_density, suspension_height, particle_seed


def dimensionless(p) -> dict:
    """Eo, M (eqs 19-20) of the parameters, and the Reynolds number of 1 m/s."""
    drho = p.rho_liquid - p.rho_gas
    return {"eotvos": p.gravity * drho * p.diameter**2 / p.sigma,
            "morton": p.gravity * p.mu_liquid**4 * drho / (p.rho_liquid**2 * p.sigma**3)}


def cells(p) -> tuple[int, int, int]:
    """Cells along x, y, z: the lengths over dx = diameter / resolution."""
    dx = p.diameter / p.resolution
    return tuple(max(1, int(round(L / dx))) for L in (p.width, p.width, p.height))


def make_scene(p, name: str = "single_bubble", **extra) -> Scene:
    """The scene of the parameters ``p``; ``extra`` scene fields (e.g. particles) are added."""
    n = cells(p)
    liquid = Fluid(density=p.rho_liquid, viscosity=p.mu_liquid)
    gas = Fluid(density=p.rho_gas, viscosity=p.mu_gas)
    centre = (0.5 * p.width, 0.5 * p.width, p.release_height)
    return Scene(
        name=name,
        domain=Domain(lengths=(p.width, p.width, p.height), cells=n),
        liquid=liquid,
        gas=gas,
        surface_tension=p.sigma,
        interface=(Sphere(centre=centre, radius=0.5 * p.diameter),),
        vof=VOFOptions(normal=p.normal, viscosity_average=p.viscosity_average),
        surface=SurfaceTensionOptions(surface_force=p.surface_force, smoothing_kernel=p.smoothing_kernel,
                                      smoothing_width=p.smoothing_width),
        boundaries=Boundaries(*(FreeSlip() for _ in range(6))),
        gravity=(0.0, 0.0, -p.gravity),
        time=TimeControl(end_time=p.end_time, dt=p.dt or None, cfl=p.cfl, viscous=p.viscous,
                         dt_max=p.capillary_safety * capillary_limit(p)),
        numerics=Numerics(),
        output=OutputControl(field_interval=p.field_interval or None, sync_interval=p.sync_interval),
        **extra,
    )


def capillary_limit(p) -> float:
    """Brackbill's limit sqrt((rho_l + rho_g) dx^3 / (4 pi sigma)) [s] on this grid."""
    dx = min(L / c for L, c in zip((p.width, p.width, p.height), cells(p)))
    return math.sqrt((p.rho_liquid + p.rho_gas) * dx**3 / (4.0 * math.pi * p.sigma))


def build(p) -> Scene:
    groups = dimensionless(p)
    bubble = ((0.5 * p.width, 0.5 * p.width, p.release_height), 0.5 * p.diameter)
    scene = make_scene(p, **suspension.scene_particles(p, (p.width, p.width, p.height), [bubble],
                                                       math.pi * p.diameter**3 / 6.0))
    logger.info("single bubble: d = %.4g m on %d x %d x %d cells (%d per diameter), Eo = %.3g, M = %.3g; "
                "dt %s (capillary limit %.3g s)", p.diameter, *scene.domain.cells, p.resolution,
                groups["eotvos"], groups["morton"], f"{p.dt:.3g} s fixed" if p.dt else "adaptive",
                capillary_limit(p))
    return scene


def terminal_window(times: np.ndarray) -> tuple[float, float]:
    """[t0, t1] of the Reynolds average: the paper's window, or the last third of the run."""
    if times.size and times[-1] >= WINDOW[1]:
        return WINDOW
    end = float(times[-1]) if times.size else 0.0
    return (2.0 / 3.0 * end, end)


def metrics(sim, p) -> dict:
    vof = sim.stage("vof")
    series = largest_bubble_series(vof.bubble_history)
    groups = dimensionless(p)
    out = {**groups, "gas_volume_drift": vof.summary()["gas_volume_drift"],
           "max_abs_gas_volume_drift": vof.summary()["max_abs_gas_volume_drift"]}
    out.update(suspension.drift_metrics(sim, p, at_time=0.3))   # X_d (eq 22) with particles, else nothing
    t = series.get("time", np.zeros(0))
    if t.size == 0:
        return out
    t0, t1 = terminal_window(t)
    sel = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    re = time_average(t, series["reynolds"], t0, t1)
    rise = time_average(t, series["rise_velocity"], t0, t1)
    slope = float(np.polyfit(t[sel], series["z"][sel], 1)[0]) if sel.sum() >= 2 else math.nan
    last = vof.last_bubbles
    out.update({"reynolds": re, "reynolds_error": abs(re / PAPER_REYNOLDS - 1.0), "rise_velocity": rise,
                "reynolds_initial_diameter": p.rho_liquid * rise * p.diameter / p.mu_liquid,
                "main_bubble_volume_fraction": float(np.max(last["volume"]) / np.sum(last["volume"])),
                "rise_velocity_centroid": slope, "reynolds_window_start": t0, "reynolds_window_end": t1,
                "aspect_ratio": float(series["aspect_ratio"][-1]), "final_height": float(series["z"][-1]),
                "bubble_count": float(len(last.get("id", ())))})
    logger.info("single bubble: Re = %.2f over t in [%.3g, %.3g] s (paper 46, Grace ~60), error %.1f %% (%.2f with "
                "the initial diameter); U = %.4g m/s (centroid slope %.4g m/s); Eo = %.3g, M = %.3g; aspect ratio "
                "%.3f at t = %.3g s; %d bubble(s), the largest holding %.1f %% of the gas; gas volume drift %.2e",
                re, t0, t1, 100 * out["reynolds_error"], out["reynolds_initial_diameter"], rise, slope,
                groups["eotvos"], groups["morton"], out["aspect_ratio"], float(t[-1]), len(last["volume"]),
                100 * out["main_bubble_volume_fraction"], out["gas_volume_drift"])
    return out


def slice_field(sim, fields):
    """F on the mid-plane normal to y (the bubble's cross-section)."""
    F = fields["liquid_fraction"]
    return "liquid_fraction_xz_mid", F[:, F.shape[1] // 2, :]
