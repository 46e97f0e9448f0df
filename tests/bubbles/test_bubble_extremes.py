"""Bubbles meeting walls, free surfaces and each other (issue 5 items 12-13), coarse runs:
a bubble spreading under the top wall, a bubble bursting through a free surface at density
ratio 1000, and two close bubbles merging (the coalescence case, count 2 -> 1)."""
import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from support.bubble_scenes import SIGMA_WATER, bubble_below_a_free_surface, bubble_under_a_wall, energy_bound, run
from warpvofdp.drivers.run import run_case

CASES = Path(__file__).resolve().parents[2] / "cases"


def assert_bounded_fraction_and_volume(rec, drift=1e-6):
    """F in [0, 1] within 1e-6 at every step (the extremes include each sweep before any
    clipping), the gas volume kept to float32 round-off (bound 1e-6; the split advection is
    conservative to round-off, Weymouth & Yue)."""
    assert rec.column("vof_f_min").min() > -1e-6 and rec.column("vof_f_max").max() < 1 + 1e-6
    assert np.abs(rec.column("gas_volume_drift")).max() < drift


def test_bubble_spreads_under_the_top_wall():
    """The paper's fluids (ratio 100), d = 1 cm, 8 cells per diameter, its top 0.5 d below a
    no-slip lid: it rises into the lid and spreads under it.  A sphere touching the lid would
    have its centroid 0.5 d below it and aspect ratio 1; measured at 0.15 s: 0.17 d and 0.28
    (bounds 0.3 d and 0.5).  Any satellites pinched off while spreading rejoin (one bubble
    at the end holding > 99 % of the gas); F stays in [0, 1] and the volume is kept."""
    d = 0.01
    rec = run(bubble_under_a_wall(d=d, res=8, end_time=0.15))
    assert_bounded_fraction_and_volume(rec)
    top = rec.sim.grid.origin[2] + rec.sim.grid.lengths[2]
    gap = (top - rec.largest("z")) / d
    assert gap[0] > 0.95 and gap[-1] < 0.3
    assert rec.largest("aspect_ratio")[-1] < 0.5
    last = rec.tables[-1]
    assert last["volume"].max() > 0.99 * math.pi * d**3 / 6


def test_bubble_bursts_through_a_free_surface_at_density_ratio_1000():
    """Air-water (ratio 1000): a 3 mm bubble (6 cells per diameter) rises 1.5 d to the surface
    of a pool with air above and bursts through it: two gas regions (the bubble, the air above)
    become one, the merged region holds all the gas, and the run stays bounded through the
    burst: the kinetic energy never exceeds the potential energy released plus the surface
    energy the burst can free, sigma pi d^2 (the pool's surface cannot end below its flat
    area; see bubble_scenes.energy_bound) -- measured peak 1.75e-6 J at the burst against a
    bound of 2.6e-6 J (the cavity's collapse drives a brief jet: max |u| 2.9 m/s); F in [0, 1],
    volume kept."""
    d = 3e-3
    rec = run(bubble_below_a_free_surface(d=d, res=6, end_time=0.04))
    counts = rec.counts()
    assert counts[0] == 2 and counts[-1] == 1
    assert np.all(np.asarray(rec.kinetic) <= energy_bound(rec, SIGMA_WATER * math.pi * d**2))
    assert_bounded_fraction_and_volume(rec)
    last = rec.tables[-1]
    assert last["volume"][0] > 0.999 * rec.sim.stages[0].gas_volume_initial


def test_two_close_bubbles_merge(tmp_path):
    """The coaxial coalescence case on a coarse grid (6 cells per diameter) with the trailing
    bubble 2.4 radii below the leading one (0.4 R = 1.2 cells of liquid between them): the
    trailing bubble, in the leading one's wake, catches up and they merge -- the bubble count
    of the diagnostics drops from 2 to 1, the case's merge_time says when (measured 0.032 s)."""
    summary = run_case(str(CASES / "coalescence.py"), {"resolution": "6", "separation": "2.4", "dt": "0"},
                       tmp_path, device="cpu", end_time=0.05, rrd=False)
    m = summary["metrics"]
    with h5py.File(tmp_path / "coalescence_coaxial.h5", "r") as f:
        counts, times = f["bubble_counts/count"][()], f["bubble_counts/time"][()]
        ids = f["bubbles/id"][()]
    assert counts[0] == 2 and counts[-1] == 1
    first_one = times[np.argmax(counts == 1)]
    assert m["merged"] == 1.0 and m["merge_time"] == first_one and 0.0 < m["merge_time"] < 0.05
    assert set(np.unique(ids)) <= {0.0, 1.0}  # the merged bubble keeps one of the two ids
    assert abs(m["gas_volume_drift"]) < 1e-6


def test_coalescence_derives_the_papers_set_up():
    """Eo = 16, M = 2e-4, ratios 100, rho_l = 1000: sigma = g drho d^2 / Eo = 0.0607 N/m and
    mu_l = (M rho_l^2 sigma^3 / (g drho))^(1/4) = 0.0463 Pa s; 80 x 80 x 160 cells, dt = 5e-5 s; the
    paper's centres for each layout (the trailing one 3 radii below, oblique 1.6 radii aside)."""
    from warpvofdp.scene.params import resolve
    from warpvofdp.drivers.run import load_case
    case = load_case(CASES / "coalescence.py")
    p = resolve(case.PARAMETERS, {})
    props = case.properties(p)
    assert props["sigma"] == pytest.approx(9.81 * 990.0 * 1e-4 / 16, rel=1e-12)
    assert props["mu_liquid"] == pytest.approx(0.04633, rel=1e-3) and props["rho_gas"] == 10.0
    drho = 990.0
    assert 9.81 * props["mu_liquid"] ** 4 * drho / (1000.0**2 * props["sigma"] ** 3) == pytest.approx(2e-4, rel=1e-12)
    scene = case.build(p)
    assert scene.domain.cells == (80, 80, 160) and scene.time.dt == 5e-5
    for layout, lower in (("coaxial", (0.020, 0.020, 0.010)), ("oblique", (0.028, 0.020, 0.010))):
        shapes = case.build(resolve(case.PARAMETERS, {"layout": layout})).interface
        assert shapes[0].centre == (0.020, 0.020, 0.025)
        assert shapes[1].centre == pytest.approx(lower, abs=1e-15)
    assert len(case.build(resolve(case.PARAMETERS, {"layout": "leading"})).interface) == 1
