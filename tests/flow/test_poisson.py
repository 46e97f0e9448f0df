"""The PCG pressure solver on a manufactured two-layer problem with a density jump of 1000.

Domain [0, 1] x [0, 0.75] x [0, 1]; rho = 1000 below z = 0.5, 1 above, the jump on a
cell face (even nz).  The exact pressure is

    p = (1 + cos(pi x / Lx) cos(pi y / Ly)) g(z) + P0

so dp/dn = 0 on the four side walls (the 1 gives the slab averages along z a non-trivial
profile, the part the slab preconditioner's coarse solve acts on), with the piecewise profile (r = rho_light / rho_heavy)

    g(z) = cos(pi z) + K                                          z < 1/2   (heavy)
    g(z) = K - r sin(pi (z - 1/2)) + (1 - cos(2 pi (z - 1/2))) / 2 z > 1/2   (light)

which is continuous at z = 1/2 (both sides K), has a continuous flux: g'/rho is -pi/rho_heavy
on the heavy side and -r pi / rho_light = -pi/rho_heavy on the light side, and g'(0) = 0,
g'(1) = 0 (so the bottom is Neumann, and with no outflow all six faces are).  With K = r - 1,
g(1) = 0: p = P0 on the top face, an outflow boundary with pressure P0.

The solver solves  A x = -div(1/rho_f grad x) = b  with homogeneous ghost values; the
prescribed P0 enters b as the lift  b = f - A_ghost(0)  (A_ghost: the same 7-point stencil
with the non-homogeneous ghost fill).  rho_f is the arithmetic face mean of rho, i.e. the
harmonic mean of 1/rho: exactly the flux-continuous coefficient for a jump on the face.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import warp as wp

from warpvofdp.stages.flow import BoundaryData
from warpvofdp.grid import Grid
from warpvofdp.kernels.pressure import poisson_kernels
from warpvofdp.solvers.linear import ConjugateGradient, SlabJacobiPreconditioner
from warpvofdp.solvers.pressure import PoissonOperator, make_pressure_preconditioner
from warpvofdp.scene import Boundaries, Domain, Fluid, Outflow, Scene, TimeControl

DEVICE = "cpu"
EPS64 = float(np.finfo(np.float64).eps)
LENGTHS = (1.0, 0.75, 1.0)
RHO_HEAVY, RHO_LIGHT = 1000.0, 1.0
R = RHO_LIGHT / RHO_HEAVY
P0 = 0.25
K_DIRICHLET = R - 1.0          # g(1) = 0: p = P0 on the outflow face z = 1
KXY2 = math.pi ** 2 * (1.0 / LENGTHS[0] ** 2 + 1.0 / LENGTHS[1] ** 2)
MAX_ITER = 1000


def g_profile(z, K):
    s = z - 0.5
    return np.where(z < 0.5, np.cos(np.pi * z) + K,
                    K - R * np.sin(np.pi * s) + 0.5 * (1.0 - np.cos(2.0 * np.pi * s)))


def g_second(z):
    s = z - 0.5
    return np.where(z < 0.5, -np.pi ** 2 * np.cos(np.pi * z),
                    R * np.pi ** 2 * np.sin(np.pi * s) + 2.0 * np.pi ** 2 * np.cos(2.0 * np.pi * s))


def centres(grid):
    return np.meshgrid(*(grid.centres(a) for a in range(3)), indexing="ij")


def exact_pressure(grid, K, p0):
    x, y, z = centres(grid)
    return (1.0 + np.cos(np.pi * x / LENGTHS[0]) * np.cos(np.pi * y / LENGTHS[1])) * g_profile(z, K) + p0


def exact_source(grid, K):
    """f = -div(1/rho grad p) = (1/rho) (cos cos kxy^2 g - (1 + cos cos) g'') in each layer."""
    x, y, z = centres(grid)
    beta = np.where(z < 0.5, 1.0 / RHO_HEAVY, 1.0 / RHO_LIGHT)
    cxy = np.cos(np.pi * x / LENGTHS[0]) * np.cos(np.pi * y / LENGTHS[1])
    return beta * (cxy * KXY2 * g_profile(z, K) - (1.0 + cxy) * g_second(z))


def build(cells, boundaries, preconditioner, rtol):
    scene = Scene(name="pcg", domain=Domain(lengths=LENGTHS, cells=cells), liquid=Fluid(RHO_HEAVY, 1e-3),
                  time=TimeControl(end_time=1.0), boundaries=boundaries)
    grid = Grid(cells, LENGTHS)
    bc = BoundaryData(scene, grid, wp.float64, DEVICE)
    rho_np = np.full(grid.cell_shape, RHO_LIGHT)
    rho_np[:, :, 1:cells[2] // 2 + 1] = RHO_HEAVY   # cells k = 1..nz/2 lie below z = 0.5
    rho = wp.array(rho_np, dtype=wp.float64, device=DEVICE)
    bc.fill_scalar(rho)
    op = PoissonOperator(grid, bc, rho, wp.float64, DEVICE)
    op.update_coefficients()
    singular = not scene.boundaries.has_pressure_outlet
    if preconditioner == "slab":   # slabs along z (x is as long: the flow stage would take x)
        pre = SlabJacobiPreconditioner(op, wp.float64, DEVICE, axis=2, bc_kind=bc.kind, singular=singular)
    else:
        pre = make_pressure_preconditioner(preconditioner, op, LENGTHS, singular, wp.float64, DEVICE)
    pre.setup()
    cg = ConjugateGradient(op, pre, wp.float64, DEVICE, rtol=rtol, max_iter=MAX_ITER, singular=singular)
    return SimpleNamespace(scene=scene, grid=grid, bc=bc, rho=rho, op=op, pre=pre, cg=cg, singular=singular)


def interior(a):
    return a[1:-1, 1:-1, 1:-1]


def ghosted(grid, inner):
    a = np.zeros(grid.cell_shape)
    a[1:-1, 1:-1, 1:-1] = inner
    return wp.array(a, dtype=wp.float64, device=DEVICE)


def apply_with_ghosts(s, x_inner, homogeneous):
    """The 7-point stencil on x after the (non-)homogeneous pressure ghost fill."""
    x = ghosted(s.grid, x_inner)
    s.bc.fill_pressure(x, homogeneous=homogeneous)
    y = wp.zeros(s.grid.cell_shape, dtype=wp.float64, device=DEVICE)
    wp.launch(poisson_kernels(wp.float64)[1], dim=s.grid.cells, inputs=[x, *s.op.beta, s.op.inv_dx, s.op.offset, y],
              device=DEVICE)
    return interior(y.numpy())


def lift(s):
    """b = f - A_ghost(0): the prescribed outflow pressure moved to the right-hand side."""
    return -apply_with_ghosts(s, np.zeros(s.grid.cells), homogeneous=False)


def solve(s, b):
    """x with A x = b by PCG from x0 = 0; returns (x interior, iterations, reported rel. residual,
    true rel. residual ||b' - A x|| / ||b'||, b' = b minus its mean in the singular case)."""
    wp.copy(s.cg.residual, ghosted(s.grid, b))
    if s.singular:
        b = b - b.mean()   # what the solver's mean removal does: the true residual refers to it
    x = wp.zeros(s.grid.cell_shape, dtype=wp.float64, device=DEVICE)
    s.cg.solve(x)
    iterations, rel = s.cg.result()
    Ax = wp.zeros(s.grid.cell_shape, dtype=wp.float64, device=DEVICE)
    s.op.apply(x, Ax)
    true_rel = np.linalg.norm(b - interior(Ax.numpy())) / np.linalg.norm(b)
    return interior(x.numpy()), iterations, rel, true_rel


def neumann_dirichlet_min_eig(n, h):
    """Smallest eigenvalue of the 1-D unit-coefficient operator on n cells: Neumann at the low
    end (ghost = interior), Dirichlet on the high face (ghost = -interior)."""
    T = (np.diag(np.full(n, 2.0)) - np.diag(np.ones(n - 1), 1) - np.diag(np.ones(n - 1), -1)) / h ** 2
    T[0, 0] = 1.0 / h ** 2
    T[-1, -1] = 3.0 / h ** 2
    return np.linalg.eigvalsh(T)[0]


def eigenvalue_bounds(grid, singular):
    """(lower bound of the smallest relevant eigenvalue, upper bound of the largest) of A.

    lambda_max <= 4 beta_max sum_d 1/dx_d^2 (Gershgorin: every row, Dirichlet rows included,
    has |diagonal| + sum |off-diagonal| <= 4 beta_max w_d per axis).  Every face coefficient is
    >= beta_min = 1/rho_heavy (the jump face has 2/(rho_1 + rho_2) > 1/rho_heavy), so
    A >= beta_min A_1 with A_1 the unit-coefficient operator of the same boundary conditions,
    which is separable: with Dirichlet on z_hi its smallest eigenvalue is the 1-D
    Neumann/Dirichlet one along z (the x, y parts have the constant, eigenvalue 0); for all
    Neumann the smallest non-zero one, min_d (4/dx_d^2) sin^2(pi/(2 n_d)), is the bound on the
    complement of the constants, where the singular solver works."""
    h = grid.spacing
    lam_max = 4.0 * (1.0 / RHO_LIGHT) * sum(1.0 / d ** 2 for d in h)
    if singular:
        lam_min = min(4.0 / d ** 2 * math.sin(math.pi / (2 * n)) ** 2 for d, n in zip(h, grid.cells))
    else:
        lam_min = neumann_dirichlet_min_eig(grid.cells[2], h[2])
    return lam_min / RHO_HEAVY, lam_max


def error_bound(grid, singular, b, true_rel):
    """||x - x_exact||_2 <= ||b - A x||_2 / lambda_min (on the complement of the constants in
    the singular case, where b, A x and so the residual have zero mean)."""
    lam_min, _ = eigenvalue_bounds(grid, singular)
    return true_rel * np.linalg.norm(b) / lam_min


# a row of A has 7 entries: one product A p rounds by <= 7 eps |A| |p|
NNZ = 7


PRECONDITIONERS = ["jacobi", "slab", "multigrid"]
OUTFLOW_TOP = Boundaries(z_hi=Outflow(P0))


@pytest.mark.parametrize("preconditioner", PRECONDITIONERS)
def test_recovers_discrete_solution(preconditioner, record_property):
    """b = A p_d for the exact p at the cell centres: the solve must give back p_d, to within
    ||b - A x|| / lambda_min(A) (<= cond(A) * rtol * ||p_d||), the 2-norm error bound of any
    approximate solution, lambda_min bounded from below in eigenvalue_bounds."""
    cells = (16, 16, 16)
    rtol = 1e-10
    s = build(cells, OUTFLOW_TOP, preconditioner, rtol)
    p_d = exact_pressure(s.grid, K_DIRICHLET, P0)
    b = apply_with_ghosts(s, p_d, homogeneous=False) + lift(s)   # = A_hom p_d
    x, iterations, rel, true_rel = solve(s, b)
    record_property("iterations", iterations)
    assert iterations < MAX_ITER
    assert rel <= rtol
    err = np.linalg.norm(x - p_d)
    assert err <= error_bound(s.grid, False, b, true_rel) * (1 + 1e-6), (err, true_rel)
    # the recursively updated residual the solver reports tracks the true one: their gap is the
    # rounding drift of CG, <= NNZ eps per update relative to ||A|| ||x_k|| <= kappa ||b||
    lam_min, lam_max = eigenvalue_bounds(s.grid, False)
    assert abs(true_rel - rel) <= iterations * NNZ * EPS64 * (1 + lam_max / lam_min)


def discretisation_error(cells, preconditioner, record_property):
    """(RMS error, max error) of the solution against p at the cell centres."""
    rtol = 1e-12
    s = build(cells, OUTFLOW_TOP, preconditioner, rtol)
    b = exact_source(s.grid, K_DIRICHLET) + lift(s)
    x, iterations, rel, true_rel = solve(s, b)
    record_property(f"iterations_{cells[0]}", iterations)
    assert iterations < MAX_ITER
    assert rel <= rtol
    e = x - exact_pressure(s.grid, K_DIRICHLET, P0)
    # the algebraic error, whose 2-norm (and so also max norm) is <= ||r||_2 / lambda_min,
    # must be < 1 % of the discretisation error in the max norm (<= its 2-norm) so that it cannot
    # move either observed order by more than log2(1.01/0.99) = 0.03
    algebraic = error_bound(s.grid, False, b, true_rel)
    assert algebraic <= 0.01 * np.max(np.abs(e)), (algebraic, np.max(np.abs(e)))
    return math.sqrt(np.mean(e ** 2)), np.max(np.abs(e))


@pytest.mark.parametrize("preconditioner", PRECONDITIONERS)
def test_second_order_convergence(preconditioner, record_property):
    """Analytic source at the cell centres, error against p at the centres, h = 1/8 and 1/16.

    The scheme is second order: away from the jump the usual O(h^2) truncation; on the jump face
    the flux 2 (p_2 - p_1)/((rho_1 + rho_2) h) errs by O(h) (from g'' jumping) but that error acts
    on one face of width h and changes p by O(h^2); the Dirichlet ghost and the centre-point
    source are second order too.  With e(h) = C h^2 (1 + a h + ...) the observed order between
    h and h/2 is 2 + log2((1 + a h)/(1 + a h/2)) ~ 2 + a h / (2 ln 2).

    - RMS (discrete L2) error: measured 2.04 (a h ~ +0.06 at h = 1/8);
    - max error (in the top corners, next to the Dirichlet face, where the h^3 term is larger):
      measured 1.88 (a h ~ -0.15), and 1.95, 1.98 for 16/32 and 32/64 offline, the deviation
      from 2 halving with h as the a h term predicts.
    The bound 1.8 allows a h down to -0.23 at h = 1/8, i.e. ~1.5 times the measured correction;
    a first-order defect (a wrong jump coefficient, a first-order boundary) gives order ~1."""
    rms8, max8 = discretisation_error((8, 8, 8), preconditioner, record_property)
    rms16, max16 = discretisation_error((16, 16, 16), preconditioner, record_property)
    order_rms, order_max = math.log2(rms8 / rms16), math.log2(max8 / max16)
    record_property("order_rms", order_rms)
    record_property("order_max", order_max)
    assert order_rms >= 1.8, (rms8, rms16, order_rms)
    assert order_max >= 1.8, (max8, max16, order_max)
    # sanity bound on the constant of the h^2 law: e/h^2 is O(the second derivatives),
    # |(1 + cos cos) g''| <= 2 * 2 pi^2 ~ 40 (measured e/h^2 ~ 4.6); an O(1) error that happens
    # to fall like h^2 between these two grids would not pass
    assert max16 <= 40.0 * (1.0 / 16) ** 2


@pytest.mark.parametrize("shift", [0.0, 0.3], ids=["compatible", "shifted"])
@pytest.mark.parametrize("preconditioner", PRECONDITIONERS)
def test_singular_all_neumann(preconditioner, shift, record_property):
    """No outflow: A is singular (null space: the constants).  b = A p_d is compatible (zero
    sum); with a constant 0.3 added it is not, and the solver's mean removal must make it so.
    Either way the solution must match p_d up to a constant, within ||r|| / lambda_2."""
    cells = (12, 12, 16)
    rtol = 1e-10
    p0 = 3.0
    s = build(cells, Boundaries(), preconditioner, rtol)
    assert s.singular
    p_d = exact_pressure(s.grid, 0.0, p0)       # K = 0: g'(1) = 0 as well
    b = apply_with_ghosts(s, p_d, homogeneous=True)
    x, iterations, rel, true_rel = solve(s, b + shift)
    record_property("iterations", iterations)
    assert iterations < MAX_ITER
    assert rel <= rtol
    diff = x - p_d
    diff -= diff.mean()
    assert np.linalg.norm(diff) <= error_bound(s.grid, True, b - b.mean(), true_rel) * (1 + 1e-6)
    assert np.all(np.isfinite(x))


@pytest.mark.parametrize("preconditioner", PRECONDITIONERS)
def test_finite_termination(preconditioner, record_property):
    """PCG ends in at most n iterations for n unknowns (exact arithmetic: the Krylov space is then
    complete).  Random rho in 1..1000 on 3 x 2 x 4 cells, n = 24, rtol 1e-10 (measured 22 to 23
    for both).  Rounding (cond(M^-1 A) ~ 1e3, eps ~ 1e-16) can delay it by a step or two, hence
    n + 2; a broken recursion does not come close (beta off by 10 %: 65 to 200+ iterations)."""
    cells = (3, 2, 4)
    s = build(cells, OUTFLOW_TOP, preconditioner, 1e-10)
    rho = 10.0 ** np.random.default_rng(11).uniform(0.0, 3.0, s.grid.cell_shape)
    wp.copy(s.rho, wp.array(rho, dtype=wp.float64, device=DEVICE))
    s.bc.fill_scalar(s.rho)
    s.op.update_coefficients()
    s.pre.setup()
    b = np.random.default_rng(12).uniform(-1.0, 1.0, cells)
    x, iterations, rel, true_rel = solve(s, b)
    record_property("iterations", iterations)
    n = int(np.prod(cells))
    assert iterations <= n + 2
    assert rel <= 1e-10
    # reported and true residual agree to the rounding drift (see test_recovers_discrete_solution;
    # the eigenvalue bounds hold for any rho in [1, 1000])
    lam_min, lam_max = eigenvalue_bounds(s.grid, False)
    assert abs(true_rel - rel) <= iterations * NNZ * EPS64 * (1 + lam_max / lam_min)


@pytest.mark.parametrize("case", ["dirichlet", "singular"])
def test_slab_preconditioner_is_the_two_level_formula(case):
    """z = D^-1 r + P (P^T A P)^-1 P^T r with P the slab indicators along z; P^T A P computed
    here by applying A to the indicator vectors (for the singular problem its first diagonal
    entry doubled, the documented pinning, and the inverse projected: Q G^-1 Q with
    Q = I - 1 1^T / m).  Outflows on x_lo and z_hi exercise the Dirichlet corrections of the
    coarse operator on a side face and along the slab axis."""
    cells = (6, 5, 8)
    bounds = Boundaries(x_lo=Outflow(0.0), z_hi=Outflow(0.0)) if case == "dirichlet" else Boundaries()
    s = build(cells, bounds, "slab", 1e-8)
    m = cells[2]
    G = np.zeros((m, m))
    for k in range(m):
        e = np.zeros(cells)
        e[:, :, k] = 1.0
        y = wp.zeros(s.grid.cell_shape, dtype=wp.float64, device=DEVICE)
        s.op.apply(ghosted(s.grid, e), y)
        G[:, k] = interior(y.numpy()).sum(axis=(0, 1))
    if s.singular:
        G[0, 0] *= 2.0
    r = np.random.default_rng(5).uniform(-1.0, 1.0, cells)
    z = wp.zeros(s.grid.cell_shape, dtype=wp.float64, device=DEVICE)
    s.pre.apply(ghosted(s.grid, r), z)
    inv_diag = interior(s.pre.inv_diag.numpy())
    Q = np.eye(m) - np.ones((m, m)) / m if s.singular else np.eye(m)
    coarse = Q @ np.linalg.solve(G, Q @ r.sum(axis=(0, 1)))
    expected = r * inv_diag + coarse[None, None, :]
    # the coarse solve (Thomas algorithm, backward stable for this diagonally dominant SPD
    # matrix) and numpy's each err by <= cond(G) * c eps relative to the coarse solution, c
    # covering the O(1) roundings per row of the assembly, the slab sums over <= 30 cells, the
    # elimination and the two mean removals: c = 64 (both sides); the Jacobi part is one
    # product, exact to 1 rounding
    coarse = np.abs(np.linalg.solve(G, Q @ r.sum(axis=(0, 1))))
    tol = np.linalg.cond(G) * 64 * EPS64 * coarse.max() + 2 * EPS64 * np.abs(r * inv_diag)
    assert np.all(np.abs(interior(z.numpy()) - expected) <= tol)


@pytest.mark.parametrize("preconditioner", PRECONDITIONERS)
def test_repeated_solves_are_independent(preconditioner):
    """The solver keeps its scalars on the device across solves (one per time step), so nothing
    of one solve may leak into the next.  The second right-hand side is the first times 2^-40:
    every floating-point operation of the solve then scales exactly (a power of two), so the
    iteration count must repeat and the iterate must be the first times 2^-40, bit for bit.
    A leftover (r, r) of the first solve (~rtol^2 |b|^2 = 1e-16 |b|^2) would swamp the second's
    initial (r, r) (2^-80 |b|^2 ~ 8e-25 |b|^2) and stop it early."""
    cells = (8, 8, 12)
    s = build(cells, OUTFLOW_TOP, preconditioner, 1e-8)
    b = apply_with_ghosts(s, exact_pressure(s.grid, K_DIRICHLET, P0), homogeneous=False) + lift(s)
    scale = 2.0 ** -40
    x1, it1, rel1, _ = solve(s, b)
    x2, it2, rel2, _ = solve(s, b * scale)
    assert it1 == it2 and rel1 == rel2
    assert np.array_equal(x1 * scale, x2)
