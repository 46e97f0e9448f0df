"""Liquid-fraction fields of simple shapes for the surface-tension tests (NumPy only).

Independent of the VOF stage's shape code, and accurate to ~1e-12 of a cell
(curvature from height functions differentiates F twice, so the reference
fields must be far more accurate than the curvature errors measured): the
exact area of a disk inside a rectangle, integrated over the third axis of a
sphere piecewise by Gauss-Legendre.
"""
from __future__ import annotations

import numpy as np


def _gauss(order: int):
    x, w = np.polynomial.legendre.leggauss(order)
    return 0.5 * (x + 1.0), 0.5 * w  # on [0, 1]


def _primitive(t, rho):
    """P(t) = integral of sqrt(rho^2 - X^2) over [-rho, t], t clipped into [-rho, rho]."""
    t = np.clip(t, -rho, rho)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(rho > 0, np.clip(t / np.where(rho > 0, rho, 1.0), -1.0, 1.0), 0.0)
    return 0.5 * (t * np.sqrt(np.clip(rho**2 - t**2, 0.0, None)) + rho**2 * np.arcsin(u)) + 0.25 * np.pi * rho**2


def _quadrant_area(x, y, rho):
    """Exact area of {X <= x, Y <= y} inside the disk of radius rho centred at 0."""
    x, y, rho = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float), np.asarray(rho, float))
    xc = np.clip(x, -rho, rho)
    xy = np.sqrt(np.clip(rho**2 - y**2, 0.0, None))          # where the line Y = y meets the circle
    inner_lo = -xy
    inner_hi = np.clip(xc, -xy, xy)
    inner = np.where(xc > -xy, y * (inner_hi - inner_lo) + _primitive(inner_hi, rho) - _primitive(inner_lo, rho), 0.0)
    # outer parts (|X| >= xy) count fully (2 s) when y >= 0, not at all when y < 0
    outer = 2.0 * _primitive(np.minimum(xc, -xy), rho) + 2.0 * np.clip(_primitive(xc, rho) - _primitive(xy, rho), 0.0, None)
    area = np.where(y >= 0, inner + outer, inner)
    area = np.where(y >= rho, 2.0 * _primitive(xc, rho), area)
    return np.where(y <= -rho, 0.0, area)


def disk_rectangle_area(x0, x1, y0, y1, rho):
    """Exact area of [x0, x1] x [y0, y1] inside the disk of radius rho centred at 0."""
    return (_quadrant_area(x1, y1, rho) - _quadrant_area(x0, y1, rho) - _quadrant_area(x1, y0, rho)
            + _quadrant_area(x0, y0, rho))


def ball_fraction(cells, spacing, centre, radius, order: int = 24, inside_liquid: bool = True,
                  cylinder_axis: int | None = None) -> np.ndarray:
    """Ghosted (nx+2, ny+2, nz+2) array of the liquid fraction of a sphere (or of a cylinder
    along ``cylinder_axis``) of ``radius`` at ``centre``: liquid inside when
    ``inside_liquid`` (a drop), else outside (a bubble).  Ghosts are zero.

    Cylinder: the exact area of the disk in each cell's cross-section.  Sphere: the exact
    area of the slice disk in the cell's x-y rectangle, integrated over z by Gauss-Legendre
    (``order`` points) on the pieces between the z where the slice radius meets a
    rectangle edge or corner (the integrand is smooth on each piece): ~1e-12 of a cell."""
    n = np.asarray(cells)
    dx = np.asarray(spacing, dtype=np.float64)
    c = np.asarray(centre, dtype=np.float64)
    lo = [np.arange(n[d]) * dx[d] - c[d] for d in range(3)]
    if cylinder_axis is not None:
        b, e = [d for d in range(3) if d != cylinder_axis]
        X0 = lo[b][:, None]
        Y0 = lo[e][None, :]
        area = disk_rectangle_area(X0, X0 + dx[b], Y0, Y0 + dx[e], radius) / (dx[b] * dx[e])
        shape = [1, 1, 1]
        shape[b], shape[e] = n[b], n[e]
        frac = np.broadcast_to(area.reshape(shape), tuple(n)).copy()
    else:
        t, w = _gauss(order)
        idx = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), axis=-1).reshape(-1, 3)
        low = idx * dx - c                                          # cell low corners, relative
        dist = np.linalg.norm(low + 0.5 * dx, axis=1)
        half_diag = 0.5 * np.linalg.norm(dx)
        frac = (dist < radius).astype(np.float64)
        cut = np.nonzero(np.abs(dist - radius) <= half_diag)[0]
        x0, y0, z0 = low[cut, 0], low[cut, 1], low[cut, 2]
        x1, y1, z1 = x0 + dx[0], y0 + dx[1], z0 + dx[2]
        # pieces in z between the levels where the slice radius meets an edge line or a corner
        d2 = [x0**2, x1**2, y0**2, y1**2] + [a**2 + b**2 for a in (x0, x1) for b in (y0, y1)]
        zb = [np.sqrt(np.clip(radius**2 - q, 0.0, None)) for q in d2]
        cuts = np.stack([z0, z1] + zb + [-q for q in zb] + [np.full_like(z0, radius), np.full_like(z0, -radius)])
        cuts = np.sort(np.clip(cuts, z0, z1), axis=0)                # (m, ncut)
        za, span = cuts[:-1], np.diff(cuts, axis=0)                  # (m-1, ncut)
        z = za[..., None] + span[..., None] * t                      # (m-1, ncut, order)
        rho = np.sqrt(np.clip(radius**2 - z**2, 0.0, None))
        area = disk_rectangle_area(x0[None, :, None], x1[None, :, None], y0[None, :, None], y1[None, :, None], rho)
        frac[cut] = (area * w * span[..., None]).sum(axis=(0, 2)) / np.prod(dx)
        frac = frac.reshape(tuple(n))
    frac = np.clip(frac, 0.0, 1.0)
    if not inside_liquid:
        frac = 1.0 - frac
    out = np.zeros(tuple(n + 2))
    out[1:-1, 1:-1, 1:-1] = frac
    return out


def plane_fraction(cells, spacing, normal, offset) -> np.ndarray:
    """Ghosted liquid fraction of the half-space ``normal . x <= offset`` (liquid below), exact.

    Every component of ``normal`` must be non-zero (the inclusion-exclusion form of the
    volume under a plane in a box, Scardovelli & Zaleski 2000, is used as it stands)."""
    n = np.asarray(cells)
    dx = np.asarray(spacing, dtype=np.float64)
    nv = np.asarray(normal, dtype=np.float64)
    if np.any(nv == 0.0):
        raise ValueError("every normal component must be non-zero")
    idx = np.meshgrid(*[np.arange(k) for k in n], indexing="ij")
    # reflect so that all components are positive: x_d -> -x_d on the negative axes
    alpha = np.full(tuple(n), float(offset))
    m = np.abs(nv)
    for d in range(3):
        lo = idx[d] * dx[d]
        if nv[d] > 0:
            alpha -= nv[d] * lo
        else:
            alpha -= nv[d] * (lo + dx[d])      # the cell's corner furthest along -x_d
    md = m * dx
    vol = np.zeros(tuple(n))
    for mask in range(8):
        bits = [(mask >> d) & 1 for d in range(3)]
        shift = sum(md[d] for d in range(3) if bits[d])
        sign = (-1) ** sum(bits)
        vol += sign * np.clip(alpha - shift, 0.0, None) ** 3
    frac = vol / (6.0 * np.prod(md))
    out = np.zeros(tuple(n + 2))
    out[1:-1, 1:-1, 1:-1] = np.clip(frac, 0.0, 1.0)
    return out
