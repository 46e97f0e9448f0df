"""The VOF stage with the flow stage: material properties from F (eqs 4-5) and a buoyant bubble."""
from __future__ import annotations

import numpy as np
import pytest

from warpvofdp.scene import Boundaries, Domain, FreeSlip, Fluid, Numerics, OutputControl, Scene, TimeControl
from warpvofdp.scene.shapes import Sphere, VOFOptions
from warpvofdp.simulation import Simulation

LIQUID, GAS = Fluid(1000.0, 0.1), Fluid(10.0, 1e-3)


def bubble_scene(**kw):
    args = dict(name="rise", domain=Domain((0.02, 0.02, 0.04), (10, 10, 20)), liquid=LIQUID, gas=GAS,
                interface=(Sphere((0.01, 0.01, 0.012), 0.004),), gravity=(0.0, 0.0, -9.81),
                boundaries=Boundaries(*[FreeSlip()] * 6),
                time=TimeControl(end_time=0.02, viscous="implicit"), output=OutputControl(sync_interval=10))
    args.update(kw)
    return Scene(**args)


@pytest.mark.parametrize("average", ["harmonic", "linear"])
def test_density_and_viscosity_follow_eqs_4_and_5(average):
    sim = Simulation(bubble_scene(vof=VOFOptions(viscosity_average=average), numerics=Numerics(precision="float64")),
                     "cpu")
    vof = sim.stage("vof")
    F = vof.fraction()
    rho = sim.stage("flow").rho.numpy()[1:-1, 1:-1, 1:-1]
    mu = sim.stage("flow").mu.numpy()[1:-1, 1:-1, 1:-1]
    assert np.count_nonzero((F > 0) & (F < 1)) > 50  # the check covers cut cells
    np.testing.assert_allclose(rho, F * 1000.0 + (1 - F) * 10.0, rtol=1e-14)
    if average == "harmonic":   # eq 5: rho / mu = F rho_l / mu_l + (1 - F) rho_g / mu_g
        np.testing.assert_allclose(rho / mu, F * 1000.0 / 0.1 + (1 - F) * 10.0 / 1e-3, rtol=1e-13)
    else:
        np.testing.assert_allclose(mu, F * 0.1 + (1 - F) * 1e-3, rtol=1e-14)
    # the ghosts are the flow stage's (zero gradient)
    assert np.all(sim.stage("flow").rho.numpy()[0, 1:-1, 1:-1] == sim.stage("flow").rho.numpy()[1, 1:-1, 1:-1])


def test_a_bubble_rises_and_keeps_its_volume():
    """Density ratio 100 from rest: buoyancy accelerates the bubble upwards (no surface tension
    here: the shape is kept by the viscous liquid over these 20 ms); its rise velocity is
    positive and growing, its centroid climbs, and the gas volume is kept to float32 round-off
    (measured drift 8e-8 with the flow solver's divergence ~1e-6/s; bound 1e-6)."""
    sim = Simulation(bubble_scene(), "cpu")
    seen = []
    sim.run(on_sync=lambda status, rows: seen.append((status.tables["bubbles"], status.last_row)))
    first, last = seen[0][0], seen[-1][0]
    assert len(last["id"]) == 1 and last["id"][0] == first["id"][0]
    assert 0 < first["rise_velocity"][0] < last["rise_velocity"][0]
    assert last["z"][0] > first["z"][0]
    assert max(abs(row["gas_volume_drift"]) for _, row in seen) < 1e-6
