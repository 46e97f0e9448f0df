"""Analytic square-duct solution (paper eq. 17): checks with derived tolerances."""
from __future__ import annotations

import math

import numpy as np
import pytest

from warpvofdp.analysis.analytic import (
    SHAPE_TOL,
    _series,
    _tail_bound,
    duct_mean_shape,
    duct_normalised_velocity,
    duct_pressure_gradient,
    duct_profile_shape,
    duct_velocity,
)

RNG = np.random.default_rng(1234)


def _unswapped(xi, eta, terms):
    """Eq. 17 summed literally (no xi <-> eta swap), fixed number of terms."""
    xi, eta = np.broadcast_arrays(np.asarray(xi, float), np.asarray(eta, float))
    n = np.full(xi.size, terms, dtype=np.int64)
    s = _series(np.abs(xi).ravel(), np.abs(eta).ravel(), n).reshape(xi.shape)
    return 1.0 - xi**2 - 4.0 * s


def test_symmetry():
    # Even in each argument and symmetric under the swap.  The public function
    # swaps internally, so the swap is checked against the literal series:
    # with |eta| <= 0.8 its terms decay like exp(-0.2 l_n) and 400 terms leave
    # a tail < 8 exp(-0.2*1258)/... << 1e-15; both sides carry <= 1e-10
    # truncation, hence 3e-10.
    xi = RNG.uniform(-1, 1, 500)
    eta = RNG.uniform(-0.8, 0.8, 500)
    f = duct_profile_shape(xi, eta)
    np.testing.assert_array_equal(f, duct_profile_shape(-xi, eta))
    np.testing.assert_array_equal(f, duct_profile_shape(xi, -eta))
    np.testing.assert_array_equal(f, duct_profile_shape(eta, xi))
    np.testing.assert_allclose(f, _unswapped(xi, eta, 400), rtol=0, atol=3e-10)
    # The literal series is itself symmetric once both orderings converge.
    a, b = RNG.uniform(-0.8, 0.8, (2, 200))
    np.testing.assert_allclose(_unswapped(a, b, 400), _unswapped(b, a, 400), atol=1e-13)


def test_zero_on_walls():
    s = np.linspace(-1.0, 1.0, 401)
    one = np.ones_like(s)
    for xi, eta in [(one, s), (-one, s), (s, one), (s, -one)]:
        assert np.max(np.abs(duct_profile_shape(xi, eta))) <= 1e-9
    # Just inside the wall f ~ |grad f| * d with |grad f| <= 2 (the 1-D
    # Poiseuille slope bounds it), so f <= 2 d: continuity, not a special case.
    d = 1e-7
    f = duct_profile_shape(1.0 - d, s)
    assert np.all(f >= -SHAPE_TOL) and np.all(f <= 2 * d + SHAPE_TOL)
    # The literal series on eta = 1 is the Fourier series of 1 - xi^2; with N
    # terms its error is at most the tail 2/(pi^3 N^2) (analytic._uniform_terms).
    N = 2000
    tail = 2.0 / (math.pi**3 * N**2)
    assert np.max(np.abs(_unswapped(s, one, N))) <= tail


def test_positive_and_max_at_centre():
    g = np.linspace(-0.999, 0.999, 101)
    f = duct_profile_shape(g[:, None], g[None, :])
    assert f.shape == (101, 101)
    assert np.all(f > 0)
    assert f.max() == pytest.approx(duct_profile_shape(0.0, 0.0), abs=1e-15)


def test_truncation_bound_holds():
    # The fixed-`terms` series differs from the converged one by at most the
    # tail bound; probe near a corner, where convergence is slowest.
    d = np.array([1e-3, 1e-2, 0.1])
    xi, eta = 1 - d, 1 - 2 * d  # |eta| < |xi|: delta = 2d
    ref = duct_profile_shape(xi, eta)
    for N in (10, 100, 1000):
        err = np.abs(duct_profile_shape(xi, eta, terms=N) - ref)
        assert np.all(err <= _tail_bound(N, 2 * d) + SHAPE_TOL)


def test_solves_poisson():
    # lap f = -2.  5-point Laplacian with h = 1e-3: truncation error
    # (h^2/12)|f_xxxx + f_yyyy| (fourth derivatives are O(10) in the interior,
    # -> ~1e-6), plus the series truncation of the five values (each <= 1e-10,
    # stencil weights summing to 8 in magnitude): 8e-10 / h^2 = 8e-4 worst
    # case.  Tolerance 1e-3 covers both.
    h = 1e-3
    x, y = RNG.uniform(-0.9, 0.9, (2, 50))
    lap = (
        duct_profile_shape(x + h, y)
        + duct_profile_shape(x - h, y)
        + duct_profile_shape(x, y + h)
        + duct_profile_shape(x, y - h)
        - 4 * duct_profile_shape(x, y)
    ) / h**2
    np.testing.assert_allclose(lap, -2.0, atol=1e-3)


def test_mean_shape_against_quadrature():
    # Midpoint rule on n x n cells of [-1, 1]^2 (done on the quadrant [0, 1]^2,
    # equal by symmetry; h = 1/n).  Its error is
    #   Q - <f> = -(h^2/24) <f_xx + f_yy> + O(h^4) = h^2/12 + O(h^4)
    # because lap f = -2 everywhere.  So |Q - <f>| is 8.3e-8 for h = 1e-3
    # (the O(h^2) ~ 1e-7 of the brief), and after removing h^2/12 what is left
    # is O(h^4) ~ 1e-12 plus the series truncation (<= 1e-10 per point, so
    # <= 1e-10 in the mean): tolerance 2e-10.
    n = 1000
    h = 1.0 / n
    c = (np.arange(n) + 0.5) * h
    q = duct_profile_shape(c[:, None], c[None, :]).mean()
    mean = duct_mean_shape()
    assert abs(q - mean) <= h**2 / 12 * 1.01
    assert abs(q - h**2 / 12 - mean) <= 2e-10


def test_mean_shape_value_and_convergence():
    # Tail bound 1/(pi^5 N^4) (docstring of duct_mean_shape).
    ref = duct_mean_shape()
    for N in (5, 20, 100):
        assert 0 <= duct_mean_shape(N) - ref <= 1 / (math.pi**5 * N**4) + 1e-16
    assert ref == pytest.approx(0.2811540299, abs=1e-10)


def test_centre_velocity_ratio():
    # u_max/u_mean = f(0,0)/<f>.  Literature (Shah & London) 2.096 for a
    # square duct: quoted to 4 digits -> +-5e-4.  The formula gives
    # 2.0962560, which ROUNDS to 2.0963 (+-5e-5); the 2.0962 sometimes quoted
    # is the truncated value (within 1e-4 of it).
    ratio = float(duct_normalised_velocity(0.0, 0.0))
    assert abs(ratio - 2.096) <= 5e-4
    assert abs(ratio - 2.0963) <= 5e-5
    assert 0 <= ratio - 2.0962 < 1e-4
    assert ratio == pytest.approx(2.0962560, abs=1e-7)


def test_poiseuille_number():
    # D_h = 4 A / P = 2a.  Darcy f = (-dp/dz) D_h / (rho <v>^2 / 2),
    # Re = rho <v> D_h / mu, so f Re = 2 (-dp/dz) D_h^2 / (mu <v>); with
    # -dp/dz = 2 mu <v> / (a^2 <f>) this is 16/<f>.  Literature (Shah & London
    # 1978) Fanning f Re = 14.227, Darcy 4x that = 56.908: quoted to 5 digits,
    # so +-5e-4 (Fanning) and +-2e-3 (Darcy).  Use dimensional numbers from
    # the paper's case (rho = 1000, mu = 1, D = 0.02 m, <v> = 1 m/s).
    rho, mu, a, v = 1000.0, 1.0, 0.01, 1.0
    G = duct_pressure_gradient(v, mu, a)
    Dh = 2 * a
    f_darcy = G * Dh / (0.5 * rho * v**2)
    Re = rho * v * Dh / mu
    assert abs(f_darcy * Re - 56.908) <= 2e-3
    assert abs(f_darcy * Re / 4 - 14.227) <= 5e-4
    assert abs(f_darcy * Re - 56.91) <= 5e-3  # the brief's 4-digit value
    # Dimensional profile: its mean (midpoint rule, h = 1/400: error
    # <v> h^2/12 / <f> = 1.9e-6 relative) reproduces <v>.
    n = 400
    c = ((np.arange(n) + 0.5) / n) * a
    vz = duct_velocity(c[:, None], c[None, :], a, mu, G)
    assert vz.mean() == pytest.approx(v, rel=(1 / n) ** 2 / 12 / duct_mean_shape() * 1.01)


def test_normalised_velocity_mean_is_one():
    # Same midpoint estimate as above, on f/<f>: error h^2/12/<f>.
    n = 400
    c = (np.arange(n) + 0.5) / n
    m = duct_normalised_velocity(c[:, None], c[None, :]).mean()
    assert abs(m - 1.0) <= (1 / n) ** 2 / 12 / duct_mean_shape() * 1.01


def test_scalar_and_broadcast_shapes():
    assert duct_profile_shape(0.5, 0.25).shape == ()
    assert duct_profile_shape(np.zeros((3, 1)), np.zeros((1, 4))).shape == (3, 4)
    # Round-off outside the wall is accepted, clear errors otherwise.
    assert duct_profile_shape(1 + 1e-15, 0.3) == 0.0
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        duct_profile_shape(1.01, 0.0)
    with pytest.raises(ValueError, match="non-finite"):
        duct_profile_shape(np.nan, 0.0)
    with pytest.raises(ValueError):
        duct_profile_shape(0.0, 0.0, terms=0)
    with pytest.raises(ValueError):
        duct_pressure_gradient(1.0, 0.0, 0.01)
