"""PLIC geometry on the device against exact references (kernels/vof.py).

References are independent of the kernels' case formulas: volumes of a plane cutting a box
are the inclusion-exclusion sum over the box's corners, sum (-1)^(#high) max(0, alpha - m.c)^d
/ (d! prod m_i) over the d non-zero components, evaluated in exact rational arithmetic
(fractions.Fraction of the float64 inputs); polygon centroids are computed from the
polygon's vertices sorted by angle (Newell's area vector), not from face segments.

Tolerances.  The kernels work in float64.  The forward function rounds ~20 times (the
reflection and L1 normalisation of m and alpha, then <= 12 operations of the closed form),
each a relative error <= eps of a quantity whose effect on the volume has sensitivity
<= 3 (dV/d alpha <= 1/m3 <= 3 in normalised units, likewise for m), so
|V - V_exact| <= 60 eps; we allow 64 eps = 1.4e-14.  The inverse ends with a Newton step on
the forward function, so V(alpha(V)) carries the forward function's error once more plus the
quadratic Newton residual (< eps for the analytic root's ~1e-13 start): 128 eps.  A wrong
case formula or a wrong root of the cubic errs by >= 1e-6 (checked while writing the test
by perturbing the coefficients), far outside these bounds.
"""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import warp as wp

from warpvofdp.kernels.vof import (face_flux, plane_alpha, plane_volume, polygon_centroid, reconstruct_kernel, vec3d,
                                   vec4d)
from warpvofdp.scene.shapes import plane_volume_np

DEVICE = "cpu"
EPS = float(np.finfo(np.float64).eps)


@wp.kernel(enable_backward=False)
def _volume(m: wp.array(dtype=vec3d), a: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.float64)):
    i = wp.tid()
    out[i] = plane_volume(m[i], a[i])


@wp.kernel(enable_backward=False)
def _alpha(m: wp.array(dtype=vec3d), v: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.float64)):
    i = wp.tid()
    out[i] = plane_alpha(m[i], v[i])


@wp.kernel(enable_backward=False)
def _flux(p: wp.array(dtype=vec4d), a: wp.array(dtype=wp.float64), axis: wp.array(dtype=wp.int32),
          out: wp.array(dtype=wp.float64)):
    i = wp.tid()
    out[i] = face_flux(p[i], a[i], axis[i])


@wp.kernel(enable_backward=False)
def _centroid(m: wp.array(dtype=vec3d), a: wp.array(dtype=wp.float64), h: vec3d, out: wp.array(dtype=vec4d)):
    i = wp.tid()
    out[i] = polygon_centroid(m[i], a[i], h)


def run(kernel, n, *arrays, dtype=wp.float64):
    out = wp.zeros(n, dtype=dtype, device=DEVICE)
    wp.launch(kernel, dim=n, inputs=[*arrays, out], device=DEVICE)
    return out.numpy()


def warr(x, dtype):
    return wp.array(x, dtype=dtype, device=DEVICE)


def exact_box_volume(m, alpha, lo=(0, 0, 0), hi=(1, 1, 1)) -> Fraction:
    """Volume of {m . x <= alpha} inside the box [lo, hi], exactly (rational inputs)."""
    m = [Fraction(float(x)) for x in m]
    lo = [Fraction(float(x)) for x in lo]
    hi = [Fraction(float(x)) for x in hi]
    a = Fraction(float(alpha))
    width = Fraction(1)
    active = []
    for i in range(3):
        if m[i] == 0:
            width *= hi[i] - lo[i]
            continue
        if m[i] < 0:  # reflect x_i -> -x_i
            m[i], lo[i], hi[i] = -m[i], -hi[i], -lo[i]
        active.append(i)
    d = len(active)
    if d == 0:
        return width if a >= 0 else Fraction(0)
    total = Fraction(0)
    for corner in range(2 ** d):
        s = a
        sign = 1
        for bit, i in enumerate(active):
            if (corner >> bit) & 1:
                s -= m[i] * hi[i]
                sign = -sign
            else:
                s -= m[i] * lo[i]
        if s > 0:
            total += sign * s ** d
    denom = Fraction(math.factorial(d))
    for i in active:
        denom *= m[i]
    return width * total / denom


def random_normals(rng, count):
    """Normals of every kind: general, one tiny component, near-equal pairs, 2-D, axis-aligned."""
    m = rng.normal(size=(count, 3)) * 10 ** rng.uniform(-2, 2, size=(count, 1))
    m[1::6, 0] *= 10 ** rng.uniform(-12, -4, size=len(m[1::6]))
    m[2::6, 1] = m[2::6, 0] * (1 + 1e-13 * rng.normal(size=len(m[2::6])))
    m[3::6, 2] = 0.0
    m[4::6, 1:] = 0.0
    m[5::6, 0] = m[5::6, 1] = m[5::6, 2] = np.abs(m[5::6, 0]) + 1.0  # the (1, 1, 1) diagonal
    return m


def test_volume_function_is_exact():
    rng = np.random.default_rng(1)
    m = random_normals(rng, 3000)
    s = np.abs(m).sum(axis=1)
    alpha = np.minimum(m, 0).sum(axis=1) + s * rng.uniform(-0.05, 1.05, size=len(m))
    got = run(_volume, len(m), warr(m, vec3d), warr(alpha, wp.float64))
    exact = np.array([float(exact_box_volume(mi, ai)) for mi, ai in zip(m, alpha)])
    assert np.abs(got - exact).max() <= 64 * EPS
    # the NumPy twin used at set-up (half-spaces) is the same function
    assert np.abs(plane_volume_np(m, alpha) - exact).max() <= 64 * EPS


def test_inverse_agrees_with_the_volume_function_to_round_off():
    rng = np.random.default_rng(2)
    m = random_normals(rng, 3000)
    v = rng.uniform(0, 1, size=len(m))
    v[:6] = (0.0, 1.0, 0.5, 1e-15, 1 - 1e-15, 0.25)
    alpha = run(_alpha, len(m), warr(m, vec3d), warr(v, wp.float64))
    back = run(_volume, len(m), warr(m, vec3d), warr(alpha, wp.float64))
    assert np.abs(back - v).max() <= 128 * EPS
    exact = np.array([float(exact_box_volume(mi, ai)) for mi, ai in zip(m[:600], alpha[:600])])
    assert np.abs(exact - v[:600]).max() <= 128 * EPS


def test_swept_volumes_are_the_exact_slab_volumes():
    """face_flux(plane, a, axis) = a-signed liquid volume of the slab of width |a| next to the
    upwind cell's high face (a > 0) or low face (a < 0), against the exact box volume."""
    rng = np.random.default_rng(3)
    count = 1500
    m = random_normals(rng, count)
    m /= np.abs(m).sum(axis=1, keepdims=True)
    F = rng.uniform(0.0, 1.0, count)
    alpha = run(_alpha, count, warr(m, vec3d), warr(F, wp.float64))
    a = rng.uniform(-0.5, 0.5, count)
    a[:4] = (0.5, -0.5, 1e-9, -1e-9)
    axis = rng.integers(0, 3, count).astype(np.int32)
    planes = np.concatenate([m, alpha[:, None]], axis=1)
    got = run(_flux, count, warr(planes, vec4d), warr(a, wp.float64), warr(axis, wp.int32))
    exact = np.empty(count)
    for i in range(count):
        lo, hi = [0.0, 0.0, 0.0], [1.0, 1.0, 1.0]
        if a[i] > 0:
            lo[axis[i]] = 1.0 - a[i]
        else:
            hi[axis[i]] = -a[i]
        exact[i] = math.copysign(float(exact_box_volume(m[i], alpha[i], lo, hi)), a[i])
    # the slab is a box of width |a| <= 1/2: the same 64 eps bound per unit of slab volume,
    # plus the rounding of the shifted alpha (sensitivity <= 3 in the slab's normalised units)
    assert np.abs(got - exact).max() <= 128 * EPS
    # a cell without a plane (m = 0, alpha = F) moves F uniformly
    uniform = run(_flux, 2, warr(np.array([[0, 0, 0, 0.3], [0, 0, 0, 1.0]]), vec4d),
                  warr(np.array([0.2, -0.4]), wp.float64), warr(np.array([0, 2], np.int32), wp.int32))
    np.testing.assert_allclose(uniform, [0.06, -0.4], rtol=0, atol=1e-16)


def newell_centroid(m, alpha, h):
    """Area and centroid of the polygon {m . xi = alpha} in the box [0, h], from its vertices
    (edge intersections, deduplicated) sorted by angle about their mean."""
    pts = []
    for d in range(3):
        for corner in range(4):
            a = np.zeros(3)
            e, g = (d + 1) % 3, (d + 2) % 3
            a[e], a[g] = corner % 2, corner // 2
            b = a.copy()
            b[d] = 1.0
            sa, sb = m @ a - alpha, m @ b - alpha
            if (sa < 0) != (sb < 0):
                pts.append((a + sa / (sa - sb) * (b - a)) * h)
    pts = np.unique(np.round(np.array(pts), 14), axis=0)
    c0 = pts.mean(axis=0)
    nrm = (m / h) / np.linalg.norm(m / h)
    u = np.cross(nrm, [1.0, 0, 0] if abs(nrm[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(nrm, u)
    ang = np.arctan2((pts - c0) @ v, (pts - c0) @ u)
    pts = pts[np.argsort(ang)]
    area, moment = 0.0, np.zeros(3)
    for k in range(len(pts)):
        p, q = pts[k], pts[(k + 1) % len(pts)]
        tri = 0.5 * np.linalg.norm(np.cross(p - c0, q - c0))
        area += tri
        moment += tri * (c0 + p + q) / 3
    return area, moment / area


def test_polygon_centroid_and_area():
    rng = np.random.default_rng(4)
    count = 200
    m = rng.normal(size=(count, 3))
    m /= np.abs(m).sum(axis=1, keepdims=True)
    F = rng.uniform(0.02, 0.98, count)
    alpha = run(_alpha, count, warr(m, vec3d), warr(F, wp.float64))
    h = np.array([0.5, 1.0, 2.0])
    got = run(_centroid, count, warr(m, vec3d), warr(alpha, wp.float64), vec3d(*h), dtype=vec4d)
    for i in range(count):
        area, c = newell_centroid(m[i], alpha[i], h)
        assert got[i, 3] == pytest.approx(area, rel=1e-12)
        np.testing.assert_allclose(got[i, :3], c, rtol=0, atol=1e-12)
    # a level plane: the centroid is the middle of the cut, the area the cell's cross-section
    level = run(_centroid, 1, warr(np.array([[0.0, 0.0, 1.0]]), vec3d), warr(np.array([0.3]), wp.float64),
                vec3d(*h), dtype=vec4d)[0]
    np.testing.assert_allclose(level, [0.25, 0.5, 0.6, 0.5], atol=1e-15)


# ---- normals -----------------------------------------------------------------------------
def block_fractions(normal, point, shape=(3, 3, 3)):
    """Exact liquid fractions of the cells of a block (unit cells, block centre cell at
    index 1 with its centre at (1.5, 1.5, 1.5)) for the liquid {normal . (x - point) <= 0}."""
    idx = np.indices(shape).reshape(3, -1).T.astype(float)
    nrm = np.asarray(normal, float)
    alpha = nrm @ np.asarray(point, float) - idx @ nrm
    return plane_volume_np(np.broadcast_to(nrm, idx.shape), alpha).reshape(shape)


def reconstructed_normal(F_interior, normal="youngs", thin=()):
    """The stored (L1-normalised) m of the centre cell of a 3x3x3 interior block."""
    n = F_interior.shape
    F = np.ones(tuple(s + 2 for s in n))
    F[1:-1, 1:-1, 1:-1] = F_interior
    Fw = wp.array(F, dtype=wp.float64, device=DEVICE)
    planes = wp.zeros(F.shape, dtype=vec4d, device=DEVICE)
    ind = wp.zeros(F.shape, dtype=wp.uint8, device=DEVICE)
    fbc = wp.array([-1.0] * 6, dtype=wp.float64, device=DEVICE)
    wp.launch(reconstruct_kernel(wp.float64, normal, thin), dim=n,
              inputs=[Fw, wp.vec3i(*n), fbc, 0, planes, ind], device=DEVICE)
    centre = tuple(s // 2 + 1 for s in n)
    return planes.numpy()[centre][:3]


@pytest.mark.parametrize("normal", ["youngs", "myc"])
@pytest.mark.parametrize("direction", [(0, 0, 1), (0, -1, 0), (1, 1, 0), (1, 1, 1), (-1, 1, -1)])
def test_normals_of_symmetric_planes_are_exact(normal, direction):
    """Axis-aligned planes, and planes through the centre along a symmetry diagonal: the block
    is symmetric under the permutations/reflections that fix the direction, so both schemes
    return it exactly (m = -grad F points out of the liquid, along ``direction``)."""
    d = np.asarray(direction, float)
    point = np.array([1.5, 1.5, 1.5]) + (0.2 * d if np.count_nonzero(d) == 1 else 0.0)
    m = reconstructed_normal(block_fractions(d, point), normal)
    np.testing.assert_allclose(m, d / np.abs(d).sum(), rtol=0, atol=1e-14)


def test_myc_is_exact_for_planes_of_small_slope():
    """Centred column heights are exact for a plane crossing every column of the block, so MYC
    recovers z = z0 + a x + b y exactly for |a| + |b| < 1/2 (where it keeps the centred
    candidate), while Youngs' normal is only approximately right there."""
    rng = np.random.default_rng(5)
    worst_youngs = 0.0
    for _ in range(40):
        a, b = rng.uniform(-0.25, 0.25, 2)
        nrm = np.array([-a, -b, 1.0])
        F = block_fractions(nrm, (1.5, 1.5, 1.5 + rng.uniform(-0.2, 0.2)))
        exact = nrm / np.abs(nrm).sum()
        np.testing.assert_allclose(reconstructed_normal(F, "myc"), exact, rtol=0, atol=1e-13)
        worst_youngs = max(worst_youngs, np.abs(reconstructed_normal(F, "youngs") - exact).max())
    assert worst_youngs > 1e-4  # the test can tell the two schemes apart


@pytest.mark.parametrize("normal", ["youngs", "myc"])
def test_a_thin_axis_gives_no_normal_component(normal):
    """Planar mode: a one-cell-thick axis (zero-gradient ghosts) has no normal component, and
    the in-plane normal of a 2-D line is the same as in a thick slab."""
    nrm = np.array([0.3, 0.0, 1.0])
    F2d = block_fractions(nrm, (1.5, 0.5, 1.5), shape=(3, 1, 3))
    m = reconstructed_normal(F2d, normal, thin=(1,))
    assert m[1] == 0.0
    slab = np.repeat(F2d, 3, axis=1)
    np.testing.assert_allclose(m, reconstructed_normal(slab, normal), rtol=0, atol=1e-14)
