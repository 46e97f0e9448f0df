"""Analytic reference solutions for verification.

Fully developed laminar flow through a square duct of half-width ``a`` [m]
(Deen et al., "Model verification", eq. 17).  With ``G = -dp/dz`` [Pa/m] the
axial velocity on the cross-section ``x, y in [-a, a]`` is::

    v_z(x, y) = a^2 G / (2 mu) * f(x/a, y/a)

    f(xi, eta) = 1 - xi^2
                 - 4 sum_{n>=0} (-1)^n cos(l_n xi) cosh(l_n eta) / (l_n^3 cosh l_n),
    l_n = (n + 1/2) pi.

The paper writes ``a^2 dp / (2 mu L)`` with ``dp = p_in - p_out`` over the
duct length ``L``; that is the same ``G``.  ``f`` is the dimensionless
"bracket": the solution of ``lap f = -2`` on ``[-1, 1]^2`` with ``f = 0`` on
the walls.  Everything here is plain NumPy (host-side reference values).
"""
from __future__ import annotations

import logging
import math

import numpy as np

logger = logging.getLogger(__name__)

#: Default bound on the series truncation error of :func:`duct_profile_shape`.
SHAPE_TOL = 1e-10

# Coordinates this far outside [-1, 1] (round-off from x/a) are clipped;
# anything further out is an error.
_EDGE_SLOP = 1e-12

# Points per block in the series summation (bounds temporary memory).
_BLOCK = 1 << 18


def _uniform_terms(tol: float) -> int:
    """Number of terms after which the tail is below ``tol`` at ANY point.

    Using only ``|cos| <= 1`` and ``cosh(l eta)/cosh(l) <= 1``::

        sum_{n>=N} 4 / l_n^3 = (4/pi^3) sum_{n>=N} (n+1/2)^-3
                            <= (4/pi^3) int_N^inf x^-3 dx = 2 / (pi^3 N^2)

    (the midpoint value of a convex function is below its cell integral).
    For ``tol = 1e-10`` this gives N = 25 398.  Only points very close to a
    corner need that many; see :func:`_terms_needed`.
    """
    return int(math.ceil(math.sqrt(2.0 / (math.pi**3 * tol))))


def _tail_bound(n_terms: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Rigorous bound on the series remainder after ``n_terms`` terms.

    ``delta = 1 - |eta|`` (in the swapped coordinates of
    :func:`duct_profile_shape`, ``|eta| <= |xi|``).  With
    ``cosh(l eta)/cosh(l) = exp(-l delta) (1 + e^{-2 l |eta|}) / (1 + e^{-2 l})
    <= 2 exp(-l delta)`` and ``l_{N+m} = l_N + m pi``::

        sum_{n>=N} 8 exp(-l_n delta) / l_n^3
            <= 8 exp(-l_N delta) / (l_N^3 (1 - exp(-pi delta)))

    combined with the uniform bound ``2 / (pi^3 N^2)``; the smaller one holds.
    Arrays broadcast; returns float64.
    """
    n_terms = np.asarray(n_terms, dtype=np.float64)
    delta = np.asarray(delta, dtype=np.float64)
    lN = (n_terms + 0.5) * np.pi
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        geo = 8.0 * np.exp(-lN * delta) / (lN**3 * -np.expm1(-np.pi * delta))
        uni = 2.0 / (np.pi**3 * n_terms**2)
    geo = np.where(delta > 0.0, geo, np.inf)
    return np.fmin(geo, uni)


def _terms_needed(delta: np.ndarray, tol: float) -> np.ndarray:
    """Smallest N (per point) with ``_tail_bound(N, delta) < tol``.

    ``delta``: shape (m,) in [0, 1].  Vectorised bisection on the monotone
    bound, capped by :func:`_uniform_terms`.  Returns int64, shape (m,).
    """
    n_max = _uniform_terms(tol)
    lo = np.zeros(delta.shape, dtype=np.int64)  # bound(lo) may be >= tol
    hi = np.full(delta.shape, n_max, dtype=np.int64)  # bound(hi) < tol
    while np.any(hi - lo > 1):
        mid = (lo + hi) // 2
        ok = _tail_bound(np.maximum(mid, 1), delta) < tol
        hi = np.where(ok, mid, hi)
        lo = np.where(ok, lo, mid)
    return np.maximum(hi, 1)


def _series(xi: np.ndarray, eta: np.ndarray, n_terms: np.ndarray) -> np.ndarray:
    """``sum_{n < n_terms} (-1)^n cos(l xi) cosh(l eta)/(l^3 cosh l)``, 1-D.

    ``xi, eta``: shape (m,), with ``|eta| <= 1``; ``n_terms``: int, shape (m,),
    per point.  ``cosh(l eta)/cosh(l)`` is evaluated as
    ``exp(l(|eta|-1)) (1 + exp(-2 l |eta|)) / (1 + exp(-2 l))``, which never
    overflows.  Points are sorted by ``n_terms`` so that term ``n`` is summed
    over a contiguous tail of the sorted arrays.
    """
    order = np.argsort(n_terms, kind="stable")
    xs, es, ns = xi[order], np.abs(eta[order]), n_terms[order]
    acc = np.zeros(xs.shape, dtype=np.float64)
    n_top = int(ns[-1]) if ns.size else 0
    for n in range(n_top):
        start = int(np.searchsorted(ns, n, side="right"))  # points with ns > n
        if start >= ns.size:
            break
        lam = (n + 0.5) * np.pi
        x, e = xs[start:], es[start:]
        ratio = np.exp(lam * (e - 1.0)) * (1.0 + np.exp(-2.0 * lam * e))
        ratio /= 1.0 + math.exp(-2.0 * lam)
        sign = -1.0 if n % 2 else 1.0
        acc[start:] += (sign / lam**3) * np.cos(lam * x) * ratio
    out = np.empty_like(acc)
    out[order] = acc
    return out


def duct_profile_shape(
    xi: np.ndarray | float,
    eta: np.ndarray | float,
    terms: int | None = None,
    *,
    tol: float = SHAPE_TOL,
) -> np.ndarray:
    """Dimensionless square-duct profile ``f(xi, eta)`` (the bracket of eq. 17).

    Parameters
    ----------
    xi, eta:
        Dimensionless coordinates ``x/a``, ``y/a`` [-], in ``[-1, 1]``; any
        shapes that broadcast together.
    terms:
        ``None`` (default): per point, as many series terms as the rigorous
        tail bound (:func:`_tail_bound`) needs for a truncation error below
        ``tol``.  An int: exactly that many terms everywhere (for studies of
        the truncation itself; no accuracy guarantee).
    tol:
        Truncation-error bound used when ``terms is None`` [-].

    Returns
    -------
    ndarray, float64, the broadcast shape of ``xi`` and ``eta``: ``f`` in
    ``[0, ~0.589]``; ``v_z = a^2 (-dp/dz) / (2 mu) * f``.

    Notes
    -----
    ``f`` is even in each argument and symmetric under ``xi <-> eta`` (it is
    the unique solution of ``lap f = -2``, ``f = 0`` on the walls of a
    square).  The series is summed with ``|eta| <= |xi|`` (the swap), so its
    terms decay like ``exp(-l_n (1 - |eta|))``: fast everywhere except near
    the four corners, where the decay is only ``1/l_n^3``.  Without the swap
    the whole wall ``|eta| = 1`` would converge algebraically: there the
    series is the Fourier series of ``1 - xi^2``, whose terms fall like
    ``4/l_n^3`` and whose tail after ``N`` terms is ``~2/(pi^3 N^2)``, so 200
    terms would leave errors ~1e-6.  With the per-point term count, points a
    distance ``d`` from a corner need ``N ~ 25/(pi d)`` terms, and never more
    than 25 398 for ``tol = 1e-10``; points exactly on a wall
    (``max(|xi|, |eta|) == 1``) are 0 exactly.

    Raises
    ------
    ValueError: a coordinate outside ``[-1, 1]`` (beyond round-off), a
    non-finite coordinate, ``terms < 1`` or ``tol <= 0``.
    """
    xi_b, eta_b = np.broadcast_arrays(
        np.asarray(xi, dtype=np.float64), np.asarray(eta, dtype=np.float64)
    )
    shape = xi_b.shape
    ax, ay = np.abs(xi_b).ravel(), np.abs(eta_b).ravel()
    if not (np.all(np.isfinite(ax)) and np.all(np.isfinite(ay))):
        raise ValueError("duct_profile_shape: non-finite coordinate")
    if ax.size and max(ax.max(), ay.max()) > 1.0 + _EDGE_SLOP:
        raise ValueError(
            "duct_profile_shape: coordinates must lie in [-1, 1] "
            f"(got max |xi| = {ax.max():.17g}, max |eta| = {ay.max():.17g})"
        )
    if terms is not None and int(terms) < 1:
        raise ValueError(f"duct_profile_shape: terms must be >= 1, got {terms}")
    if not tol > 0.0:
        raise ValueError(f"duct_profile_shape: tol must be > 0, got {tol}")

    big = np.minimum(np.maximum(ax, ay), 1.0)  # plays xi
    small = np.minimum(np.minimum(ax, ay), 1.0)  # plays eta, |eta| <= |xi|
    out = np.zeros(big.shape, dtype=np.float64)
    inside = big < 1.0  # walls: f = 0 exactly
    idx = np.flatnonzero(inside)
    for start in range(0, idx.size, _BLOCK):
        sel = idx[start : start + _BLOCK]
        X, Y = big[sel], small[sel]
        if terms is None:
            n_terms = _terms_needed(1.0 - Y, tol)
        else:
            n_terms = np.full(sel.shape, int(terms), dtype=np.int64)
        # 1 - X^2 written as (1 - X)(1 + X): no cancellation near the wall.
        out[sel] = (1.0 - X) * (1.0 + X) - 4.0 * _series(X, Y, n_terms)
    return out.reshape(shape)


def duct_mean_shape(terms: int = 1000) -> float:
    """Cross-section mean ``<f>`` of the square-duct profile [-].

    Derivation: average eq. 17's bracket over ``[-1, 1]^2``.  The mean of
    ``1 - xi^2`` is ``1 - 1/3 = 2/3``.  The series factorises per term:
    ``mean cos(l xi) = sin(l)/l = (-1)^n / l`` and
    ``mean cosh(l eta) = sinh(l)/l``, so each term becomes
    ``(-1)^n (-1)^n sinh(l) / (l^2 l^3 cosh l) = tanh(l_n)/l_n^5``::

        <f> = 2/3 - 4 sum_{n>=0} tanh(l_n) / l_n^5   = 0.281154029910...

    Truncation: ``sum_{n>=N} 4/l_n^5 <= (4/pi^5) int_N^inf x^-5 dx
    = 1/(pi^5 N^4)``, i.e. 3.3e-15 for the default ``N = 1000`` (at round-off).

    Related: Darcy ``f Re = 16/<f> = 56.908`` and ``u_max/<u> = f(0,0)/<f>
    = 2.0963`` (see tests).
    """
    if int(terms) < 1:
        raise ValueError(f"duct_mean_shape: terms must be >= 1, got {terms}")
    lam = (np.arange(int(terms), dtype=np.float64) + 0.5) * np.pi
    # Sum smallest terms first (reverse) for a last-bit-accurate total.
    return float(2.0 / 3.0 - 4.0 * np.sum((np.tanh(lam) / lam**5)[::-1]))


def duct_normalised_velocity(
    xi: np.ndarray | float, eta: np.ndarray | float
) -> np.ndarray:
    """``v_z / <v_z>`` on the cross-section [-]: shape over its own mean.

    This is what the paper's Fig. 2 plots.  ``xi, eta`` = ``x/a, y/a`` in
    ``[-1, 1]`` (broadcasting); returns float64 of the broadcast shape, with
    ``2.0963`` at the centre and 0 on the walls.
    """
    return duct_profile_shape(xi, eta) / duct_mean_shape()


def duct_pressure_gradient(mean_velocity: float, mu: float, a: float) -> float:
    """``-dp/dz`` [Pa/m] that drives mean velocity ``mean_velocity`` [m/s].

    From ``<v_z> = a^2 (-dp/dz) / (2 mu) * <f>``::

        -dp/dz = 2 mu <v_z> / (a^2 <f>)

    ``mu`` [Pa s], ``a`` = half-width [m].  The paper's case (``<v> = 1 m/s``,
    ``mu = 1 Pa s``, ``a = 0.01 m``) gives 7.113e4 Pa/m.
    """
    if not (mu > 0.0 and a > 0.0):
        raise ValueError(f"duct_pressure_gradient: need mu > 0 and a > 0, got {mu}, {a}")
    return 2.0 * mu * mean_velocity / (a * a * duct_mean_shape())


def duct_velocity(
    x: np.ndarray | float,
    y: np.ndarray | float,
    a: float,
    mu: float,
    pressure_gradient: float,
) -> np.ndarray:
    """Dimensional axial velocity ``v_z(x, y)`` [m/s] of eq. 17.

    ``x, y`` [m] measured from the duct axis, in ``[-a, a]`` (broadcasting);
    ``a`` half-width [m]; ``mu`` [Pa s]; ``pressure_gradient`` = ``-dp/dz``
    [Pa/m] (positive for flow towards +z).  Returns float64, broadcast shape.
    """
    if not (mu > 0.0 and a > 0.0):
        raise ValueError(f"duct_velocity: need mu > 0 and a > 0, got {mu}, {a}")
    scale = a * a * pressure_gradient / (2.0 * mu)
    return scale * duct_profile_shape(np.asarray(x) / a, np.asarray(y) / a)
