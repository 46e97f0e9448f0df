"""Laminar flow through a square duct: the paper's first verification (eq. 17, Fig. 2).

Deen, van Sint Annaland & Kuipers, "Model verification": a square duct of
0.02 m x 0.02 m and 1.0 m length on 40 x 40 x 100 cells, rho = 1000 kg/m^3,
mu = 1.0 Pa s, uniform inflow of 1.0 m/s, prescribed pressure at the outlet,
no-slip walls.  The profile on the central plane near the outlet, divided by
its own cross-section mean, is compared with eq. 17 divided by its mean; the
paper reports a maximum relative error of 1.6 % near the wall.

Re = rho U D / mu = 20, so the entrance length (~0.06 Re D = 0.024 m) is far
upstream of the sampled section at 0.9 L.  The explicit viscous limit here is
~6e-5 s against a convective one of ~2e-3 s, hence the implicit option.
"""
import numpy as np

from warpvofdp.analysis.analytic import duct_normalised_velocity, duct_pressure_gradient
from warpvofdp.scene.params import Param
from warpvofdp.scene import (Boundaries, Domain, Fluid, Inflow, Numerics, OutputControl, Outflow, Scene,
                             TimeControl, Wall)

#: the parameter `python -m warpvofdp study` refines (its description says what it counts)
STUDY_PARAMETER = "resolution"

PARAMETERS = (
    Param("resolution", 40, "cells", "cells across the duct; 2.5x as many along it", int, minimum=2),
    Param("width", 0.02, "m", "side of the square cross-section (2a)", minimum=0.0, exclusive_minimum=True),
    Param("length", 1.0, "m", "duct length L", minimum=0.0, exclusive_minimum=True),
    Param("rho", 1000.0, "kg/m^3", "liquid density", minimum=0.0, exclusive_minimum=True),
    Param("mu", 1.0, "Pa s", "liquid dynamic viscosity", minimum=0.0, exclusive_minimum=True),
    Param("inflow_velocity", 1.0, "m/s", "uniform inflow velocity", minimum=0.0, exclusive_minimum=True),
    Param("viscous", "implicit", "-", "viscous stress: explicit (paper) or implicit (backward Euler)", str,
          choices=("explicit", "implicit")),
    Param("end_time", 2.0, "s", "end time if steady state is not reached first", minimum=0.0,
          exclusive_minimum=True),
    Param("steady_tol", 1e-4, "1/s", "steady when ||du||/(||u|| dt) falls below this", minimum=0.0,
          exclusive_minimum=True),
    Param("cfl", 0.5, "-", "convective Courant number of the adaptive time step", minimum=0.0,
          exclusive_minimum=True, maximum=1.0),
    Param("wall_closure", "second_order", "-", "no-slip treatment: second_order or linear_ghost (the classic)", str,
          choices=("second_order", "linear_ghost")),
    Param("field_interval", 0.0, "s", "time between field snapshots; 0: first and last only", minimum=0.0),
    Param("sample_z", 0.9, "-", "sampled cross-section, as a fraction of the length", minimum=0.0,
          exclusive_minimum=True, maximum=1.0),
)


def build(p) -> Scene:
    n = p.resolution
    return Scene(
        name="duct_flow",
        domain=Domain(lengths=(p.width, p.width, p.length), cells=(n, n, int(round(2.5 * n)))),
        liquid=Fluid(density=p.rho, viscosity=p.mu),
        boundaries=Boundaries(x_lo=Wall(), x_hi=Wall(), y_lo=Wall(), y_hi=Wall(),
                              z_lo=Inflow((0.0, 0.0, p.inflow_velocity)), z_hi=Outflow(pressure=0.0)),
        time=TimeControl(end_time=p.end_time, cfl=p.cfl, viscous=p.viscous, steady_tol=p.steady_tol),
        numerics=Numerics(wall_closure=p.wall_closure),
        output=OutputControl(field_interval=p.field_interval or None, sync_interval=20),
    )


def _central_plane(sim, p):
    """(xi of the cell centres, numerical and analytic w/<w> on the central plane at sample_z)."""
    g = sim.grid
    nx, ny, nz = g.cells
    a = 0.5 * p.width
    w = sim.stage("flow").u[2].numpy()
    kf = int(round(p.sample_z * nz)) + 1  # z-face at z = (kf - 1) dz
    section = w[1:nx + 1, 1:ny + 1, kf]
    rows = [ny // 2, ny // 2 + 1] if ny % 2 == 0 else [(ny + 1) // 2]  # 1-based rows nearest y = a
    xi = (g.centres(0) - a) / a
    eta = (g.centres(1)[np.array(rows) - 1] - a) / a
    numeric = section[:, np.array(rows) - 1].mean(axis=1) / section.mean()
    exact = np.mean([duct_normalised_velocity(xi, e) for e in eta], axis=0)
    return xi, numeric, exact


def metrics(sim, p) -> dict:
    xi, numeric, exact = _central_plane(sim, p)
    rel = np.abs(numeric - exact) / exact
    # mean pressure gradient between 0.5 L and sample_z L, from section-averaged cell pressures
    g = sim.grid
    pc = sim.stage("flow").p.numpy()[1:-1, 1:-1, 1:-1].mean(axis=(0, 1))
    z = g.centres(2)
    k0, k1 = int(np.searchsorted(z, 0.5 * p.length)), int(np.searchsorted(z, p.sample_z * p.length)) - 1
    dpdz = -(pc[k1] - pc[k0]) / (z[k1] - z[k0])
    dpdz_exact = duct_pressure_gradient(p.inflow_velocity, p.mu, 0.5 * p.width)
    return {
        "max_rel_error": float(rel.max()),
        "l2_rel_error": float(np.sqrt(np.sum((numeric - exact) ** 2) / np.sum(exact ** 2))),
        "centre_ratio": float(numeric.max()),
        "pressure_gradient_rel_error": float(abs(dpdz - dpdz_exact) / dpdz_exact),
    }

