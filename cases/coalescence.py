"""Two gas bubbles rising in line or obliquely, and the leading bubble alone: coalescence.

Deen, van Sint Annaland & Kuipers, "Multiple gas bubbles", Figs 7-8 (after van Sint Annaland
et al. 2005 and the experiments of Brereton & Korotney 1991): a square column of
0.04 m x 0.04 m x 0.08 m on 80 x 80 x 160 cells (dx = 0.5 mm), dt = 5e-5 s, free-slip walls,
liquid at rest, two initially spherical bubbles of d = 0.010 m whose centres are three
radii apart vertically.  ``layout``:

- ``coaxial``: bubbles at (0.020, 0.020, 0.010) and (0.020, 0.020, 0.025) m (Fig 7);
- ``oblique``: at (0.020, 0.020, 0.025) and (0.028, 0.020, 0.010) m, the lower one shifted
  1.6 radii along x (Fig 8);
- ``leading``: the upper bubble (0.020, 0.020, 0.025) m alone (the bottom rows of Figs 7-8).

(``separation``, 3 radii by default, moves the trailing bubble: a smaller one makes a cheap
coalescence test.)

One file with a ``layout`` parameter (rather than three files) keeps the three runs
identical in everything else.

Physics: Eo = g (rho_l - rho_g) d^2 / sigma = 16 and M = g mu_l^4 (rho_l - rho_g) /
(rho_l^2 sigma^3) = 2e-4 of the single bubbles, density and viscosity ratios 100; with
rho_l = 1000 kg/m^3 and g = 9.81 m/s^2 the case derives sigma = g drho d^2 / Eo = 0.0607 N/m
and mu_l = (M rho_l^2 sigma^3 / (g drho))^(1/4) = 0.0463 Pa s (logged).  The paper's
leading-bubble Re = rho_l U d / mu_l is 40 (experiment 43, Grace's diagram 50); the
trailing bubble catches up in the leading bubble's wake and the two merge between the
0.10 s and 0.15 s snapshots (co-axial).

``resolution`` is cells per bubble diameter (20 on the paper's grid); coarse runs
(resolution 10: 40 x 40 x 80) are cheap.  ``dt`` defaults to the paper's 5e-5 s at every
resolution (under the capillary limit, 4.1e-4 s at 20 cells per diameter, and the explicit
viscous limit); 0 makes it adaptive.

Metrics (summary.json):
- ``leading_reynolds``: rho_l U d_e / mu_l of the leading bubble (the upper one: its id is
  followed from sync to sync), time-averaged over t in [0.05, 0.10] s and before the merge
  (a merge or the end of the run after 0.075 s cuts the window there; earlier: the last
  third of the time before it); ``reynolds_error`` = |Re / 40 - 1|;
  ``leading_rise_velocity`` [m/s];
- ``merge_time`` [s]: the first sync at which the bubbles of more than a quarter of the
  initial bubble volume are one, after having been two (NaN without a merge, or for
  ``leading``); ``merged`` 1/0; ``final_count``: bubbles of any size at the end;
- ``trailing_reynolds_max``: the largest Re of the trailing bubble before the merge (it
  accelerates in the wake);
- ``gas_volume_drift``; ``eotvos``, ``morton``, ``sigma``, ``mu_liquid`` of the set-up.
The per-bubble time series (id, volume, centroid, velocity, Re, aspect ratio per sync)
are the VOF stage's ``/bubbles`` table in the HDF5 file.

In a suspension (Fig 9): ``particles`` = N_p particles at rest over the bottom
``suspension_height`` (:mod:`warpvofdp.paper.suspension`); the metrics then add ``drift_volume``
X_d (eq 22, V_b the volume of one bubble) and ``drift_particles`` at the end.
"""
import logging
import math

import numpy as np

from warpvofdp.paper import suspension
from warpvofdp.analysis.bubble_series import time_average
from warpvofdp.scene.params import Param
from warpvofdp.scene import Boundaries, Domain, FreeSlip, Fluid, Numerics, OutputControl, Scene, TimeControl
from warpvofdp.scene.shapes import Sphere, VOFOptions
from warpvofdp.scene.surface import SurfaceTensionOptions

logger = logging.getLogger(__name__)

PAPER_REYNOLDS = 40.0              # the paper's leading bubble (experiment 43, Grace 50)
LEADING_WINDOW = (0.05, 0.10)      # [s] averaging window of the leading-bubble Re
UPPER = (0.020, 0.020, 0.025)      # [m] the leading bubble's centre in every layout
#: the trailing bubble's x offset from the leading one in radii (None: no trailing bubble)
LAYOUTS = {"coaxial": 0.0, "oblique": 1.6, "leading": None}
LENGTHS = (0.04, 0.04, 0.08)       # [m] the column

#: the parameter `python -m warpvofdp study` refines (its description says what it counts)
STUDY_PARAMETER = "resolution"

PARAMETERS = (
    Param("layout", "coaxial", "-", "coaxial (Fig 7), oblique (Fig 8) or leading (the upper bubble alone)", str,
          choices=tuple(LAYOUTS)),
    Param("resolution", 20, "cells", "cells per bubble diameter (paper: 20, 80 x 80 x 160)", int, minimum=2),
    Param("end_time", 0.2, "s", "simulated time (the paper's snapshots: 0.05, 0.10, 0.15 s)", minimum=0.0,
          exclusive_minimum=True),
    Param("diameter", 0.010, "m", "initial bubble diameter", minimum=0.0, exclusive_minimum=True),
    Param("separation", 3.0, "radii", "vertical distance of the two centres (paper: 3 radii; > 2)", minimum=2.0,
          exclusive_minimum=True),
    Param("eotvos", 16.0, "-", "Eo = g drho d^2 / sigma (sets sigma)", minimum=0.0, exclusive_minimum=True),
    Param("morton", 2e-4, "-", "M = g mu_l^4 drho / (rho_l^2 sigma^3) (sets mu_l)", minimum=0.0,
          exclusive_minimum=True),
    Param("rho_liquid", 1000.0, "kg/m^3", "liquid density", minimum=0.0, exclusive_minimum=True),
    Param("density_ratio", 100.0, "-", "rho_l / rho_g", minimum=1.0),
    Param("viscosity_ratio", 100.0, "-", "mu_l / mu_g", minimum=0.0, exclusive_minimum=True),
    Param("gravity", 9.81, "m/s^2", "gravitational acceleration (along -z)", minimum=0.0, exclusive_minimum=True),
    Param("dt", 5e-5, "s", "fixed time step (paper: 5e-5); 0: adaptive", minimum=0.0),
    Param("cfl", 0.5, "-", "convective Courant number of the adaptive step", minimum=0.0,
          exclusive_minimum=True, maximum=0.5),
    Param("viscous", "explicit", "-", "viscous stress: explicit (paper) or implicit (backward Euler)", str,
          choices=("explicit", "implicit")),
    Param("surface_force", "csf", "-", "csf (the paper, eq 8) or balanced (height functions)", str,
          choices=("csf", "balanced")),
    Param("normal", "youngs", "-", "PLIC normal: youngs (the paper, eq 10) or myc", str, choices=("youngs", "myc")),
    Param("field_interval", 0.05, "s", "time between field snapshots; 0: first and last only", minimum=0.0),
    Param("sync_interval", 20, "steps", "steps between diagnostics syncs (bubble table rows)", int, minimum=1),
) + suspension.PARAMETERS   # particles, particle_diameter, particle_density, suspension_height, particle_seed


def properties(p) -> dict:
    """sigma [N/m], mu_l, mu_g [Pa s], rho_g [kg/m^3] from Eo, M and the ratios."""
    rho_g = p.rho_liquid / p.density_ratio
    drho = p.rho_liquid - rho_g
    sigma = p.gravity * drho * p.diameter**2 / p.eotvos
    mu_l = (p.morton * p.rho_liquid**2 * sigma**3 / (p.gravity * drho)) ** 0.25
    return {"sigma": sigma, "mu_liquid": mu_l, "mu_gas": mu_l / p.viscosity_ratio, "rho_gas": rho_g}


def cells(p) -> tuple[int, int, int]:
    dx = p.diameter / p.resolution
    return tuple(max(1, int(round(L / dx))) for L in LENGTHS)


def centres(p) -> tuple:
    """Bubble centres [m]: the leading one at UPPER, the trailing one ``separation`` radii below
    it and shifted along x by the layout's offset (coaxial 0, oblique 1.6 radii)."""
    offset = LAYOUTS[p.layout]
    if offset is None:
        return (UPPER,)
    R = 0.5 * p.diameter
    return (UPPER, (UPPER[0] + offset * R, UPPER[1], UPPER[2] - p.separation * R))


def make_scene(p, **extra) -> Scene:
    """The scene of ``p``; ``extra`` scene fields (e.g. particles) are added."""
    props = properties(p)
    bubbles = tuple(Sphere(centre=c, radius=0.5 * p.diameter) for c in centres(p))
    return Scene(
        name=f"coalescence_{p.layout}",
        domain=Domain(lengths=LENGTHS, cells=cells(p)),
        liquid=Fluid(density=p.rho_liquid, viscosity=props["mu_liquid"]),
        gas=Fluid(density=props["rho_gas"], viscosity=props["mu_gas"]),
        surface_tension=props["sigma"],
        interface=bubbles,
        vof=VOFOptions(normal=p.normal),
        surface=SurfaceTensionOptions(surface_force=p.surface_force),
        boundaries=Boundaries(*(FreeSlip() for _ in range(6))),
        gravity=(0.0, 0.0, -p.gravity),
        time=TimeControl(end_time=p.end_time, dt=p.dt or None, cfl=p.cfl, viscous=p.viscous),
        numerics=Numerics(),
        output=OutputControl(field_interval=p.field_interval or None, sync_interval=p.sync_interval),
        **extra,
    )


def build(p) -> Scene:
    props = properties(p)
    bubbles = [(c, 0.5 * p.diameter) for c in centres(p)]
    scene = make_scene(p, **suspension.scene_particles(p, LENGTHS, bubbles, math.pi * p.diameter**3 / 6.0))
    logger.info("coalescence (%s): d = %.4g m on %d x %d x %d cells, Eo = %.3g, M = %.3g -> sigma = %.4g N/m, "
                "mu_l = %.4g Pa s (rho_g %.4g kg/m^3, mu_g %.4g Pa s); capillary limit %.3g s", p.layout, p.diameter,
                *scene.domain.cells, p.eotvos, p.morton, props["sigma"], props["mu_liquid"], props["rho_gas"],
                props["mu_gas"], scene.capillary_dt_limit())
    return scene


def _window(times: np.ndarray, window) -> tuple[float, float]:
    """``window``, cut at the last time if that ends at least half of it; else the last third."""
    end = float(times[-1]) if times.size else 0.0
    if end >= window[1]:
        return window
    if end >= 0.5 * (window[0] + window[1]):
        return (window[0], end)
    return (2.0 / 3.0 * end, end)


def analyse(history, bubble_volume: float, initial_bubbles: int) -> dict:
    """Leading-bubble Re and the merge time from the VOF stage's per-sync tables.

    The leading bubble is the highest bubble of the first sync; its id is followed (the merged
    bubble keeps one of the two ids).  Its Re is time-averaged over LEADING_WINDOW, cut at the
    merge: only the syncs where the followed bubble still holds less than 1.5 bubble volumes
    count (a merge inside the window shortens it; a merge before it: the last third of the
    time before the merge).  "Big" bubbles are those above a quarter of ``bubble_volume``."""
    first = next((t for t in history if len(t["id"])), None)
    if first is None:
        return {}
    lead_id = first["id"][int(np.argmax(first["z"]))]
    trail_id = first["id"][int(np.argmin(first["z"]))] if initial_bubbles > 1 else None
    t_lead, re_lead, u_lead, re_trail = [], [], [], []
    merge_time, seen_two = math.nan, False
    for table in history:
        if not len(table["id"]):
            continue
        t = float(table["time"][0])
        big = np.count_nonzero(table["volume"] > 0.25 * bubble_volume)
        if big >= 2:
            seen_two = True
        elif big == 1 and seen_two and math.isnan(merge_time):
            merge_time = t
        if not math.isnan(merge_time):
            continue
        sel = np.nonzero(table["id"] == lead_id)[0]
        if sel.size and table["volume"][int(sel[0])] < 1.5 * bubble_volume:
            b = int(sel[0])
            t_lead.append(t)
            re_lead.append(float(table["reynolds"][b]))
            u_lead.append(float(table["rise_velocity"][b]))
        if trail_id is not None:
            st = np.nonzero(table["id"] == trail_id)[0]
            if st.size:
                re_trail.append(float(table["reynolds"][int(st[0])]))
    t_lead = np.array(t_lead)
    t0, t1 = _window(t_lead, LEADING_WINDOW)
    re = time_average(t_lead, re_lead, t0, t1)
    return {"leading_reynolds": re, "reynolds_error": abs(re / PAPER_REYNOLDS - 1.0),
            "leading_rise_velocity": time_average(t_lead, u_lead, t0, t1), "leading_window_start": t0,
            "leading_window_end": t1, "merge_time": merge_time,
            "merged": float(not math.isnan(merge_time)),
            "trailing_reynolds_max": max(re_trail) if re_trail else math.nan,
            "final_count": float(len(history[-1]["id"]))}


def metrics(sim, p) -> dict:
    vof = sim.stage("vof")
    props = properties(p)
    volume = math.pi * p.diameter**3 / 6.0
    out = {"eotvos": p.eotvos, "morton": p.morton, "sigma": props["sigma"], "mu_liquid": props["mu_liquid"],
           "gas_volume_drift": vof.summary()["gas_volume_drift"],
           "max_abs_gas_volume_drift": vof.summary()["max_abs_gas_volume_drift"]}
    out.update(analyse(vof.bubble_history, volume, len(centres(p))))
    out.update(suspension.drift_metrics(sim, p))   # X_d (eq 22, V_b = one bubble) with particles, else nothing
    if "leading_reynolds" in out:
        logger.info("coalescence (%s): leading-bubble Re = %.2f over t in [%.3g, %.3g] s (paper 40, experiment 43, "
                    "Grace 50), error %.1f %%; merge at t = %s (paper: between 0.10 and 0.15 s); %d bubble(s) at the "
                    "end; gas volume drift %.2e", p.layout, out["leading_reynolds"], out["leading_window_start"],
                    out["leading_window_end"], 100 * out["reynolds_error"],
                    "none" if math.isnan(out["merge_time"]) else f"{out['merge_time']:.4g} s", out["final_count"],
                    out["gas_volume_drift"])
    return out


def slice_field(sim, fields):
    """F on the mid-plane normal to y (both bubbles' centres lie in it)."""
    F = fields["liquid_fraction"]
    return "liquid_fraction_xz_mid", F[:, F.shape[1] // 2, :]
