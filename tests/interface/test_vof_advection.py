"""PLIC split advection through the VOF stage: conservation, bounds, reversibility, order."""
from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest

from warpvofdp.scene.prescribed import PrescribedFlow
from warpvofdp.drivers.run import build_scene, load_case
from warpvofdp.scene import Boundaries, Domain, FreeSlip, Fluid, Numerics, OutputControl, Scene, TimeControl
from warpvofdp.scene.shapes import Sphere, VOFOptions
from warpvofdp.simulation import Simulation

CASE = pathlib.Path(__file__).resolve().parents[2] / "cases" / "advection_deformation.py"
FLUID = Fluid(1.0, 1.0)


def run(scene):
    sim = Simulation(scene, "cpu")
    batches = []
    sim.run(on_sync=lambda status, rows: batches.append(rows))
    rows = np.concatenate(batches)
    vof = sim.stage("vof")
    return sim, vof, {name: rows[:, i] for i, name in enumerate(sim.diagnostic_names)}


def shape_error(vof):
    return float(np.sum(np.abs(vof.fraction().astype(float) - vof.initial_fraction.astype(float))) * vof.cell_volume)


def translation_scene(normal, precision, cells=(24, 24, 24), boundaries=None):
    """A sphere (R = 4.8 dx) carried by U cos(pi t / T) to (0.3, 0.2, 0.1) m away and back."""
    T = 1.0
    U = tuple(d * math.pi / T for d in (0.3, 0.2, 0.1))
    return Scene(name="translate", domain=Domain((1.0, 1.0, 1.0), cells), liquid=FLUID, gas=FLUID,
                 interface=(Sphere((0.35, 0.4, 0.42), 0.2),), vof=VOFOptions(normal=normal),
                 prescribed_flow=PrescribedFlow("uniform", period=T, velocity=U, reverse=True),
                 boundaries=boundaries or Boundaries(), time=TimeControl(end_time=T, cfl=0.5),
                 numerics=Numerics(precision=precision))


@pytest.mark.parametrize("normal", ["youngs", "myc"])
def test_translation_there_and_back_conserves_volume_and_returns(normal):
    """float64: the fluxes telescope and the Weymouth-Yue terms sum to c dt div u = 0, so the gas
    volume changes by round-off only: ~eps per cell update, a random walk over ~1000 interface
    cells x 270 sweeps, relative to the 134-cell-volume sphere: ~1e-15 (bound 1e-13).  F stays
    in [0, 1] up to round-off (what is clipped is ~1e-19 m^3 per run; bound 1e-16).  The shape
    comes back: the flux error of one sweep is at most the volume between the PLIC planes and
    the sphere in the swept slabs, ~ dx/(8R) of a cell layer per unit Courant number, and the
    travel of 28.8 cells would accumulate at most ~0.75 A dx; the reversed path undoes most of
    it (time symmetry of the alternating splitting), measured E1 = 0.025 (Youngs) and 0.033 (MYC)
    A dx; bound 0.1 A dx, a tenth of a cell layer over the surface area A."""
    sim, vof, d = run(translation_scene(normal, "float64"))
    assert np.abs(d["gas_volume_drift"]).max() < 1e-13
    assert d["vof_f_min"].min() > -1e-14 and d["vof_f_max"].max() < 1 + 1e-14
    assert d["vof_clipped_volume"].sum() < 1e-16
    F = vof.fraction()
    assert F.min() >= 0.0 and F.max() <= 1.0
    area, dx = 4 * math.pi * 0.2 ** 2, 1.0 / 24
    assert shape_error(vof) < 0.1 * area * dx


def test_float32_fields_conserve_to_float32_round_off():
    """With float32 F each update rounds to 2^-24: the same random walk gives ~1e-8 relative
    (measured 1.3e-8); bound 1e-6."""
    _, vof, d = run(translation_scene("youngs", "float32"))
    assert np.abs(d["gas_volume_drift"]).max() < 1e-6
    assert vof.summary()["max_abs_gas_volume_drift"] < 1e-6


def test_planar_mode_equals_a_thin_slab():
    """A domain one cell thick along y (free slip there) advects like a 3-cell slab with the same
    y-invariant data: the Youngs normal has no y component in either (the slab by symmetry, the
    planar domain by its zero-gradient ghosts) and the y sweep of the slab moves nothing, so the
    two give the same F bit for bit."""
    slip = Boundaries(y_lo=FreeSlip(), y_hi=FreeSlip())

    def planar(ny):
        s = translation_scene("youngs", "float64", cells=(20, ny, 20), boundaries=slip)
        from warpvofdp.scene.shapes import Cylinder
        return s.replace(interface=(Cylinder("y", (0.35, 0.0, 0.42), 0.2),),
                         prescribed_flow=PrescribedFlow("uniform", period=1.0, velocity=(0.9, 0.0, 0.3),
                                                        reverse=True))

    _, thin, _ = run(planar(1).replace(domain=Domain((1.0, 0.05, 1.0), (20, 1, 20))))
    _, slab, _ = run(planar(3).replace(domain=Domain((1.0, 0.15, 1.0), (20, 3, 20))))
    F1, F3 = thin.fraction(), slab.fraction()
    assert np.array_equal(F3[:, 0], F3[:, 1]) and np.array_equal(F3[:, 1], F3[:, 2])
    assert np.array_equal(F1[:, 0], F3[:, 1])
    assert shape_error(thin) > 0  # the run moved the interface


def observed_order(normal, period):
    case = load_case(CASE)
    errors = []
    for n in (16, 32):
        scene, p = build_scene(case, {"resolution": str(n), "normal": normal, "period": str(period)})
        sim = Simulation(scene, "cpu")
        sim.run()
        m = case.metrics(sim, p)
        assert abs(m["gas_volume_drift"]) < 1e-6 and m["clipped_volume"] < 1e-16
        errors.append(m["shape_error"])
    return errors, math.log2(errors[0] / errors[1])


@pytest.mark.parametrize("normal", ["youngs", "myc"])
def test_deformation_converges_at_second_order_while_resolved(normal):
    """Enright's field with T = 1: the sphere is stretched only moderately, the interface stays
    resolved at 16^3 and 32^3, and PLIC split advection is second order in E1 (O(dx^2) plane
    reconstruction of a smooth surface, O(dt^2) = O(dx^2) splitting error of the alternating
    sweeps).  Measured 1.69 (Youngs, whose normal carries an O(1) angular error that does not
    vanish with dx) and 2.00 (MYC); required 1.5."""
    _, order = observed_order(normal, 1.0)
    assert order > 1.5


@pytest.mark.parametrize("normal", ["youngs", "myc"])
def test_deformation_case_at_16_and_32_cells(normal):
    """The case itself (T = 3): at t = T/2 the sheet is thinner than a cell at 32^3 and breaks
    into debris, an error ~ (area of the unresolved sheet) x dx, first order; at 16^3 the sphere
    (2.4 cells in radius) is barely resolved and E1 saturates, so the observed order falls
    below 1: measured 0.77 (Youngs) and 0.86 (MYC), 16 -> 32 (the asymptotic order, ~2, shows at
    64 -> 128: Basilisk 2.16).  Required: order > 0.6, and E1 at 32^3 below 1e-2 (measured
    7.9e-3 and 7.7e-3); the drift stays at float32 round-off."""
    errors, order = observed_order(normal, 3.0)
    assert order > 0.6
    assert errors[1] < 1e-2


def test_an_inflow_face_carries_the_stated_phase():
    """Gas enters through z_lo (vof.inflow_liquid_fraction 0 there) in a uniform upward flow w:
    the front is a level plane, advected exactly by PLIC (exact normal, uniform velocity: the
    Weymouth-Yue terms vanish), so after time t the gas volume is w t Lx Ly to round-off, and
    liquid leaves through the outflow at the top.  The other faces carry liquid by default."""
    from warpvofdp.scene import Inflow, Outflow

    w, T = 0.2, 1.0
    scene = Scene(name="inflow", domain=Domain((1.0, 1.0, 1.0), (8, 8, 16)), liquid=FLUID, gas=FLUID,
                  vof=VOFOptions(inflow_liquid_fraction={"z_lo": 0.0}),
                  boundaries=Boundaries(z_lo=Inflow((0.0, 0.0, w)), z_hi=Outflow()),
                  prescribed_flow=PrescribedFlow("uniform", velocity=(0.0, 0.0, w)),
                  time=TimeControl(end_time=T, cfl=0.5), numerics=Numerics(precision="float64"),
                  output=OutputControl(sync_interval=10))
    sim, vof, d = run(scene)
    np.testing.assert_allclose(d["gas_volume"], w * d["time"], rtol=1e-12, atol=1e-14)
    F = vof.fraction()
    assert np.all(F[:, :, :3] == 0.0) and np.all(F[:, :, 4:] == 1.0)  # the front at z = 0.2: cell 4
