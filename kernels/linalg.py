"""Vector kernels of the preconditioned conjugate-gradient solver.

Vectors are ghosted 3-D arrays; only the entries of a box (the unknowns)
take part.  ``r``, ``z`` and ``A p`` are kept zero outside the box, so inner
products over whole arrays are inner products over the unknowns.  The
iteration's scalars live in a small device array (no host round trip), so a
solve can sit inside a CUDA graph: ``scalars`` = [rz, threshold, alpha, beta,
pAp, rz_new, rr, rr0]; ``iteration`` [0] counts, ``active`` [0] is the loop
condition read by ``wp.capture_while``.
"""
import functools

import warp as wp

RZ, THRESHOLD, ALPHA, BETA, PAP, RZ_NEW, RR, RR0 = range(8)


@functools.cache
def cg_kernels(real):
    @wp.kernel(enable_backward=False, module="unique")
    def jacobi(r: wp.array3d(dtype=real), inv_diag: wp.array3d(dtype=real), offset: wp.vec3i,
               z: wp.array3d(dtype=real)):
        ti, tj, tk = wp.tid()
        i = ti + offset[0]
        j = tj + offset[1]
        k = tk + offset[2]
        z[i, j, k] = r[i, j, k] * inv_diag[i, j, k]

    @wp.kernel(enable_backward=False, module="unique")
    def copy_box(src: wp.array3d(dtype=real), offset: wp.vec3i, dst: wp.array3d(dtype=real)):
        ti, tj, tk = wp.tid()
        i = ti + offset[0]
        j = tj + offset[1]
        k = tk + offset[2]
        dst[i, j, k] = src[i, j, k]

    @wp.kernel(enable_backward=False, module="unique")
    def start(scalars: wp.array(dtype=real), rtol: real, max_iter: int,
              iteration: wp.array(dtype=wp.int32), active: wp.array(dtype=wp.int32)):
        """After rz = (r, z) and rr0 = (r, r) of the initial residual."""
        scalars[RZ] = scalars[RZ_NEW]
        scalars[RR0] = scalars[RR]
        scalars[THRESHOLD] = rtol * rtol * scalars[RR]
        iteration[0] = 0
        go = 0
        if scalars[RR] > real(0.0) and max_iter > 0:
            go = 1
        active[0] = go

    @wp.kernel(enable_backward=False, module="unique")
    def update_xr(x: wp.array3d(dtype=real), r: wp.array3d(dtype=real), p: wp.array3d(dtype=real),
                  Ap: wp.array3d(dtype=real), scalars: wp.array(dtype=real), offset: wp.vec3i):
        ti, tj, tk = wp.tid()
        i = ti + offset[0]
        j = tj + offset[1]
        k = tk + offset[2]
        alpha = real(0.0)
        if scalars[PAP] != real(0.0):
            alpha = scalars[RZ] / scalars[PAP]
        x[i, j, k] = x[i, j, k] + alpha * p[i, j, k]
        r[i, j, k] = r[i, j, k] - alpha * Ap[i, j, k]

    @wp.kernel(enable_backward=False, module="unique")
    def next_direction_scalars(scalars: wp.array(dtype=real), max_iter: int,
                               iteration: wp.array(dtype=wp.int32), active: wp.array(dtype=wp.int32)):
        beta = real(0.0)
        if scalars[RZ] != real(0.0):
            beta = scalars[RZ_NEW] / scalars[RZ]
        scalars[BETA] = beta
        scalars[RZ] = scalars[RZ_NEW]
        it = iteration[0] + 1
        iteration[0] = it
        go = 0
        if it < max_iter and scalars[RR] > scalars[THRESHOLD]:
            go = 1
        active[0] = go

    @wp.kernel(enable_backward=False, module="unique")
    def update_p(p: wp.array3d(dtype=real), z: wp.array3d(dtype=real), scalars: wp.array(dtype=real),
                 offset: wp.vec3i):
        ti, tj, tk = wp.tid()
        i = ti + offset[0]
        j = tj + offset[1]
        k = tk + offset[2]
        p[i, j, k] = z[i, j, k] + scalars[BETA] * p[i, j, k]

    @wp.kernel(enable_backward=False, module="unique")
    def box_mean_remove(r: wp.array3d(dtype=real), total: wp.array(dtype=real), count: real, offset: wp.vec3i):
        """r -= mean(r) over the box: makes a pure-Neumann problem consistent."""
        ti, tj, tk = wp.tid()
        i = ti + offset[0]
        j = tj + offset[1]
        k = tk + offset[2]
        r[i, j, k] = r[i, j, k] - total[0] / count

    return jacobi, copy_box, start, update_xr, next_direction_scalars, update_p, box_mean_remove
