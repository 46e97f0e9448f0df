"""Liquid flow through a fixed bed of spheres: the paper's second verification (eq. 18).

Deen, van Sint Annaland & Kuipers, "Model verification": a stationary simple-cubic array of
25 x 25 x 125 spheres of 3.95 mm at 4 mm spacing (porosity 1 - pi/6 (3.95/4)^3 = 0.495792)
in a square column 0.1 m wide and 1.0 m long, 10 x 10 x 50 cells, rho = 1000 kg/m^3,
mu = 0.01 Pa s, a uniform superficial inflow of 0.1 m/s, a prescribed-pressure outlet and
free-slip walls.  The computed mean pressure gradient in the bed is compared with the Ergun
equation (eq. 18) evaluated from the same inputs.

Where the bed sits: the array is 25 x 4 mm = 0.1 m across (it fills the cross-section, the
outer sphere surfaces 0.025 mm from the walls) and 125 x 4 mm = 0.5 m long, half the
column; the paper does not say where.  It is centred here (``bed_start`` = 0.25 m): 0.25 m
of empty column before it, where the uniform inflow stays uniform (free-slip walls), and
0.25 m after it to the outlet.  The gradient is measured by a least-squares fit of the
cross-section-mean cell pressure over the cells ``margin`` or more inside the bed's ends,
where the trilinear mapping smears the bed edge over a cell.

The drag is the paper's closure (eq. 7a, Ergun, at eps_f < 0.8): per unit bed volume it is
beta U0/eps, and with -eps grad p in the liquid the balance -dp/dz = beta U0/eps^2 is eq. 18
term by term.  So when the mapped eps_f is uniform the discrete model has no error to speak
of: 10 cells across hold exactly 2.5 lattice spacings, and the trilinear weights then give
every interior cell the lattice's solids fraction (the same holds at 25 cells, one sphere per
cell); at 15 or 20 cells (1.67, 1.25 spacings per cell) the mapped eps_f has a cell-scale
pattern (0.40/0.47 at 15 cells), the liquid takes the more open columns and the gradient
falls below Ergun's (measured -4.1 % at 15, -1.9 % at 20 cells).

The paper's numbers: computed 19,273 Pa/m against 20,335 Pa/m for Ergun (5.2 %).  From the
stated inputs eq. 18 gives 38,384 Pa/m: its viscous term alone is 20,055 Pa/m, its inertial
term 18,330 Pa/m (Re_p = rho U0 d/mu = 39.5 is not small).  The paper's 20,335 is 1.4 %
above the viscous term and matches it at eps = 0.4944; the full equation would need
eps = 0.5674.  Both comparisons are in summary.json.

``mapping_filter_width`` (0: off) filters the mapped solids fraction and reaction force with a
Gaussian of that full width at half maximum (``Coupling.mapping_filter_width``, e.g. 3 d_p =
12 mm); eps_f is mapped (and filtered) once, the particles being fixed, the force every step.

Fixed particles: their density and collision parameters play no part; the fluid forces of
eq. 6 include lift and virtual mass (the paper's C_L = C_VM = 0.5), zero at the steady state
of a uniform flow.  float32 (``--set numerics.precision=float64`` for the double run).
"""
import math

import numpy as np

from warpvofdp.scene.coupling import Coupling
from warpvofdp.scene.params import Param
from warpvofdp.scene.particles import ForceModel, LatticeParticles, ParticleSet, Species
from warpvofdp.scene import (Boundaries, Domain, FreeSlip, Fluid, Inflow, Numerics, OutputControl, Outflow, Scene,
                             TimeControl)

PAPER_ERGUN = 20335.0      # Pa/m, the paper's Ergun value
PAPER_COMPUTED = 19273.0   # Pa/m, the paper's computed gradient on 10 x 10 x 50 cells

#: the parameter `python -m warpvofdp study` refines (its description says what it counts)
STUDY_PARAMETER = "resolution"

PARAMETERS = (
    Param("resolution", 10, "cells", "cells across the column; 5x as many along it", int, minimum=2),
    Param("width", 0.1, "m", "side of the square column", minimum=0.0, exclusive_minimum=True),
    Param("length", 1.0, "m", "column length", minimum=0.0, exclusive_minimum=True),
    Param("diameter", 3.95e-3, "m", "sphere diameter d_p", minimum=0.0, exclusive_minimum=True),
    Param("spacing", 4e-3, "m", "lattice spacing of the simple-cubic array", minimum=0.0, exclusive_minimum=True),
    Param("layers", 125, "-", "layers of spheres along the column (25 x 25 across fill 0.1 m)", int, minimum=1),
    Param("bed_start", 0.25, "m", "distance of the bed's lower face from the inlet", minimum=0.0),
    Param("rho", 1000.0, "kg/m^3", "liquid density", minimum=0.0, exclusive_minimum=True),
    Param("mu", 0.01, "Pa s", "liquid viscosity", minimum=0.0, exclusive_minimum=True),
    Param("superficial_velocity", 0.1, "m/s", "uniform inflow U0", minimum=0.0, exclusive_minimum=True),
    Param("lift_coefficient", 0.5, "-", "C_L of eq. 6", minimum=0.0),
    Param("virtual_mass_coefficient", 0.5, "-", "C_VM of eq. 6", minimum=0.0),
    Param("margin", 0.05, "m", "bed ends left out of the gradient fit", minimum=0.0),
    Param("end_time", 3.0, "s", "simulated time (the pressure settles after the velocity, which continuity "
          "fixes at once: a velocity-based steady test would stop too early)", minimum=0.0, exclusive_minimum=True),
    Param("steady_tol", 0.0, "1/s", "stop when ||du||/(||u|| dt) over a sync window falls below this; 0: off",
          minimum=0.0),
    Param("cfl", 0.5, "-", "convective Courant number", minimum=0.0, exclusive_minimum=True, maximum=1.0),
    Param("mapping_filter_width", 0.0, "m", "FWHM of the Gaussian filter of the mapped particle volume and force "
          "(Capecelatro & Desjardins 2013; e.g. 3 d_p); 0: the paper's trilinear mapping alone", minimum=0.0),
    Param("field_interval", 0.0, "s", "time between field snapshots; 0: first and last only", minimum=0.0),
)


def lattice_counts(p) -> tuple[int, int, int]:
    across = int(round(p.width / p.spacing))
    return across, across, p.layers


def porosity(p) -> float:
    """The lattice's liquid fraction 1 - pi/6 (d/a)^3."""
    return 1.0 - math.pi / 6.0 * (p.diameter / p.spacing) ** 3


def ergun(p) -> tuple[float, float]:
    """The two terms of eq. 18 [Pa/m]: 150 (1-e)^2/e^3 mu U0/d^2 and 1.75 (1-e)/e^3 rho U0^2/d."""
    e, d, U = porosity(p), p.diameter, p.superficial_velocity
    return (150.0 * (1 - e) ** 2 / e ** 3 * p.mu * U / d ** 2, 1.75 * (1 - e) / e ** 3 * p.rho * U ** 2 / d)


def build(p) -> Scene:
    n = p.resolution
    a = p.spacing
    particles = ParticleSet(
        species=(Species(diameter=p.diameter, density=2500.0),),
        groups=(LatticeParticles(origin=(0.5 * a, 0.5 * a, p.bed_start + 0.5 * a), spacing=(a, a, a),
                                 counts=lattice_counts(p), fixed=True),),
        forces=ForceModel(lift_coefficient=p.lift_coefficient, virtual_mass_coefficient=p.virtual_mass_coefficient),
        coupling=Coupling(mapping_filter_width=p.mapping_filter_width))
    return Scene(
        name="fixed_bed",
        domain=Domain(lengths=(p.width, p.width, p.length), cells=(n, n, 5 * n)),
        liquid=Fluid(density=p.rho, viscosity=p.mu),
        boundaries=Boundaries(x_lo=FreeSlip(), x_hi=FreeSlip(), y_lo=FreeSlip(), y_hi=FreeSlip(),
                              z_lo=Inflow((0.0, 0.0, p.superficial_velocity)), z_hi=Outflow(pressure=0.0)),
        particles=particles,
        time=TimeControl(end_time=p.end_time, cfl=p.cfl, viscous="implicit", steady_tol=p.steady_tol or None),
        numerics=Numerics(),
        output=OutputControl(field_interval=p.field_interval or None, sync_interval=20),
    )


def bed_gradient(sim, p) -> tuple[float, np.ndarray]:
    """(-dp/dz [Pa/m] fitted over the bed interior, the cells used)."""
    pc = sim.stage("flow").p.numpy()[1:-1, 1:-1, 1:-1].mean(axis=(0, 1))
    z = sim.grid.centres(2)
    top = p.bed_start + p.layers * p.spacing
    inside = (z >= p.bed_start + p.margin) & (z <= top - p.margin)
    if inside.sum() < 2:
        raise ValueError("fixed_bed: the bed interior holds fewer than two cell centres (lower margin)")
    return float(-np.polyfit(z[inside], pc[inside], 1)[0]), inside


def metrics(sim, p) -> dict:
    gradient, inside = bed_gradient(sim, p)
    viscous, inertial = ergun(p)
    reference = viscous + inertial
    eps = sim.stage("flow").eps.numpy()[1:-1, 1:-1, 1:-1][:, :, inside]
    return {
        "pressure_gradient": gradient,
        "ergun_pressure_gradient": reference,
        "ergun_viscous_term": viscous,
        "ergun_inertial_term": inertial,
        "pressure_gradient_error": abs(gradient / reference - 1.0),
        "pressure_gradient_rel_diff": gradient / reference - 1.0,
        "paper_ergun_pressure_gradient": PAPER_ERGUN,
        "paper_pressure_gradient_error": abs(gradient / PAPER_ERGUN - 1.0),
        "paper_computed_vs_paper_ergun": PAPER_COMPUTED / PAPER_ERGUN - 1.0,
        "porosity": porosity(p),
        "bed_eps_mean": float(eps.mean()),
        "bed_eps_min": float(eps.min()),
        "bed_eps_max": float(eps.max()),
        "particle_reynolds": p.rho * p.superficial_velocity * p.diameter / p.mu,
    }


def slice_field(sim, fields):
    """eps_f on the plane y = width/2 (Rerun)."""
    e = fields["fluid_fraction"]
    return "fluid_fraction_y_mid", e[:, e.shape[1] // 2, :]
