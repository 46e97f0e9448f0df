"""The diffusion filter of the mapped particle fields (warpvofdp.stages.mapping_filter, kernels/filtering.py)
and its use in the coupling stage (``Coupling.mapping_filter_width``)."""
import math

import numpy as np
import pytest
import warp as wp

from support.coupling_helpers import WithParticles
from warpvofdp.scene.coupling import Coupling
from warpvofdp.grid import Grid
from warpvofdp.stages.mapping_filter import MAX_SUM_R, MappingFilter, filter_schedule
from warpvofdp.scene import (Boundaries, Domain, Fluid, Inflow, Numerics, Outflow, OutputControl, Scene, SceneError,
                             TimeControl)

DEVICE = "cpu"
U64 = np.finfo(np.float64).eps


def closed_box():
    """4 x 4 x 8 cells of 5 mm, walls, float64 (as in test_coupling)."""
    return Scene(name="box", domain=Domain(lengths=(0.02, 0.02, 0.04), cells=(4, 4, 8)), liquid=Fluid(1000.0, 1e-3),
                 gravity=(0.0, 0.0, -9.81), time=TimeControl(end_time=0.02, dt_max=1e-3),
                 numerics=Numerics(precision="float64"))


def cell_filter(grid, width, real=wp.float64):
    boxes = [(wp.vec3i(1, 1, 1), wp.vec3i(*grid.cells))] * 3  # face boxes unused here
    return MappingFilter(width, grid, boxes, real, DEVICE)


def interior(a):
    return a.numpy()[1:-1, 1:-1, 1:-1]


def test_schedule_follows_the_width_and_the_stability_bound():
    """T_ax = (delta^2 - dx_ax^2)/(16 ln 2) (FWHM delta of the whole kernel, the trilinear weights
    counted as FWHM dx), N even and the least with sum r <= 1/4, r_ax N dx_ax^2 = T_ax; no
    filter at or below the mesh width, none along an axis of one cell."""
    spacing, cells = (1e-3, 1.25e-3, 0.8e-3), (10, 10, 10)
    T, n, r = filter_schedule(3e-3, spacing, cells)
    for t, dx in zip(T, spacing):
        assert t == pytest.approx((9e-6 - dx * dx) / (16 * math.log(2)), rel=1e-14)
    load = sum(t / dx ** 2 for t, dx in zip(T, spacing))
    assert n % 2 == 0 and sum(r) <= MAX_SUM_R * (1 + 1e-14)
    assert n - 2 < load / MAX_SUM_R <= n           # the least even N within the bound
    for ri, t, dx in zip(r, T, spacing):
        assert ri * n * dx * dx == pytest.approx(t, rel=1e-14)
    assert filter_schedule(1e-3, (1e-3,) * 3, cells)[1] == 0
    assert filter_schedule(0.9e-3, (1e-3,) * 3, cells)[1] == 0
    T, n, r = filter_schedule(3e-3, (1e-3,) * 3, (10, 10, 1))
    assert T[2] == 0.0 and r[2] == 0.0 and n > 0


def test_point_source_spreads_with_variance_two_T_per_axis():
    """A unit in one cell, far enough from the walls that N sweeps (the discrete kernel reaches N
    cells) never touch them: total 1, mean at the cell, second moment per axis 2 T_ax -- exact in
    exact arithmetic (one sweep's kernel has variance 2 r_ax dx_ax^2 per axis, and variances of
    convolutions add: N sweeps give 2 N r_ax dx_ax^2 = 2 T_ax).  float64 round-off: every value
    carries ~7 N relative ulps, the moments sum ~1e4 of them: far below 1e-12 of the result.
    No value is negative (every Fourier factor of a sweep lies in [0, 1] and its stencil weights
    are >= 1 - 2 sum r >= 1/2)."""
    spacing = (1e-3, 1.25e-3, 0.8e-3)
    width = 3.2e-3
    _, n, _ = filter_schedule(width, spacing, (99, 99, 99))
    cells = tuple(2 * n + 5 for _ in range(3))
    grid = Grid(cells, tuple(c * d for c, d in zip(cells, spacing)))
    filt = cell_filter(grid, width)
    assert filt.active and filt.sweeps == n
    a = np.zeros(grid.cell_shape)
    centre = tuple(c // 2 + 1 for c in cells)
    a[centre] = 1.0
    arr = wp.array(a, dtype=wp.float64, device=DEVICE)
    filt.cells(arr)
    out = arr.numpy()
    assert np.all(out >= 0.0)
    assert out.sum() == pytest.approx(1.0, abs=1e-13)
    for ax in range(3):
        x = (np.arange(grid.cell_shape[ax]) - centre[ax]) * spacing[ax]
        shape = [1, 1, 1]
        shape[ax] = -1
        x = x.reshape(shape)
        assert abs((out * x).sum()) < 1e-12 * spacing[ax]
        assert (out * x * x).sum() == pytest.approx(2.0 * filt.T[ax], rel=1e-12)
    # the whole kernel: the trilinear weights' mean variance dx^2/6 plus 2 T is the Gaussian's
    # delta^2/(8 ln 2) to within 0.076 (dx/delta)^2 (module docstring)
    for ax in range(3):
        total = spacing[ax] ** 2 / 6 + 2 * filt.T[ax]
        assert total / (width ** 2 / (8 * math.log(2))) - 1 == pytest.approx(
            -0.0137 * spacing[ax] ** 2 / (width ** 2 / (8 * math.log(2))), abs=2e-4)


@pytest.mark.parametrize("real", [wp.float64, wp.float32])
def test_filter_conserves_the_total_and_keeps_a_uniform_field(real):
    """Zero flux at the box edges: a random field (its largest values at the walls and corners)
    keeps its sum to round-off -- the pair terms cancel exactly, each of the N sweeps rounds
    every node once (relative u): |d sum| <= N u sum|a| with a margin of 4; a uniform field
    is unchanged bit for bit (all differences are exactly 0)."""
    u = np.finfo(np.float64 if real == wp.float64 else np.float32).eps
    grid = Grid((9, 7, 11), (9e-3, 7e-3, 11e-3))
    filt = cell_filter(grid, 4e-3, real)
    rng = np.random.default_rng(3)
    a = np.zeros(grid.cell_shape)
    a[1:-1, 1:-1, 1:-1] = rng.uniform(0.0, 0.6, grid.cells)
    a[1, 1, 1] = a[-2, -2, -2] = 5.0
    arr = wp.array(a, dtype=real, device=DEVICE)
    before = float(interior(arr).astype(np.float64).sum())
    filt.cells(arr)
    after = interior(arr).astype(np.float64)
    assert abs(after.sum() - before) <= 4 * filt.sweeps * u * before
    assert after.std() < 0.5 * a[1:-1, 1:-1, 1:-1].std()      # it did filter
    np.testing.assert_array_equal(arr.numpy()[0], 0.0)        # ghosts untouched
    uniform = wp.full(grid.cell_shape, 0.37, dtype=real, device=DEVICE)
    ref = uniform.numpy().copy()
    filt.cells(uniform)
    np.testing.assert_array_equal(uniform.numpy(), ref)


def test_width_must_be_a_finite_length():
    for bad in (-1e-3, float("nan"), float("inf"), "3 mm", True):
        with pytest.raises(SceneError) as err:
            Coupling(mapping_filter_width=bad).validate("particles.coupling")
        assert err.value.field == "particles.coupling.mapping_filter_width"
    Coupling(mapping_filter_width=0.0).validate("particles.coupling")
    Coupling(mapping_filter_width=12e-3).validate("particles.coupling")


def random_particles(n, lengths, seed, moving=0.0):
    rng = np.random.default_rng(seed)
    return dict(position=rng.uniform(0.05, 0.95, (n, 3)) * np.asarray(lengths), velocity=rng.normal(0, 0.01, (n, 3)),
                diameter=rng.uniform(0.5e-3, 1.5e-3, n), density=2500.0, fixed=rng.uniform(size=n) >= moving)


def test_width_zero_is_the_trilinear_mapping_bit_for_bit():
    """Width 0 (the default) and a width not above the cell (inactive) build no filter, no extra
    array, and give the same eps as the default coupling, bit for bit."""
    scene = closed_box()
    data = random_particles(30, scene.domain.lengths, 5)
    ref = WithParticles(scene, data, use_graph=False)
    for width in (0.0, 0.5 * min(ref.grid.spacing)):
        sim = WithParticles(scene, data, options=Coupling(mapping_filter_width=width), use_graph=False)
        assert sim.stage("coupling").mapping_filter is None and not hasattr(sim.stage("coupling"), "_force")
        np.testing.assert_array_equal(sim.stage("flow").eps.numpy(), ref.stage("flow").eps.numpy())
    filtered = WithParticles(scene, data, options=Coupling(mapping_filter_width=3 * max(ref.grid.spacing)),
                             use_graph=False)
    assert filtered.coupling.mapping_filter is not None
    assert not np.array_equal(filtered.stage("flow").eps.numpy(), ref.stage("flow").eps.numpy())


def test_filtered_volume_and_force_equal_the_particles():
    """With the filter on, after steps of moving and fixed particles in a moving liquid (inflow,
    outflow: the z unknown faces include the outlet's): sum (1 - eps) V_cell = sum V_p (no cell
    at the floor) and sum_faces f V_cell = -sum F_fluid per component, to float64 round-off
    (the trilinear mapping and the filter each conserve their sums: a few additions per
    particle plus N roundings per node: 1e-12 of the sums of |.|).  eps is smoother than the
    unfiltered one and still bounded by (0, 1]."""
    L = (0.02, 0.02, 0.04)
    scene = Scene(name="box", domain=Domain(lengths=L, cells=(4, 4, 8)), liquid=Fluid(1000.0, 1e-3),
                  boundaries=Boundaries(z_lo=Inflow((0.002, 0.001, 0.01)), z_hi=Outflow(0.0)),
                  gravity=(0.0, 0.0, -9.81), time=TimeControl(end_time=0.01, dt_max=1e-3),
                  numerics=Numerics(precision="float64"), output=OutputControl(sync_interval=1))
    data = random_particles(40, L, 7, moving=0.7)
    options = Coupling(mapping_filter_width=12e-3)
    sim = WithParticles(scene, data, options=options, use_graph=False)
    assert sim.stage("coupling").mapping_filter.sweeps >= 2
    with wp.ScopedDevice(DEVICE):
        sim.advance(4)
    Vc = float(np.prod(sim.grid.spacing))
    x = sim.particles.x.numpy()
    assert np.all((x > 0) & (x < np.asarray(L)))
    d = 2 * sim.particles.radius.numpy()
    eps = interior(sim.stage("flow").eps)
    assert sim.stage("coupling").statistics()["eps_floor_cells"] == 0 and eps.max() <= 1.0
    assert ((1 - eps).sum() * Vc) == pytest.approx((np.pi / 6 * d ** 3).sum(), rel=1e-12)
    F = sim.stage("particles").fluid_forces.fluid_force.numpy()
    for c in range(3):
        total = sim.stage("flow").face_force[c].numpy().sum() * Vc
        assert total == pytest.approx(-F[:, c].sum(), abs=1e-12 * np.abs(F[:, c]).sum())
    assert np.abs(F).max() > 0
    unfiltered = WithParticles(scene, data, use_graph=False)
    assert eps.std() < interior(unfiltered.stage("flow").eps).std()


def test_captured_step_with_the_filter_equals_eager_launches():
    """The filter adds only launches on preallocated arrays: the captured step replays exactly
    as launched eagerly (moving particles: eps mapped and filtered every step)."""
    scene = closed_box()
    data = random_particles(30, scene.domain.lengths, 11, moving=1.0)
    runs = []
    for graph in (True, False):
        sim = WithParticles(scene, data, options=Coupling(mapping_filter_width=12e-3), use_graph=graph)
        sim.run()
        assert (sim._graph is not None) == graph
        runs.append([sim.particles.x.numpy(), sim.stage("flow").eps.numpy(), *[u.numpy() for u in sim.stage("flow").u],
                     sim.stage("flow").p.numpy()])
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)
