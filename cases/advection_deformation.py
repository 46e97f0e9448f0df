"""LeVeque/Enright 3-D deformation: the VOF stage alone in a prescribed velocity field.

A sphere of radius 0.15 centred at (0.35, 0.35, 0.35) in the unit cube is stretched into a
thin sheet by (LeVeque 1996; Enright et al. 2002)

    u = 2 sin^2(pi x) sin(2 pi y) sin(2 pi z) cos(pi t / T)
    v =  -sin(2 pi x) sin^2(pi y) sin(2 pi z) cos(pi t / T)
    w =  -sin(2 pi x) sin(2 pi y) sin^2(pi z) cos(pi t / T)

until t = T/2, and brought back by the reversed flow to its initial shape at t = T = 3.  No
flow is solved (``prescribed_flow``: the flow stage is not built); the face velocities are
the exact face means of the field, discretely divergence-free (warpvofdp/prescribed.py).

Time step: the Courant number ``courant`` (0.5, the bound of the Weymouth-Yue split
advection) over the field's largest speeds, dt = courant / sum_d (max|u_d| / dx_d) =
courant dx / 4: fixed over the run (24 N steps at N^3 cells for T = 3 and Courant 0.5),
so the runs of a study differ only in their resolution.

Metrics: ``shape_error`` E1 = sum_cells V_cell |F(T) - F(0)| (the standard measure, so that
``study`` reports its observed order), ``gas_volume_drift`` (V(T) - V(0)) / V(0), the largest
|drift| over the run, the volume clipped by round-off over the run, and the bubble count at T.
References for E1 at 64^3 / 128^3: Basilisk PLIC 2.74e-3 / 6.11e-4; OpenFOAM plicRDF
3.08e-3 / 6.97e-4.
"""
import numpy as np

from warpvofdp.scene.params import Param
from warpvofdp.scene.prescribed import PrescribedFlow
from warpvofdp.scene import Domain, Fluid, Numerics, OutputControl, Scene, TimeControl
from warpvofdp.scene.shapes import Sphere, VOFOptions

#: the parameter `python -m warpvofdp study` refines (its description says what it counts)
STUDY_PARAMETER = "resolution"

PARAMETERS = (
    Param("resolution", 32, "cells", "cells along each side of the unit cube", int, minimum=2),
    Param("normal", "youngs", "-", "interface normal: youngs (the paper, eq 10) or myc (mixed Youngs-centred)", str,
          choices=("youngs", "myc")),
    Param("period", 3.0, "s", "period T of the deformation; the run ends at T", minimum=0.0, exclusive_minimum=True),
    Param("courant", 0.5, "-", "Courant number sum_d max|u_d| dt/dx_d of the fixed time step", minimum=0.0,
          exclusive_minimum=True, maximum=0.5),
    Param("radius", 0.15, "m", "sphere radius", minimum=0.0, exclusive_minimum=True, maximum=0.35),
    Param("sweep_order", "alternate", "-", "split sweeps: alternate (xyz, zyx) or cyclic (xyz, yzx, zxy)", str,
          choices=("alternate", "cyclic")),
    Param("field_interval", 0.0, "s", "time between field snapshots; 0: first and last only", minimum=0.0),
)


def build(p) -> Scene:
    n = p.resolution
    placeholder = Fluid(density=1.0, viscosity=1.0)  # no flow is solved: the properties play no role
    return Scene(
        name="advection_deformation",
        domain=Domain(lengths=(1.0, 1.0, 1.0), cells=(n, n, n)),
        liquid=placeholder, gas=placeholder,
        interface=(Sphere(centre=(0.35, 0.35, 0.35), radius=p.radius, phase="gas"),),
        vof=VOFOptions(normal=p.normal, sweep_order=p.sweep_order),
        prescribed_flow=PrescribedFlow("enright_deformation", period=p.period),
        time=TimeControl(end_time=p.period, cfl=p.courant),
        numerics=Numerics(),
        output=OutputControl(field_interval=p.field_interval or None, sync_interval=20),
    )


def _vof(sim):
    return sim.stage("vof")


def metrics(sim, p) -> dict:
    vof = _vof(sim)
    F = vof.fraction().astype(np.float64)
    F0 = vof.initial_fraction.astype(np.float64)
    s = vof.summary()
    return {
        "shape_error": float(np.sum(np.abs(F - F0)) * vof.cell_volume),
        "gas_volume_drift": s["gas_volume_drift"],
        "max_abs_gas_volume_drift": s["max_abs_gas_volume_drift"],
        "clipped_volume": s["clipped_volume_total"],
        "bubble_count": float(vof.bubbles()["count"]),
    }


def slice_field(sim, fields):
    """F on the plane y = 0.35 through the sphere's centre."""
    F = fields["liquid_fraction"]
    j = min(int(0.35 * F.shape[1]), F.shape[1] - 1)
    return "liquid_fraction_y035", F[:, j, :]
