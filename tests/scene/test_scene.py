"""Scene and parameter validation: one clear error naming the field."""
import math

import pytest

from warpvofdp.scene.params import Param, ParameterError, parse_assignments, resolve
from warpvofdp.scene import (Boundaries, Domain, Fluid, Inflow, Numerics, Outflow, Scene, SceneError,
                             TimeControl)


def scene(**kw):
    args = dict(name="s", domain=Domain(lengths=(1.0, 1.0, 1.0), cells=(4, 4, 4)), liquid=Fluid(1000.0, 1e-3),
                time=TimeControl(end_time=1.0))
    args.update(kw)
    return Scene(**args)


@pytest.mark.parametrize("kw, field", [
    (dict(liquid=Fluid(1000.0, -1.0)), "liquid.viscosity"),
    (dict(liquid=Fluid(0.0, 1.0)), "liquid.density"),
    (dict(gravity=(0.0, math.nan, 0.0)), "gravity"),
])
def test_scene_errors_name_the_field(kw, field):
    with pytest.raises(SceneError) as err:
        scene(**kw)
    assert err.value.field == field and field in str(err.value)


@pytest.mark.parametrize("make, field", [
    (lambda: Domain(lengths=(1.0, -1.0, 1.0), cells=(4, 4, 4)), "domain.lengths[1]"),
    (lambda: Domain(lengths=(1.0, 1.0, 1.0), cells=(4, 0, 4)), "domain.cells[1]"),
    (lambda: TimeControl(end_time=1.0, cfl=1.5), "time.cfl"),
    (lambda: TimeControl(end_time=0.0), "time.end_time"),
    (lambda: Numerics(precision="float16"), "numerics.precision"),
    (lambda: Boundaries(z_lo=Inflow((0.0, 0.0, -1.0))), "boundaries.z_lo.velocity"),
])
def test_part_errors_name_the_field(make, field):
    with pytest.raises(SceneError) as err:
        make()
    assert err.value.field == field


def test_fixed_dt_over_the_viscous_limit_names_the_limit():
    # nu = 1e-3 m^2/s, dx = 0.25 m, walls on every axis (second-order closure, spectral radius
    # 4.62 per axis): limit = 2 / (nu * 3 * 4.62 / dx^2) = 9.02 s; 0.9 of it = 8.117 s
    with pytest.raises(SceneError) as err:
        scene(liquid=Fluid(1000.0, 1.0), time=TimeControl(end_time=100.0, dt=10.0))
    assert err.value.field == "time.dt" and "8.117" in str(err.value)
    # the implicit option lifts the limit
    scene(liquid=Fluid(1000.0, 1.0), time=TimeControl(end_time=100.0, dt=10.0, viscous="implicit"))


def test_fixed_dt_over_the_convective_limit_is_refused():
    # inflow 2 m/s across dz = 0.25 m: limit = cfl 0.5 * 0.25 / 2 = 0.0625 s
    with pytest.raises(SceneError) as err:
        scene(boundaries=Boundaries(z_lo=Inflow((0.0, 0.0, 2.0)), z_hi=Outflow(0.0)),
              time=TimeControl(end_time=10.0, dt=0.1, viscous="implicit"))
    assert err.value.field == "time.dt" and "0.0625" in str(err.value)


def test_pressure_outlet_flag():
    assert not scene().boundaries.has_pressure_outlet
    assert scene(boundaries=Boundaries(z_hi=Outflow(0.0))).boundaries.has_pressure_outlet


def test_parameters_parse_validate_and_list_names():
    params = (Param("n", 4, "cells", kind=int, minimum=2), Param("mu", 1.0, "Pa s", minimum=0.0,
                                                                    exclusive_minimum=True))
    assert resolve(params, {"n": "8"}).n == 8
    with pytest.raises(ParameterError, match="mu"):
        resolve(params, {"mu": "-1"})
    with pytest.raises(ParameterError, match="n: expected int"):
        resolve(params, {"n": "2.5"})
    with pytest.raises(ParameterError) as err:
        resolve(params, {"bogus": "1"})
    assert "mu" in str(err.value) and "n" in str(err.value)
    assert parse_assignments(["a=1", "b = x"]) == {"a": "1", "b": "x"}
    with pytest.raises(ParameterError):
        parse_assignments(["novalue"])
