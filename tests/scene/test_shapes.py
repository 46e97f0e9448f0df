"""Initial interface: shapes, their exact cell fractions, painting order, validation."""
from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from warpvofdp.scene.prescribed import PrescribedFlow
from warpvofdp.scene import Domain, Fluid, Scene, SceneError, TimeControl
from warpvofdp.scene.shapes import Box, Cylinder, HalfSpace, Sphere, VOFOptions, liquid_fraction
from warpvofdp.simulation import Simulation

AIR, WATER = Fluid(1.2, 1.8e-5), Fluid(1000.0, 1e-3)


def gas_volume(shapes, cells, lengths, origin=(0.0, 0.0, 0.0)):
    F = liquid_fraction(shapes, cells, lengths, origin)
    assert F.shape == tuple(cells) and F.min() >= 0.0 and F.max() <= 1.0
    return float(np.sum(1.0 - F) * np.prod(np.asarray(lengths) / np.asarray(cells)))


# Accuracy bound of the sphere fractions: each cut cell's volume is a 12-point Gauss-Legendre
# sum per breakpoint interval of a smooth integrand (the smoothstep substitution removes the
# endpoint singularities), measured ~1e-14 of a cell; over the ~4 pi R^2 / dx^2 ~ 300 cut
# cells of R = 5 dx that is ~3e-12 cell volumes, 6e-15 of the 523-cell sphere.  1e-11 leaves
# three orders of margin and is six below the acceptance figure (1e-5).
SPHERE_RTOL = 1e-11


@pytest.mark.parametrize("centre", [(0.5, 0.5, 0.5), (0.513, 0.4871, 0.5029), (0.3, 0.62, 0.45)])
def test_sphere_of_radius_five_cells_has_the_exact_volume(centre):
    n, dx = 20, 0.05
    R = 5 * dx
    vol = gas_volume([Sphere(centre, R)], (n, n, n), (1.0, 1.0, 1.0))
    assert abs(vol / (4 / 3 * math.pi * R ** 3) - 1.0) < SPHERE_RTOL


def test_sphere_volume_survives_float32_storage():
    """Through the VOF stage (float32 F): each cut cell's F rounds by at most half an ulp,
    2^-25 for F in [1/2, 1) and less below, so |V32 - V| <= (cut cells) 2^-25 V_cell."""
    n = 20
    R = 0.25
    scene = Scene(name="s", domain=Domain((1.0, 1.0, 1.0), (n, n, n)), liquid=WATER, gas=AIR,
                  interface=(Sphere((0.513, 0.4871, 0.5029), R),),
                  prescribed_flow=PrescribedFlow("uniform"), time=TimeControl(end_time=1.0, dt=0.1))
    vof = Simulation(scene, "cpu").stage("vof")
    exact = 4 / 3 * math.pi * R ** 3
    F = vof.initial_fraction
    cut = np.count_nonzero((F > 0) & (F < 1))
    assert abs(vof.gas_volume_initial - exact) <= cut * 2.0 ** -25 * vof.cell_volume + SPHERE_RTOL * exact


def test_cylinder_box_and_half_space_fractions_are_exact():
    L, n = (1.0, 0.8, 1.2), (10, 8, 12)
    # a cylinder along y through the whole domain, off the cell centres
    cyl = Cylinder("y", (0.437, 0.0, 0.5511), 0.23)
    assert gas_volume([cyl], n, L) == pytest.approx(math.pi * 0.23 ** 2 * 0.8, rel=1e-13)
    # a finite cylinder along x
    cyl2 = Cylinder(0, (0.5, 0.41, 0.6), 0.17, length=0.53)
    assert gas_volume([cyl2], n, L) == pytest.approx(math.pi * 0.17 ** 2 * 0.53, rel=1e-13)
    box = Box((0.123, 0.2, 0.31), (0.777, 0.55, 0.9))
    assert gas_volume([box], n, L) == pytest.approx(0.654 * 0.35 * 0.59, rel=1e-13)
    # gas above the tilted surface z = 0.5 + 0.1 x + 0.05 y: the pool holds int (0.5 + 0.1x + 0.05y)
    pool = HalfSpace((-0.1, -0.05, 1.0), 0.5, phase="liquid")
    liquid = (1.0 * 0.8 * 0.5 + 0.1 * 0.5 * 0.8 + 0.05 * 0.32 * 1.0)
    F = liquid_fraction([HalfSpace.above(0.0), pool], n, L)
    assert float(np.sum(F)) * np.prod(np.asarray(L) / n) == pytest.approx(liquid, rel=1e-13)
    assert gas_volume([HalfSpace.above(0.9)], n, L) == pytest.approx(0.3 * 0.8, rel=1e-13)


def test_later_shapes_paint_over_earlier_ones():
    L, n = (1.0, 1.0, 1.0), (16, 16, 16)
    R = 0.2
    # gas everywhere, then a liquid drop: the gas volume is the box minus the drop
    v = gas_volume([Box((0, 0, 0), (1, 1, 1)), Sphere((0.5, 0.5, 0.5), R, "liquid")], n, L)
    assert v == pytest.approx(1.0 - 4 / 3 * math.pi * R ** 3, rel=1e-12)
    # a pool below z = 0.5 with a bubble in it; the bubble painted last
    v = gas_volume([HalfSpace.above(0.5), Sphere((0.5, 0.5, 0.25), R)], n, L)
    assert v == pytest.approx(0.5 + 4 / 3 * math.pi * R ** 3, rel=1e-12)
    # the same bubble painted first is covered by nothing: the order matters only where shapes overlap
    v2 = gas_volume([Sphere((0.5, 0.5, 0.25), R), HalfSpace.above(0.5)], n, L)
    assert v2 == pytest.approx(v, rel=1e-12)
    # a liquid sphere painted over the gas above the pool removes its upper part only
    v3 = gas_volume([HalfSpace.above(0.5), Sphere((0.5, 0.5, 0.5), R, "liquid")], n, L)
    assert v3 == pytest.approx(0.5 - 0.5 * 4 / 3 * math.pi * R ** 3, rel=1e-12)


def test_overlapping_spheres_union_volume():
    """Two gas spheres overlapping: the union is 2 V - V_lens, V_lens = pi (4R + d)(2R - d)^2 / 12.
    Cells cut by both surfaces are split 4 times (boxes of dx/16); the boxes still cut by both
    (along the intersection circle, radius a, ~ 3 * 2 pi a / (dx/16) of them) are composed as if
    the spheres were independent inside them, an error below their volume: total
    <= 6 pi a (dx/16)^2 dx = 0.07 a dx^2 (measured: 0.4 % of that)."""
    n, dx = 24, 1.0 / 24
    R, d = 0.2, 0.25
    c1, c2 = (0.4, 0.5, 0.5), (0.4 + d, 0.5, 0.5)
    a = math.sqrt(R * R - (d / 2) ** 2)
    exact = 2 * 4 / 3 * math.pi * R ** 3 - math.pi * (4 * R + d) * (2 * R - d) ** 2 / 12
    v = gas_volume([Sphere(c1, R), Sphere(c2, R)], (n, n, n), (1.0, 1.0, 1.0))
    assert abs(v - exact) <= 0.07 * a * dx ** 2


def base_scene(**kw):
    args = dict(name="s", domain=Domain((1.0, 1.0, 1.0), (8, 8, 8)), liquid=WATER, gas=AIR,
                time=TimeControl(end_time=1.0))
    args.update(kw)
    return Scene(**args)


@pytest.mark.parametrize("kw, field", [
    (dict(interface=(Sphere((0.5, 0.5, 0.5), 0.1), Sphere((0.5, 0.5, 0.5), -1.0))), "interface[1].radius"),
    (dict(interface=(Sphere((0.5, 0.5), 0.1),)), "interface[0].centre"),
    (dict(interface=(Sphere((0.5, 0.5, 0.5), 0.1, "oil"),)), "interface[0].phase"),
    (dict(interface=(Sphere((2.5, 0.5, 0.5), 0.1),)), "interface[0]"),
    (dict(interface=(Box((0.1, 0.1, 0.1), (0.5, 0.05, 0.5)),)), "interface[0].hi"),
    (dict(interface=(HalfSpace((0, 0, 0), 0.5),)), "interface[0].normal"),
    (dict(interface=(HalfSpace.above(1.5),)), "interface[0]"),
    (dict(interface=(Cylinder("w", (0.5, 0.5, 0.5), 0.1),)), "interface[0].axis"),
    (dict(interface=(Cylinder("z", (0.5, 0.5, 0.5), 0.1, length=0.0),)), "interface[0].length"),
    (dict(interface=("sphere",)), "interface[0]"),
    (dict(gas=None, interface=(Sphere((0.5, 0.5, 0.5), 0.1),)), "interface[0].phase"),
    (dict(gas=None, interface=(Sphere((0.5, 0.5, 0.5), 0.1, "liquid"),)), "interface"),
    (dict(vof=VOFOptions(normal="elvira")), "vof.normal"),
    (dict(vof=VOFOptions(viscosity_average="geometric")), "vof.viscosity_average"),
    (dict(vof=VOFOptions(inflow_liquid_fraction=1.5)), "vof.inflow_liquid_fraction"),
    (dict(vof=VOFOptions(inflow_liquid_fraction={"top": 0.0})), "vof.inflow_liquid_fraction['top']"),
    (dict(time=TimeControl(end_time=1.0, cfl=0.8)), "time.cfl"),
])
def test_validation_names_the_field(kw, field):
    with pytest.raises(SceneError) as err:
        base_scene(**kw)
    assert err.value.field == field


def test_a_shape_touching_the_domain_is_accepted():
    # a bubble cut by the wall: partly outside, partly inside
    base_scene(interface=(Sphere((0.0, 0.5, 0.5), 0.2),))
    base_scene(interface=(HalfSpace.above(0.0),))  # gas everywhere
