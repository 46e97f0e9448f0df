"""Vector kernels of the preconditioned conjugate-gradient solver.

Vectors are ghosted 3-D arrays; only the entries of a box (the unknowns)
take part.  ``r``, ``z`` and ``A p`` are kept zero outside the box, so inner
products over whole arrays are inner products over the unknowns.  The
iteration's scalars live in a small float64 device array (no host round
trip), so a solve can sit inside a CUDA graph: ``scalars`` = [rz, threshold,
alpha, beta, pAp, rz_new, rr, rr0]; ``iteration`` [0] counts, ``active`` [0]
is the loop condition read by ``wp.capture_while``.

Inner products are this module's own (:func:`dot_kernels`): a grid-stride
partial sum per thread in float64, then one atomic add per thread.  They
allocate nothing, which a CUDA conditional (while) body requires.
"""
import functools

import warp as wp

from .common import at, put

RZ, THRESHOLD, ALPHA, BETA, PAP, RZ_NEW, RR, RR0 = range(8)


DOT_CHUNK = 32  # elements summed per thread before its one atomic add


@functools.cache
def dot_kernels(real):
    """(dot, total) over flattened arrays: out[slot] += sum a*b (or sum a); out zeroed before."""

    @wp.kernel(enable_backward=False, module="unique")
    def dot(a: wp.array(dtype=real), b: wp.array(dtype=real), n: int, threads: int,
            out: wp.array(dtype=wp.float64), slot: int):
        t = wp.tid()
        s = wp.float64(0.0)
        for j in range(DOT_CHUNK):
            idx = t + j * threads
            if idx < n:
                s += wp.float64(a[idx]) * wp.float64(b[idx])
        wp.atomic_add(out, slot, s)

    @wp.kernel(enable_backward=False, module="unique")
    def dot_and_norm(a: wp.array(dtype=real), b: wp.array(dtype=real), n: int, threads: int,
                     out: wp.array(dtype=wp.float64), slot_ab: int, slot_aa: int):
        """out[slot_ab] += (a, b) and out[slot_aa] += (a, a) in one pass."""
        t = wp.tid()
        s = wp.float64(0.0)
        q = wp.float64(0.0)
        for j in range(DOT_CHUNK):
            idx = t + j * threads
            if idx < n:
                x = wp.float64(a[idx])
                s += x * wp.float64(b[idx])
                q += x * x
        wp.atomic_add(out, slot_ab, s)
        wp.atomic_add(out, slot_aa, q)

    @wp.kernel(enable_backward=False, module="unique")
    def total(a: wp.array(dtype=real), n: int, threads: int, out: wp.array(dtype=wp.float64), slot: int):
        t = wp.tid()
        s = wp.float64(0.0)
        for j in range(DOT_CHUNK):
            idx = t + j * threads
            if idx < n:
                s += wp.float64(a[idx])
        wp.atomic_add(out, slot, s)

    return dot, dot_and_norm, total


@functools.cache
def cg_kernels(real):
    @wp.kernel(enable_backward=False, module="unique")
    def jacobi(r: wp.array3d(dtype=real), inv_diag: wp.array3d(dtype=real), offset: wp.vec3i,
               z: wp.array3d(dtype=real)):
        ti, tj, tk = wp.tid()
        I = wp.vec3i(ti, tj, tk) + offset
        put(z, I, at(r, I) * at(inv_diag, I))

    @wp.kernel(enable_backward=False, module="unique")
    def copy_box(src: wp.array3d(dtype=real), offset: wp.vec3i, dst: wp.array3d(dtype=real)):
        ti, tj, tk = wp.tid()
        I = wp.vec3i(ti, tj, tk) + offset
        put(dst, I, at(src, I))

    @wp.kernel(enable_backward=False, module="unique")
    def start(scalars: wp.array(dtype=wp.float64), rtol: wp.float64, max_iter: int,
              iteration: wp.array(dtype=wp.int32), active: wp.array(dtype=wp.int32)):
        """After rz = (r, z) and rr0 = (r, r) of the initial residual.

        Invariant: PAP, RZ_NEW and RR are zero when an iteration starts (set here and in
        next_direction_scalars), so the dot kernels accumulate without a memset."""
        scalars[RZ] = scalars[RZ_NEW]
        scalars[RR0] = scalars[RR]
        scalars[THRESHOLD] = rtol * rtol * scalars[RR]
        iteration[0] = 0
        go = 0
        if scalars[RR] > wp.float64(0.0) and max_iter > 0:
            go = 1
        active[0] = go
        # the accumulation slots start each iteration at zero
        scalars[PAP] = wp.float64(0.0)
        scalars[RZ_NEW] = wp.float64(0.0)
        if go == 1:  # (RR stays readable when nothing is to be done)
            scalars[RR] = wp.float64(0.0)

    @wp.kernel(enable_backward=False, module="unique")
    def update_xr(x: wp.array3d(dtype=real), r: wp.array3d(dtype=real), p: wp.array3d(dtype=real),
                  Ap: wp.array3d(dtype=real), scalars: wp.array(dtype=wp.float64), offset: wp.vec3i):
        ti, tj, tk = wp.tid()
        I = wp.vec3i(ti, tj, tk) + offset
        alpha = real(0.0)
        if scalars[PAP] != wp.float64(0.0):
            alpha = real(scalars[RZ] / scalars[PAP])
        put(x, I, at(x, I) + alpha * at(p, I))
        put(r, I, at(r, I) - alpha * at(Ap, I))

    @wp.kernel(enable_backward=False, module="unique")
    def next_direction_scalars(scalars: wp.array(dtype=wp.float64), max_iter: int,
                               iteration: wp.array(dtype=wp.int32), active: wp.array(dtype=wp.int32)):
        beta = wp.float64(0.0)
        if scalars[RZ] != wp.float64(0.0):
            beta = scalars[RZ_NEW] / scalars[RZ]
        scalars[BETA] = beta
        scalars[RZ] = scalars[RZ_NEW]
        it = iteration[0] + 1
        iteration[0] = it
        go = 0
        if it < max_iter and scalars[RR] > scalars[THRESHOLD]:
            go = 1
        if go == 1:  # keep RR of the last iteration readable after the loop
            scalars[RR] = wp.float64(0.0)
        scalars[PAP] = wp.float64(0.0)
        scalars[RZ_NEW] = wp.float64(0.0)
        active[0] = go

    @wp.kernel(enable_backward=False, module="unique")
    def update_p(p: wp.array3d(dtype=real), z: wp.array3d(dtype=real), scalars: wp.array(dtype=wp.float64),
                 offset: wp.vec3i):
        ti, tj, tk = wp.tid()
        I = wp.vec3i(ti, tj, tk) + offset
        put(p, I, at(z, I) + real(scalars[BETA]) * at(p, I))

    @wp.kernel(enable_backward=False, module="unique")
    def box_mean_remove(r: wp.array3d(dtype=real), total: wp.array(dtype=wp.float64), count: wp.float64,
                        offset: wp.vec3i):
        """r -= mean(r) over the box: makes a pure-Neumann problem consistent."""
        ti, tj, tk = wp.tid()
        I = wp.vec3i(ti, tj, tk) + offset
        put(r, I, at(r, I) - real(total[0] / count))

    @wp.kernel(enable_backward=False, module="unique")
    def add_box(src: wp.array3d(dtype=real), offset: wp.vec3i, dst: wp.array3d(dtype=real)):
        """dst += src on the box."""
        ti, tj, tk = wp.tid()
        I = wp.vec3i(ti, tj, tk) + offset
        put(dst, I, at(dst, I) + at(src, I))

    return jacobi, copy_box, start, update_xr, next_direction_scalars, update_p, box_mean_remove, add_box
