"""A liquid at rest under gravity in a closed box stays at rest: the discrete balance is exact.

With uniform density the staggered scheme admits u = 0, p = rho g z + const exactly: gravity
acts on the faces and the pressure gradient between the two cells of a face is
(p_I - p_{I-e_z}) / dz = rho g_z for a linear p.  The first projection must find that
pressure (a pure-Neumann, singular Poisson problem: its mean is removed, the slab coarse
space pins one slab, the multigrid's coarsest solve is the pseudo-inverse), after which nothing
moves.  What remains is round-off: in float64
|u| ~ eps * g * dt ~ 1e-18 m/s and the pressure gradient is rho g to ~1e-12 relative.
"""
import numpy as np
import pytest

from warpvofdp.scene import Boundaries, Domain, FreeSlip, Fluid, Numerics, Scene, TimeControl
from warpvofdp.simulation import Simulation


@pytest.mark.parametrize("preconditioner", ["multigrid", "slab", "jacobi"])
@pytest.mark.parametrize("walls", ["wall", "free_slip"])
def test_liquid_at_rest_stays_at_rest(preconditioner, walls):
    side = FreeSlip() if walls == "free_slip" else Boundaries().x_lo
    rho, g = 1000.0, 9.81
    scene = Scene(name="hydrostatic", domain=Domain(lengths=(0.02, 0.02, 0.05), cells=(6, 6, 15)),
                  liquid=Fluid(rho, 1e-3), gravity=(0.0, 0.0, -g),
                  boundaries=Boundaries(x_lo=side, x_hi=side, y_lo=side, y_hi=side),
                  time=TimeControl(end_time=0.05, dt_max=1e-3),
                  numerics=Numerics(precision="float64", pressure_preconditioner=preconditioner))
    sim = Simulation(scene, "cpu")
    status = sim.run()
    assert status.time == pytest.approx(0.05, abs=1e-12)
    speed = max(np.abs(sim.stage("flow").u[c].numpy()).max() for c in range(3))
    assert speed < 1e-12  # m/s; eps * g * dt * steps ~ 1e-16 * 10 * 1e-3 * 55 = 5e-17, margin 1e4
    p = sim.stage("flow").p.numpy()[1:-1, 1:-1, 1:-1]
    dpdz = np.diff(p, axis=2) / sim.grid.spacing[2]
    assert np.abs(dpdz / (-rho * g) - 1.0).max() < 1e-9
    assert np.abs(np.diff(p, axis=0)).max() < 1e-9 * rho * g * 0.05  # no horizontal gradient
