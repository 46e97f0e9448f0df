"""Two-way coupling in the flow solver (eqs 1-2 with eps_f and F_f->s) through the coupling stage,
with the minimal particle stage of tests/support/coupling_helpers.py (straight-line motion, no collisions)."""
import math

import numpy as np
import pytest
import warp as wp

from support.coupling_helpers import WithParticles
from warpvofdp.scene.coupling import Coupling
from warpvofdp.stages.flow import FlowStage
from warpvofdp.kernels.momentum import correction_kernel, helmholtz_kernels, predictor_kernel
from warpvofdp.kernels.pressure import face_coefficient_kernel, poisson_kernels
from warpvofdp.scene import (Boundaries, Domain, FreeSlip, Fluid, Inflow, Numerics, Outflow, OutputControl, Scene,
                             TimeControl, Wall)
from warpvofdp.simulation import Simulation
from warpvofdp.stages.stage import Stage
from warpvofdp.stages.table import StageKind


def closed_box(precision="float64", **kw):
    return Scene(name="box", domain=Domain(lengths=(0.02, 0.02, 0.04), cells=(4, 4, 8)), liquid=Fluid(1000.0, 1e-3),
                 gravity=(0.0, 0.0, -9.81), time=TimeControl(end_time=0.02, dt_max=1e-3, **kw),
                 numerics=Numerics(precision=precision))


def random_bed(n, lengths, d, seed=1):
    """n fixed particles of diameter d at random (overlaps do not matter to the coupling)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 1.0, (n, 3)) * np.asarray(lengths)
    return dict(position=x, velocity=np.zeros((n, 3)), diameter=np.full(n, d), density=2500.0, fixed=np.ones(n))


@pytest.mark.parametrize("viscous", ["explicit", "implicit"])
def test_liquid_at_rest_through_a_fixed_bed_stays_at_rest(viscous):
    """60 fixed particles at random in a closed box under gravity: eps_f varies from 0.92 to 1
    in every direction, and with -eps grad p + eps rho g the state u = 0, grad p = rho g is an
    exact discrete solution (the predictor then gives u* = 0 and the Poisson right-hand side
    vanishes).  So |u| stays at round-off (float64: the pressure solve's residual 1e-6 of
    rho g dt per step, ~1e-14 m/s over 20 steps; bound 1e-12) and grad p = rho g to 1e-12.
    (With the paper's rho g instead of eps rho g, grad p = rho g / eps would have a curl
    wherever eps varies across gravity, and the liquid would move.)"""
    sim = WithParticles(closed_box(viscous=viscous), random_bed(60, (0.02, 0.02, 0.04), 2e-3))
    if viscous == "implicit":
        # from p = 0 the first step's u_expl = g dt meets the no-slip walls in the viscous solve, and
        # the projection's splitting error leaves ~3e-8 m/s (the foundation's single-phase box
        # too): start from the hydrostatic pressure, the fixed point under test
        z = (np.arange(sim.grid.cell_shape[2]) - 0.5) * sim.grid.spacing[2]
        sim.stage("flow").p.assign(np.broadcast_to(-9810.0 * z, sim.grid.cell_shape).copy())
    sim.run()
    e = sim.stage("flow").eps.numpy()[1:-1, 1:-1, 1:-1]
    assert e.min() < 0.95                                        # eps varies
    assert max(np.abs(sim.stage("flow").u[c].numpy()).max() for c in range(3)) < 1e-12
    dpdz = np.diff(sim.stage("flow").p.numpy()[1:-1, 1:-1, 1:-1], axis=2) / sim.grid.spacing[2]
    assert np.abs(dpdz / (-9810.0) - 1.0).max() < 1e-12
    # the liquid's continuity residual div(eps u) + d eps/dt is zero too
    assert np.all(np.abs(sim.status.last_row["max_divergence_dt"]) < 1e-12)


class ConstantFraction(Stage):
    """A stage that sets eps_f = eps_old = value everywhere (no particles); a subclass sets ``value``."""

    name = "fraction"
    value = 1.0

    def __init__(self, context, flow):
        super().__init__(context)
        flow.eps.fill_(self.value)
        flow.eps_old.fill_(self.value)
        flow.properties_changed()


class FractionFlow(FlowStage):
    carries_liquid_fraction = True


def WithFraction(scene, value):
    """The scene's run; with ``value`` a flow carrying eps_f = value everywhere."""
    if value is None:
        return Simulation(scene, "cpu")
    fraction = type("Fraction", (ConstantFraction,), {"value": value})
    return Simulation(scene, "cpu", stages=[StageKind("fraction", fraction, needs=("flow",)),
                                            StageKind("flow", FractionFlow)])


@pytest.mark.parametrize("viscous", ["explicit", "implicit"])
def test_a_uniform_liquid_fraction_changes_nothing(viscous):
    """With eps_f = 0.6 everywhere every term of eq 2 carries the same factor 0.6 (the time
    derivative, convection, stresses, pressure, gravity) and the Poisson equation too, so a
    duct developing from a uniform inflow must follow the eps = 1 run to round-off: this runs
    every eps kernel (predictor, Helmholtz, Poisson, slab, correction) against the foundation's.
    float64; 20 steps of O(1e-16) differences amplified by the solvers' tolerance 1e-10... bound
    1e-9 of the velocity scale."""
    scene = Scene(name="duct", domain=Domain(lengths=(0.02, 0.02, 0.1), cells=(5, 5, 10)), liquid=Fluid(1000.0, 0.1),
                  boundaries=Boundaries(z_lo=Inflow((0.0, 0.0, 0.1)), z_hi=Outflow(0.0)), gravity=(0.0, -9.81, 0.0),
                  time=TimeControl(end_time=0.02, dt_max=1e-3, viscous=viscous),
                  numerics=Numerics(precision="float64", pressure_rtol=1e-12, viscous_rtol=1e-12))
    plain, scaled = WithFraction(scene, None), WithFraction(scene, 0.6)
    plain.run()
    scaled.run()
    for c in range(3):
        np.testing.assert_allclose(scaled.stage("flow").u[c].numpy(), plain.stage("flow").u[c].numpy(), rtol=0, atol=1e-9 * 0.1)
    p0 = plain.stage("flow").p.numpy()[1:-1, 1:-1, 1:-1]
    np.testing.assert_allclose(scaled.stage("flow").p.numpy()[1:-1, 1:-1, 1:-1], p0, rtol=0, atol=1e-9 * np.abs(p0).max())


def test_a_scene_without_particles_runs_the_foundation_kernels():
    """No particles: no eps, no drag coefficients, no face force; the flow stage's kernels are the
    very objects of the eps_f == 1 factories (liquid_fraction=False)."""
    scene = Scene(name="duct", domain=Domain(lengths=(0.02, 0.02, 0.1), cells=(4, 4, 8)), liquid=Fluid(1000.0, 0.1),
                  boundaries=Boundaries(z_lo=Inflow((0.0, 0.0, 0.1)), z_hi=Outflow(0.0)),
                  time=TimeControl(end_time=0.01, viscous="implicit"))
    sim = Simulation(scene, "cpu")
    flow = sim.stage("flow")
    assert flow.eps is None and flow.eps_old is None and flow.drag_coefficient is None and flow.face_force is None
    assert [s.name for s in sim.stages] == ["flow"]
    real = sim.real
    for c in range(3):
        assert flow._predict[c] is predictor_kernel(real, c, True, True, liquid_fraction=False, face_force=False)
        assert flow._correct[c] is correction_kernel(real, c)
        assert flow.viscous_cg[c].op._apply is helmholtz_kernels(real, c)[0]
    assert flow._rhs is poisson_kernels(real)[0] and flow.poisson._apply is poisson_kernels(real)[1]
    assert flow.poisson._beta_kernel is face_coefficient_kernel(real) and flow.poisson._beta_inputs == [flow.rho]


def test_mapped_force_is_minus_the_particle_forces():
    """After a step of moving particles in a moving liquid (drag, pressure, lift and added mass
    on, some particles fixed), the face forces summed over the faces times V_cell equal minus
    the particles' fluid forces summed, per component, to float64 round-off (a few additions
    per particle: 1e-12 of the sum of |F|)."""
    L = (0.02, 0.02, 0.04)
    scene = Scene(name="box", domain=Domain(lengths=L, cells=(4, 4, 8)), liquid=Fluid(1000.0, 1e-3),
                  boundaries=Boundaries(z_lo=Inflow((0.002, 0.001, 0.01)), z_hi=Outflow(0.0)),
                  gravity=(0.0, 0.0, -9.81), time=TimeControl(end_time=0.01, dt_max=1e-3),
                  numerics=Numerics(precision="float64"), output=OutputControl(sync_interval=1))
    rng = np.random.default_rng(7)
    n = 40
    data = dict(position=rng.uniform(0.1, 0.9, (n, 3)) * np.asarray(L), velocity=rng.normal(0, 0.01, (n, 3)),
                diameter=rng.uniform(0.5e-3, 1.5e-3, n), density=2500.0, fixed=rng.uniform(size=n) < 0.3)
    sim = WithParticles(scene, data, use_graph=False)
    with wp.ScopedDevice("cpu"):
        sim.advance(4)                       # a developing liquid
    F = sim.stage("particles").fluid_forces.fluid_force.numpy()
    Vc = float(np.prod(sim.grid.spacing))
    for c in range(3):
        total = sim.stage("flow").face_force[c].numpy().sum() * Vc
        assert total == pytest.approx(-F[:, c].sum(), abs=1e-12 * np.abs(F[:, c]).sum())
    assert np.abs(F).max() > 0


def test_coarse_fixed_bed_against_ergun():
    """The paper's packed bed on a 4 x 4 x 10 slice of its grid (cells 10 mm x 10 mm x 20 mm,
    the same 4 mm simple-cubic lattice of 3.95 mm spheres, 10 x 10 x 25 of them, a 0.1 m bed in a
    0.2 m column, free-slip walls): the mean pressure gradient inside the bed against eq 18
    from the same inputs.  Model error expected: none beyond round-off.  With 2.5 lattice
    spacings per cell the trilinear volume weights sum to the same solid fraction in every
    interior cell (0.504208, exactly the lattice's), so eps_f is uniform, the liquid moves at
    U0/eps_f through the bed, each particle sees that eps_f and that u, and -eps grad p = beta
    U0/eps (the mapped drag per volume) is eq 18 term by term.  What remains is the pressure
    solve (rtol 1e-6) and float32 round-off: bound 1e-4."""
    d, a, rho, mu, U = 3.95e-3, 4e-3, 1000.0, 0.01, 0.1
    z0 = 0.05
    ax = 0.002 + a * np.arange(10)
    X, Y, Z = np.meshgrid(ax, ax, z0 + 0.002 + a * np.arange(25), indexing="ij")
    x = np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1)
    scene = Scene(name="bed", domain=Domain(lengths=(0.04, 0.04, 0.2), cells=(4, 4, 10)), liquid=Fluid(rho, mu),
                  boundaries=Boundaries(x_lo=FreeSlip(), x_hi=FreeSlip(), y_lo=FreeSlip(), y_hi=FreeSlip(),
                                        z_lo=Inflow((0, 0, U)), z_hi=Outflow(0.0)),
                  time=TimeControl(end_time=0.5, viscous="implicit"))
    sim = WithParticles(scene, dict(position=x, velocity=np.zeros_like(x), diameter=np.full(len(x), d),
                                    density=2500.0, fixed=np.ones(len(x))))
    sim.run()
    eps = 1 - math.pi / 6 * (d / a) ** 3
    ergun = 150 * (1 - eps) ** 2 / eps ** 3 * mu * U / d ** 2 + 1.75 * (1 - eps) / eps ** 3 * rho * U ** 2 / d
    p = sim.stage("flow").p.numpy()[1:-1, 1:-1, 1:-1].mean(axis=(0, 1))
    z = sim.grid.centres(2)
    inside = (z > z0 + 0.02) & (z < z0 + 0.08)                   # away from the bed's ends
    slope = -np.polyfit(z[inside], p[inside], 1)[0]
    assert abs(slope / ergun - 1) < 1e-4, slope / ergun - 1
    # float32 atomic sums of the ~60 weighted shares per cell: 60 * 2^-24 = 4e-6
    np.testing.assert_allclose(sim.stage("flow").eps.numpy()[1:-1, 1:-1, 4:8], eps, rtol=1e-5)


def settling(ratio, two_way, cells=12, end_time=0.3, d=1e-3, rho_p=2500.0, mu=1e-3, precision="float32",
             dt_max=5e-3, history=None, sync_interval=50):
    """One particle released from rest at the top of a free-slip box ``cells`` wide (cell = ratio d)."""
    rho, g = 1000.0, 9.81
    h = ratio * d
    L = cells * h
    scene = Scene(name="settle", domain=Domain(lengths=(L, L, 2 * L), cells=(cells, cells, 2 * cells)),
                  liquid=Fluid(rho, mu), gravity=(0.0, 0.0, -g),
                  boundaries=Boundaries(*[FreeSlip()] * 6),
                  time=TimeControl(end_time=end_time, dt_max=dt_max, cfl=0.3, viscous="implicit"),
                  numerics=Numerics(precision=precision), output=OutputControl(sync_interval=sync_interval))
    x = np.array([[L / 2 + 0.3 * h, L / 2 + 0.2 * h, 1.7 * L]])
    sim = WithParticles(scene, dict(position=x, velocity=np.zeros((1, 3)), diameter=[d], density=rho_p, fixed=[0]),
                        options=Coupling(two_way=two_way))
    on_sync = None
    if history is not None:
        on_sync = lambda status, rows: history.append(-sim.particles.v.numpy()[0, 2])
    sim.run(on_sync=on_sync)
    return -sim.particles.v.numpy()[0, 2]


def terminal_velocity(d, rho_p, rho, mu, g):
    """|v| where |rho_p - rho| V g balances the Wen-Yu drag at eps = 1 (Schiller-Naumann; bisection)."""
    V = math.pi / 6 * d ** 3
    lo, hi = 1e-12, 100.0
    for _ in range(200):
        v = 0.5 * (lo + hi)
        re = rho * v * d / mu
        cd = 24.0 / re * (1 + 0.15 * re ** 0.687) if re < 1000 else 0.44
        lo, hi = (v, hi) if 0.75 * cd * rho * v * v / d * V < abs(rho_p - rho) * V * g else (lo, v)
    return 0.5 * (lo + hi)


def test_settling_sphere_one_way_reaches_the_analytic_terminal_velocity():
    """One-way coupling (the liquid stays at rest and hydrostatic): the implicit update's fixed
    point is the force balance of the drag law itself.  float64; after t = 0.5 s, 40 times the
    linearised relaxation time M/(K (1 + a)) = 0.012 s, the transient is e^-40 below round-off:
    to 1e-9 (in float32 the buoyancy from pressure differences carries ~1e-6)."""
    vt = terminal_velocity(1e-3, 2500.0, 1000.0, 1e-3, 9.81)
    assert settling(4.0, False, cells=6, end_time=0.5, precision="float64") / vt == pytest.approx(1.0, abs=1e-9)


def test_settling_sphere_two_way_at_four_diameters_per_cell():
    """Two-way coupling, 1 mm glass bead in water (Re_t = 146), cell = 4 d, 12 cells across:
    the particle's own disturbance of the liquid (its wake dragged along, its volume in eps_f)
    changes the terminal velocity by less than 2 % (the acceptance of the issue; measured
    +0.1 % on 16 cells, see cases/settling_sphere.py)."""
    vt = terminal_velocity(1e-3, 2500.0, 1000.0, 1e-3, 9.81)
    v = settling(4.0, True)
    assert abs(v / vt - 1.0) < 0.02, v / vt


def test_light_particles_two_way_stay_stable():
    """rho_p/rho = 0.1 (inertia 0.1 rho V against added mass 0.5 rho V and buoyancy rho V g):
    20 light 2 mm particles rising two-way coupled through a closed box (Re_t = 390,
    tau_p = 0.6 rho V / K = 0.013 s), at the CFL limit 1 (dt up to 0.02 s, above tau_p): no
    blow-up, every particle below 1.1 v_t, and the swarm's mean rise velocity within 5 % of the
    single-particle terminal velocity of the drag law (solids fraction 0.003: the particles'
    own disturbance of the liquid is a few % at 2.5 d per cell)."""
    rho, mu, d, rho_p = 1000.0, 1e-3, 2e-3, 100.0
    L = (0.04, 0.04, 0.08)
    scene = Scene(name="light", domain=Domain(lengths=L, cells=(8, 8, 16)), liquid=Fluid(rho, mu),
                  gravity=(0.0, 0.0, -9.81), time=TimeControl(end_time=0.2, cfl=1.0, dt_max=0.05, viscous="implicit"),
                  output=OutputControl(sync_interval=10))
    rng = np.random.default_rng(3)
    n = 20
    x = rng.uniform(0.2, 0.8, (n, 3)) * np.asarray(L) * np.array([1, 1, 0.5])
    sim = WithParticles(scene, dict(position=x, velocity=np.zeros((n, 3)), diameter=np.full(n, d), density=rho_p,
                                    fixed=np.zeros(n)))
    sim.run()
    v = sim.particles.v.numpy()
    vt = terminal_velocity(d, rho_p, rho, mu, 9.81)
    assert np.all(np.isfinite(v)) and np.abs(v).max() < 1.1 * vt
    assert abs(v[:, 2].mean() / vt - 1.0) < 0.05


def test_captured_step_equals_eager_launches():
    """The coupled step (particle forces with added mass, its u^{n-1} copies, the eps and force
    mapping, the drag coefficients, the preconditioner set-up) replays from the captured graph
    exactly as launched eagerly: bit-identical particles and liquid after 12 steps."""
    L = (0.02, 0.02, 0.04)
    scene = Scene(name="box", domain=Domain(lengths=L, cells=(4, 4, 8)), liquid=Fluid(1000.0, 1e-3),
                  gravity=(0.0, 0.0, -9.81), time=TimeControl(end_time=0.012, dt_max=1e-3),
                  numerics=Numerics(precision="float64"), output=OutputControl(sync_interval=4))
    rng = np.random.default_rng(11)
    n = 30
    data = dict(position=rng.uniform(0.1, 0.9, (n, 3)) * np.asarray(L), velocity=np.zeros((n, 3)),
                diameter=np.full(n, 1e-3), density=1500.0, fixed=np.zeros(n))
    runs = []
    for graph in (True, False):
        sim = WithParticles(scene, data, use_graph=graph)
        sim.run()
        assert (sim._graph is not None) == graph
        runs.append([sim.particles.x.numpy(), sim.particles.v.numpy(), sim.stage("flow").eps.numpy(),
                     *[u.numpy() for u in sim.stage("flow").u], sim.stage("flow").p.numpy()])
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)


def test_two_way_settling_at_dt_100_tau_p_is_stable():
    """The paper's particle (400 um, 3000 kg/m^3, mu = 0.1 Pa s: Stokes, tau_p = 3.1e-4 s
    with its added mass) two-way coupled with dt up to 100 tau_p over 1.9 s: finite, between
    the drag law's v_t and 1.5 v_t all along (faster than v_t: the liquid is dragged along;
    the first step, from p = 0, has no buoyancy yet and is left out), and at the end within
    1 % of the run at dt <= 10 tau_p.  (The velocity is not constant: the point particle's own
    disturbance varies by +-3 % with its place in the cell, a sawtooth with the period of a
    cell crossing, 0.45 s here, the same at both time steps.)"""
    d, rho_p, mu, rho = 4e-4, 3000.0, 0.1, 1000.0
    V = math.pi / 6 * d ** 3
    tau = (rho_p + 0.5 * rho) * V / (3 * math.pi * mu * d)
    vt = terminal_velocity(d, rho_p, rho, mu, 9.81)
    ends = []
    for factor in (100, 10):
        h = []
        ends.append(settling(2.5, True, cells=8, end_time=6000 * tau, d=d, rho_p=rho_p, mu=mu,
                             dt_max=factor * tau, history=h, sync_interval=1) / vt)
        h = np.array(h[1:]) / vt
        assert np.all(np.isfinite(h)) and np.all((h > 1.0) & (h < 1.5)), (factor, h)
    assert abs(ends[0] / ends[1] - 1.0) < 0.01, ends
