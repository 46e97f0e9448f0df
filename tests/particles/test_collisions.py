"""Hard-sphere collisions of the particle stage (CPU): binary, wall, chains, against analytic results.

Round-off: the state is float64 and one collision takes some tens of
operations on values of order 1, so the post-collision velocities agree
with the analytic ones to a few ulp of the largest velocity; positions
(~1e-2 m) to a few ulp of the box size.  Tolerances below are 1e-12
relative, three to four orders above that and far below any modelling error.
"""
import math

import numpy as np
import pytest

from support.particle_helpers import make_stage, reference_collide, reference_steps, run

D = 1e-3          # diameter [m]
RHO = 2500.0      # density [kg/m^3]
M = RHO * math.pi * D ** 3 / 6
I = M * D ** 2 / 10
R = D / 2
RTOL = 1e-12


def momentum(st):
    return M * st["velocities"].sum(axis=0)


def energy(st):
    return 0.5 * M * np.sum(st["velocities"] ** 2) + 0.5 * I * np.sum(st["angular_velocities"] ** 2)


def test_head_on_equal_masses_exchange_with_restitution():
    # two spheres 2 mm apart (surface gap 1 mm) closing at 2 m/s meet at t = 0.5 ms
    e = 0.7
    st = make_stage([[0.009, 0.01, 0.01], [0.011, 0.01, 0.01]], [[1.0, 0, 0], [-1.0, 0, 0]], pp=(e, 0.3, 0.1),
                    dt=1e-3)
    info = run(st)[0]
    s = st.host_state()
    # head-on: v_a' = (1 - e)/2 v_a + (1 + e)/2 v_b
    va = (1 - e) / 2 * 1.0 + (1 + e) / 2 * -1.0
    np.testing.assert_allclose(s["velocities"], [[va, 0, 0], [-va, 0, 0]], rtol=0, atol=RTOL)
    np.testing.assert_array_equal(s["angular_velocities"], 0.0)
    # contact at x = 0.0095 / 0.0105 at t = 0.5 ms, then 0.5 ms at the new speeds
    np.testing.assert_allclose(s["positions"][:, 0], [0.0095 + va * 0.5e-3, 0.0105 - va * 0.5e-3], rtol=0,
                               atol=RTOL * 0.02)
    assert info["collisions"] == 1 and info["max_overlap"] <= 1e-12


@pytest.mark.parametrize("beta, mu, branch", [(0.33, 10.0, "stick"), (0.33, 0.01, "slide"), (1.0, 1e9, "stick")])
def test_oblique_pair_both_branches(beta, mu, branch):
    e = 0.9
    xa, xb = np.array([0.009, 0.01, 0.01]), np.array([0.0106, 0.0108, 0.0101])
    va, vb = np.array([1.0, 0.3, -0.2]), np.array([-0.8, -0.4, 0.1])
    wa, wb = np.array([30.0, -50.0, 10.0]), np.array([-20.0, 0.0, 60.0])
    dt = 2e-3
    st = make_stage([xa, xb], [va, vb], [wa, wb], pp=(e, beta, mu), dt=dt)
    run(st)
    s = st.host_state()
    # reference: contact time from the quadratic, then the impulse from the model's conditions
    dx, dv = xa - xb, va - vb
    t_c = min(np.roots([dv @ dv, 2 * dx @ dv, dx @ dx - D ** 2]).real)
    xa_c, xb_c = xa + va * t_c, xb + vb * t_c
    ref = reference_collide(xa_c, va, wa, M, R, xb_c, vb, wb, M, R, e, beta, mu)
    n = (xb_c - xa_c) / D
    g = (va - vb) + np.cross(R * wa + R * wb, n)
    gt = g - (g @ n) * n
    stick_needed = (1 + beta) * np.linalg.norm(gt) / (7 / M)
    assert (stick_needed <= mu * (1 + e) * (g @ n) / (2 / M)) == (branch == "stick")
    scale = 60.0
    np.testing.assert_allclose(s["velocities"], [ref[0], ref[2]], rtol=0, atol=RTOL * scale)
    np.testing.assert_allclose(s["angular_velocities"], [ref[1], ref[3]], rtol=0, atol=RTOL * scale / R)
    np.testing.assert_allclose(s["positions"], [xa_c + ref[0] * (dt - t_c), xb_c + ref[2] * (dt - t_c)], rtol=0,
                               atol=1e-15)
    # conservation: momentum exactly; angular momentum about the contact point per sphere
    np.testing.assert_allclose(momentum(s), M * (va + vb), rtol=0, atol=RTOL * M)
    c = xa_c + R * n
    for k, (x0, v0, w0) in enumerate([(xa_c, va, wa), (xb_c, vb, wb)]):
        L0 = I * w0 + M * np.cross(x0 - c, v0)
        L1 = I * s["angular_velocities"][k] + M * np.cross(x0 - c, s["velocities"][k])
        np.testing.assert_allclose(L1, L0, rtol=0, atol=RTOL * M * D * scale)
    # the contact conditions themselves
    va2, vb2 = s["velocities"]
    wa2, wb2 = s["angular_velocities"]
    g2 = (va2 - vb2) + np.cross(R * wa2 + R * wb2, n)
    assert g2 @ n == pytest.approx(-e * (g @ n), abs=1e-12)
    if branch == "stick":
        np.testing.assert_allclose(g2 - (g2 @ n) * n, -beta * gt, atol=1e-11)
    e0 = 0.5 * M * (va @ va + vb @ vb) + 0.5 * I * (wa @ wa + wb @ wb)
    assert energy(s) <= e0 * (1 + 1e-14)
    if beta == 1.0 and e == 1.0:
        assert energy(s) == pytest.approx(e0, rel=1e-13)


def test_kinetic_energy_never_increases_random_collisions():
    rng = np.random.default_rng(3)
    for _ in range(25):
        e, beta, mu = rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0, 1)
        va, vb = rng.normal(size=3), rng.normal(size=3)
        wa, wb = rng.normal(size=3) * 1e3, rng.normal(size=3) * 1e3
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        # place them touching, approaching along n
        xa = np.array([0.01, 0.01, 0.01])
        xb = xa + D * n
        if (va - vb) @ n <= 0:
            va, vb = vb, va
        st = make_stage([xa, xb], [va, vb], [wa, wb], pp=(e, beta, mu), dt=1e-6)
        e0 = 0.5 * M * (va @ va + vb @ vb) + 0.5 * I * (wa @ wa + wb @ wb)
        info = run(st)[0]
        s = st.host_state()
        assert info["collisions"] == 1
        assert energy(s) <= e0 * (1 + 1e-13)
        np.testing.assert_allclose(momentum(s), M * (va + vb), rtol=0, atol=1e-12 * M * 3)


def test_elastic_smooth_conserves_energy_exactly():
    rng = np.random.default_rng(5)
    va, vb = rng.normal(size=3), rng.normal(size=3)
    n = np.array([1.0, 0.2, -0.1]) / np.linalg.norm([1.0, 0.2, -0.1])
    xa = np.array([0.01, 0.01, 0.01])
    if (va - vb) @ n <= 0:
        va, vb = vb, va
    st = make_stage([xa, xa + D * n], [va, vb], rng.normal(size=(2, 3)) * 100, pp=(1.0, 0.5, 0.0), dt=1e-6)
    s0 = st.host_state()
    run(st)
    assert energy(st.host_state()) == pytest.approx(energy(s0), rel=1e-14)


@pytest.mark.parametrize("beta, mu", [(0.33, 10.0), (0.33, 0.05), (0.0, 1e9)])
def test_wall_oblique_analytic(beta, mu):
    # a non-spinning sphere hits the floor: v_n' = -e v_n; sticking v_t' = (5 - 2 beta)/7 v_t,
    # sliding v_t' = v_t - mu (1 + e) |v_n| (the classic results of the model)
    e = 0.8
    vt, vn = 0.6, -1.0
    st = make_stage([[0.01, 0.01, 0.0011]], [[vt, 0.0, vn]], pw=(e, beta, mu), dt=1e-3)
    info = run(st)[0]
    s = st.host_state()
    stick = (1 + beta) * vt * 2 / 7 <= mu * (1 + e) * abs(vn)
    vt2 = (5 - 2 * beta) / 7 * vt if stick else vt - mu * (1 + e) * abs(vn)
    # the tangential impulse m (vt2 - vt) x at the arm -R z turns the sphere about y:
    # torque = (-R z) x (m dvt x) = -R m dvt y
    wy = -R * M * (vt2 - vt) / I
    np.testing.assert_allclose(s["velocities"][0], [vt2, 0.0, -e * vn], rtol=0, atol=RTOL)
    np.testing.assert_allclose(s["angular_velocities"][0], [0.0, wy, 0.0], rtol=0, atol=RTOL / R)
    assert info["wall_collisions"] == 1
    if stick:  # the slip of the contact point (at -R z) reverses to -beta times
        slip = s["velocities"][0, 0] + np.cross(s["angular_velocities"][0], [0, 0, -R])[0]
        assert slip == pytest.approx(-beta * vt, abs=1e-12)
    e0 = 0.5 * M * (vt ** 2 + vn ** 2)
    assert energy(s) <= e0 * (1 + 1e-14)


def test_fixed_particle_is_an_immovable_sphere():
    # a moving sphere hits a fixed one head on: elastic -> velocity reversed, the fixed one unmoved
    st = make_stage([[0.008, 0.01, 0.01], [0.01, 0.01, 0.01]], [[1.0, 0, 0], [0.0, 0, 0]], fixed=[False, True],
                    pp=(1.0, 0.3, 0.1), dt=2e-3)
    info = run(st)[0]
    s = st.host_state()
    np.testing.assert_allclose(s["velocities"], [[-1.0, 0, 0], [0, 0, 0]], atol=RTOL)
    np.testing.assert_array_equal(s["positions"][1], [0.01, 0.01, 0.01])
    # contact after 1 mm (t = 1 ms), back 1 mm in the remaining 1 ms
    np.testing.assert_allclose(s["positions"][0], [0.008, 0.01, 0.01], atol=1e-15)
    assert info["collisions"] == 1


def test_newtons_cradle_resolved_in_time_order():
    # five touching spheres in a row, a sixth hits the end: elastic, so the momentum runs through
    # the chain one collision at a time and only the far sphere leaves (unique by event order)
    x = [[0.005 + k * D, 0.01, 0.01] for k in range(5)]
    x = [[0.002, 0.01, 0.01]] + x
    v = [[1.0, 0, 0]] + [[0.0, 0, 0]] * 5
    st = make_stage(x, v, pp=(1.0, 0.0, 0.0), dt=4e-3, box=(0.03, 0.02, 0.02))
    info = run(st)[0]
    s = st.host_state()
    np.testing.assert_allclose(s["velocities"][:, 0], [0, 0, 0, 0, 0, 1.0], atol=1e-12)
    assert info["collisions"] == 5
    assert info["max_overlap"] <= 1e-12


def test_sandwich_against_serial_reference():
    # the middle sphere is hit from the left first, then (moving) meets the right one earlier
    # than it would have: the result depends on the order, which the reference fixes
    x = np.array([[0.006, 0.01, 0.01], [0.009, 0.01, 0.01], [0.0131, 0.0101, 0.01]])
    v = np.array([[2.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-1.5, 0.0, 0.0]])
    w = np.zeros((3, 3))
    pp = (0.8, 0.33, 0.1)
    st = make_stage(x, v, w, pp=pp, pw=pp, dt=2e-3)
    counts = [i["collisions"] for i in run(st, 3)]
    s = st.host_state()
    xr, vr, wr, cr = reference_steps(x, v, w, [R] * 3, [M] * 3, (0, 0, 0), (0.02,) * 3, 2e-3, 3, pp, pp)
    assert counts == cr
    np.testing.assert_allclose(s["positions"], xr, atol=1e-14)
    np.testing.assert_allclose(s["velocities"], vr, atol=1e-12)
    np.testing.assert_allclose(s["angular_velocities"], wr, atol=1e-9)


def test_small_gas_matches_serial_reference():
    # 27 spheres with walls, gravity and friction, 40 steps with several collisions per step:
    # the parallel rounds give the serial event order
    rng = np.random.default_rng(11)
    g = np.stack(np.meshgrid(*[np.arange(3)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = 0.0012 + g * 0.002 + rng.uniform(-2e-4, 2e-4, size=(27, 3))
    v = rng.normal(size=(27, 3)) * 0.3
    w = rng.normal(size=(27, 3)) * 50.0
    pp, pw = (0.9, 0.33, 0.1), (0.8, 0.4, 0.2)
    box = (0.0064, 0.0064, 0.0064)
    dt = 1e-3
    st = make_stage(x, v, w, pp=pp, pw=pw, dt=dt, box=box, gravity=(0, 0, -9.81), elastic_below=0.0)
    counts = [i["collisions"] + i["wall_collisions"] for i in run(st, 40)]
    s = st.host_state()
    xr, vr, wr, cr = reference_steps(x, v, w, [R] * 27, [M] * 27, (0, 0, 0), box, dt, 40, pp, pw, (0, 0, -9.81))
    assert sum(counts) > 150
    assert counts == cr
    np.testing.assert_allclose(s["positions"], xr, atol=1e-10)
    np.testing.assert_allclose(s["velocities"], vr, atol=1e-7)


def test_dense_gas_event_order_needs_the_causality_test():
    # 64 spheres at solids fraction 0.3, ~15 events per step: with the neighbourhood test
    # (safety_hops = 2, the default) the parallel rounds reproduce the serial reference event
    # for event (events per step equal, positions to round-off amplified by ~600 collisions);
    # with the bare rule of "earliest for both particles" (safety_hops = 0) an event next door
    # can change a neighbour's path first, and the run departs from the reference at once
    from warpvofdp.scene.particles import ParticleSet, RandomParticles, Species
    n, phi, dt = 64, 0.3, 5e-4
    L = (n * np.pi * D ** 3 / 6 / phi) ** (1 / 3)
    a = ParticleSet(species=(Species(D, RHO),), groups=(RandomParticles(lo=(0, 0, 0), hi=(L,) * 3, count=n,
                                                                        granular_temperature=0.01, seed=5),)).arrays()
    x, v, w = a.positions, a.velocities, np.zeros((n, 3))
    pp = (0.9, 0.33, 0.1)
    xr, _, _, cr = reference_steps(x, v, w, [R] * n, [M] * n, (0, 0, 0), (L,) * 3, dt, 40, pp, pp)
    assert sum(cr) > 500
    results = {}
    for hops in (0, 2):
        st = make_stage(x, v, w, pp=pp, pw=pp, dt=dt, box=(L,) * 3, safety_hops=hops, elastic_below=0.0)
        infos = run(st, 40)
        results[hops] = ([i["collisions"] + i["wall_collisions"] for i in infos],
                         np.abs(st.host_state()["positions"] - xr).max() / D, sum(i["overlap_pushes"] for i in infos))
    counts, dev, pushes = results[2]
    assert counts == cr and dev < 1e-9 and pushes == 0
    counts, dev, pushes = results[0]
    assert counts != cr and dev > 1e-3 and pushes > 0
