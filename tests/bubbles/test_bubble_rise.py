"""Rising bubbles in the solver: the initial acceleration against the inviscid value, and the
stiff air-water case (density ratio 1000, viscosity ratio 56) at the capillary time step."""
import math

import numpy as np
import pytest

from support.bubble_scenes import (AIR, PAPER_GAS, PAPER_LIQUID, SIGMA_WATER, WATER, air_water_bubble, energy_bound,
                           inviscid_acceleration, mendelson_velocity, run)
from warpvofdp.scene import Boundaries, Domain, FreeSlip, OutputControl, Scene, SceneError, TimeControl
from warpvofdp.scene.shapes import Sphere
from warpvofdp.simulation import Simulation


def first_step_rise(res: int, dt: float = 2e-4) -> float:
    """U(dt) / (a0 dt) after one step from rest: the paper's fluids (ratio 100), a bubble of
    8 mm with res cells per diameter centred in a free-slip cube of 4 diameters."""
    d = 8e-3
    W = 4 * d
    scene = Scene(name="accel", domain=Domain((W, W, W), (4 * res,) * 3), liquid=PAPER_LIQUID, gas=PAPER_GAS,
                  surface_tension=0.1, interface=(Sphere((W / 2,) * 3, d / 2),), gravity=(0.0, 0.0, -9.81),
                  boundaries=Boundaries(*(FreeSlip() for _ in range(6))),
                  time=TimeControl(end_time=dt, dt=dt), output=OutputControl(sync_interval=1))
    sim = Simulation(scene, "cpu")
    seen = []
    sim.run(on_sync=lambda status, rows: seen.append(status.tables["bubbles"]))
    (u,) = seen[-1]["rise_velocity"]
    return float(u) / (inviscid_acceleration(1000.0, 10.0) * dt)


def test_initial_acceleration_approaches_the_inviscid_value():
    """From rest a bubble accelerates at most at a0 = g (rho_l - rho_g) / (rho_g + rho_l / 2)
    (inviscid, added mass 1/2: 19.0 m/s^2 here): drag, the history force (~sqrt(nu t) / R = 3.5 %
    after 0.2 ms), the walls 2 diameters away and the interface smeared over a cell (mixed
    densities, which add mass) only lower it.  So 0 < U/(a0 dt) <= 1, and the deficit shrinks
    at least linearly with dx (the smeared band is one cell wide): measured 0.649 at 4 cells
    per diameter, 0.876 at 8 (0.945 at 16), deficit ratio 0.35 (bound 0.5), both with a
    margin of 1e-3 above 1 for float32 round-off."""
    coarse, fine = first_step_rise(4), first_step_rise(8)
    assert 0.0 < coarse < fine <= 1.0 + 1e-3
    assert (1.0 - fine) / (1.0 - coarse) < 0.5


def test_air_water_bubble_at_the_capillary_time_step():
    """Density ratio 1000 (air-water, 3 mm, 8 cells per diameter) from rest, adaptive dt: the
    capillary limit binds at the start (dt equals it) and is never exceeded.  The run stays
    bounded -- the velocity-form momentum update known to blow up at this ratio would grow
    without bound within tens of steps: the kinetic energy never exceeds the potential
    energy released plus all the surface energy sigma pi d^2 (energy balance, see
    bubble_scenes.energy_bound; measured at most 0.15 of the bound, 4.1e-7 J at 0.03 s against
    6.2e-7 J released); the rise velocity is positive, growing and under the inviscid bound
    a0 t (0.21 m/s at 0.03 s against Mendelson's terminal 0.25 m/s); the gas volume is kept to
    float32 round-off (measured drift 4e-8, bound 1e-6) and F stays in [0, 1] (bound 1e-6)."""
    d = 3e-3
    rec = run(air_water_bubble(d=d, res=8, end_time=0.03))
    sim = rec.sim
    limit = sim.scene.capillary_dt_limit()
    dt = rec.column("dt")
    assert np.all(dt <= limit * (1 + 1e-6)) and dt[2] == pytest.approx(limit, rel=1e-6)
    assert np.all(np.asarray(rec.kinetic) <= energy_bound(rec, SIGMA_WATER * math.pi * d**2))
    rise, t = rec.largest("rise_velocity"), rec.times
    assert np.all(rise > 0) and np.all(rise <= inviscid_acceleration(WATER.density, AIR.density) * t)
    assert rise[-1] > rise[0]
    assert np.abs(rec.column("gas_volume_drift")).max() < 1e-6
    assert rec.column("vof_f_min").min() > -1e-6 and rec.column("vof_f_max").max() < 1 + 1e-6
    assert set(rec.counts()) == {1}


def test_fixed_dt_just_over_the_capillary_limit_is_refused_just_under_runs():
    """The same air-water bubble (6 cells per diameter) with a fixed dt: 1.01 x Brackbill's
    limit is refused naming time.dt and the limit; 0.99 x runs 40 steps bounded (the energy
    bound of the adaptive test, volume kept, F in [0, 1])."""
    d = 3e-3
    limit = air_water_bubble(d=d, res=6).capillary_dt_limit()
    assert limit == pytest.approx(math.sqrt((1000.0 + 1.0) * (d / 6) ** 3 / (4 * math.pi * 0.072)), rel=1e-12)
    with pytest.raises(SceneError) as err:
        air_water_bubble(d=d, res=6, dt=1.01 * limit)
    assert err.value.field == "time.dt" and f"{limit:.4g}" in str(err.value)
    dt = 0.99 * limit
    rec = run(air_water_bubble(d=d, res=6, dt=dt, end_time=40 * dt * (1 - 1e-6)))  # (the last step is shortened to land on it)
    assert rec.sim.status.step == 40
    assert np.all(np.asarray(rec.kinetic) <= energy_bound(rec, SIGMA_WATER * math.pi * d**2))
    assert np.abs(rec.column("gas_volume_drift")).max() < 1e-6
    assert rec.column("vof_f_min").min() > -1e-6 and rec.column("vof_f_max").max() < 1 + 1e-6
