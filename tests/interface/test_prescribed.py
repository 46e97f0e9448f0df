"""Prescribed flow: the Enright field's face values and divergence, the uniform field, dt limit."""
from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from warpvofdp.scene.prescribed import PrescribedFlow
from warpvofdp.scene import Domain, Fluid, Numerics, Scene, SceneError, TimeControl
from warpvofdp.simulation import Simulation


def scene(flow, cells=(12, 10, 14), lengths=(1.0, 1.0, 1.0), **kw):
    return Scene(name="p", domain=Domain(lengths, cells), liquid=Fluid(1.0, 1.0), prescribed_flow=flow,
                 time=TimeControl(end_time=1.0, **kw), numerics=Numerics(precision="float64"))


def enright(x, y, z, t, T):
    f = math.cos(math.pi * t / T)
    s, c2 = np.sin, lambda a: np.sin(2 * np.pi * a)
    return (2 * s(np.pi * x) ** 2 * c2(y) * c2(z) * f, -c2(x) * s(np.pi * y) ** 2 * c2(z) * f,
            -c2(x) * c2(y) * s(np.pi * z) ** 2 * f)


def test_enright_faces_are_divergence_free_face_means():
    n = (12, 10, 14)
    sim = Simulation(scene(PrescribedFlow("enright_deformation", period=3.0), n), "cpu")
    u = [a.numpy() for a in sim.stage("prescribed_flow").u]
    h = [1.0 / m for m in n]
    div = ((u[0][2:-1, 1:-1, 1:-1] - u[0][1:-2, 1:-1, 1:-1]) / h[0]
           + (u[1][1:-1, 2:-1, 1:-1] - u[1][1:-1, 1:-2, 1:-1]) / h[1]
           + (u[2][1:-1, 1:-1, 2:-1] - u[2][1:-1, 1:-1, 1:-2]) / h[2])
    # the edge terms cancel exactly; what remains is the rounding of ~20 float64 operations
    # per face value (|u| <= 2) divided by dx: 20 eps * 2 / (1/14) ~ 1.2e-13
    assert np.abs(div).max() < 2e-13
    # a face mean differs from the face-centre value by (hy^2 u_yy + hz^2 u_zz)/24 + O(h^4),
    # |u_yy|, |u_zz| <= 2 (2 pi)^2: bound (hy^2 + hz^2) 2 (2 pi)^2 / 24 = 0.050
    x = (np.arange(n[0] + 1)) * h[0]
    yc = (np.arange(n[1]) + 0.5) * h[1]
    zc = (np.arange(n[2]) + 0.5) * h[2]
    X, Y, Z = np.meshgrid(x, yc, zc, indexing="ij")
    exact = enright(X, Y, Z, 0.0, 3.0)[0]
    assert np.abs(u[0][1:-1, 1:-1, 1:-1] - exact).max() < (h[1] ** 2 + h[2] ** 2) * 2 * (2 * np.pi) ** 2 / 24
    assert np.abs(u[0]).max() <= 2.0 and np.abs(u[1]).max() <= 1.0 and np.abs(u[2]).max() <= 1.0
    # normal velocity vanishes on the walls (sin^2 at 0 and 1)
    assert np.abs(u[0][1]).max() < 1e-15 and np.abs(u[2][:, :, -2]).max() < 1e-15


def test_time_factor_at_the_middle_of_the_step_and_dt_limit():
    T = 3.0
    sim = Simulation(scene(PrescribedFlow("enright_deformation", period=T), (8, 8, 8), cfl=0.5), "cpu")
    stage = sim.stage("prescribed_flow")
    # the Courant limit of the largest speeds (2, 1, 1) m/s at dx = 1/8: 0.5 / (4 * 8)
    assert stage.dt_limit() == pytest.approx(0.5 / 32, rel=1e-15)
    u0 = stage.u[0].numpy().copy()
    sim.time.assign(np.array([0.6]))
    sim.dt.assign(np.array([0.2]))
    stage.step()
    np.testing.assert_allclose(stage.u[0].numpy(), u0 * math.cos(math.pi * 0.7 / T), rtol=1e-14, atol=1e-16)


def test_uniform_and_reversed_uniform():
    U = (0.3, -0.2, 0.1)
    sim = Simulation(scene(PrescribedFlow("uniform", velocity=U)), "cpu")
    for c in range(3):
        assert np.all(sim.stage("prescribed_flow").u[c].numpy() == U[c])
    sim = Simulation(scene(PrescribedFlow("uniform", velocity=U, period=2.0, reverse=True)), "cpu")
    sim.time.assign(np.array([1.5]))
    sim.dt.assign(np.array([0.5]))
    sim.stage("prescribed_flow").step()
    np.testing.assert_allclose(sim.stage("prescribed_flow").u[1].numpy(), U[1] * math.cos(math.pi * 1.75 / 2.0), rtol=1e-14)


@pytest.mark.parametrize("flow, kw, field", [
    (PrescribedFlow("vortex"), {}, "prescribed_flow.name"),
    (PrescribedFlow("uniform", period=0.0), {}, "prescribed_flow.period"),
    (PrescribedFlow("uniform", velocity=(1.0, 2.0)), {}, "prescribed_flow.velocity"),
    (PrescribedFlow("enright_deformation", reverse=True), {}, "prescribed_flow.reverse"),
    (PrescribedFlow("enright_deformation"), {"dt": 0.1}, "time.dt"),
])
def test_validation(flow, kw, field):
    with pytest.raises(SceneError) as err:
        scene(flow, (8, 8, 8), **kw)
    assert err.value.field == field


def test_no_flow_stage_is_built():
    sim = Simulation(scene(PrescribedFlow("uniform", velocity=(1.0, 0, 0))), "cpu")
    assert not sim.has_stage("flow") and [s.name for s in sim.stages] == ["prescribed_flow"]
