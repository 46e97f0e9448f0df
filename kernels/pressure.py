"""Pressure Poisson equation of the projection step.

The increment phi solves ``-div( (1/rho_f) grad phi ) = -div(u*) / dt`` on
the interior cells, written as the symmetric positive (semi-)definite
7-point operator ``A phi`` with ``1/rho_f`` the reciprocal of the arithmetic
face density.  Boundary conditions come from the ghost layer (filled
homogeneously before each application): Neumann at walls and inflows,
Dirichlet (phi = 0) at pressure outlets, which only modify the diagonal, so
``A`` stays symmetric.
"""
import functools

import warp as wp

from .common import at, put, shift


@functools.cache
def poisson_kernels(real):
    """(divergence_rhs, apply, inv_diagonal, add_increment) kernels over interior cells."""
    vec3r = wp.types.vector(3, real)

    @wp.func
    def beta(rho: wp.array3d(dtype=real), I: wp.vec3i, d: int) -> real:
        """1/rho on the low-d face of cell I."""
        return real(2.0) / (at(rho, I) + at(rho, shift(I, d, -1)))

    @wp.func
    def divergence(u0: wp.array3d(dtype=real), u1: wp.array3d(dtype=real), u2: wp.array3d(dtype=real),
                   I: wp.vec3i, inv_dx: vec3r) -> real:
        return ((at(u0, shift(I, 0, 1)) - at(u0, I)) * inv_dx[0]
                + (at(u1, shift(I, 1, 1)) - at(u1, I)) * inv_dx[1]
                + (at(u2, shift(I, 2, 1)) - at(u2, I)) * inv_dx[2])

    @wp.kernel(enable_backward=False, module="unique")
    def poisson_rhs(u0: wp.array3d(dtype=real), u1: wp.array3d(dtype=real), u2: wp.array3d(dtype=real),
                    dt_arr: wp.array(dtype=real), inv_dx: vec3r, r: wp.array3d(dtype=real)):
        """r = -div(u*)/dt on interior cells (launch dim = cells)."""
        ti, tj, tk = wp.tid()
        I = wp.vec3i(ti + 1, tj + 1, tk + 1)
        put(r, I, -divergence(u0, u1, u2, I, inv_dx) / dt_arr[0])

    @wp.kernel(enable_backward=False, module="unique")
    def poisson_apply(x: wp.array3d(dtype=real), rho: wp.array3d(dtype=real), inv_dx: vec3r,
                      offset: wp.vec3i, y: wp.array3d(dtype=real)):
        """y = -div(beta grad x) (launch dim = cells, offset (1,1,1))."""
        ti, tj, tk = wp.tid()
        I = wp.vec3i(ti, tj, tk) + offset
        xc = at(x, I)
        acc = real(0.0)
        for d in range(3):
            h = shift(I, d, 1)
            lo = shift(I, d, -1)
            acc += (beta(rho, h, d) * (at(x, h) - xc) - beta(rho, I, d) * (xc - at(x, lo))) * inv_dx[d] * inv_dx[d]
        put(y, I, -acc)

    @wp.kernel(enable_backward=False, module="unique")
    def poisson_inv_diagonal(rho: wp.array3d(dtype=real), inv_dx: vec3r, offset: wp.vec3i,
                             inv_diag: wp.array3d(dtype=real)):
        ti, tj, tk = wp.tid()
        I = wp.vec3i(ti, tj, tk) + offset
        diag = real(0.0)
        for d in range(3):
            diag += (beta(rho, shift(I, d, 1), d) + beta(rho, I, d)) * inv_dx[d] * inv_dx[d]
        put(inv_diag, I, real(1.0) / diag)

    @wp.kernel(enable_backward=False, module="unique")
    def add_increment(phi: wp.array3d(dtype=real), p: wp.array3d(dtype=real)):
        """p += phi on interior cells (launch dim = cells)."""
        i, j, k = wp.tid()
        p[i + 1, j + 1, k + 1] = p[i + 1, j + 1, k + 1] + phi[i + 1, j + 1, k + 1]

    return poisson_rhs, poisson_apply, poisson_inv_diagonal, add_increment, divergence


@functools.cache
def slab_kernels(real, axis: int):
    """Kernels of the slab coarse space along ``axis`` (see warpvofdp.linear.SlabJacobiPreconditioner).

    The coarse space holds the vectors that are constant on each slab
    ``I[axis] = k`` of the interior; its Galerkin operator ``P^T A P`` is
    tridiagonal: the x-y couplings of a slab-constant vector vanish except
    at Dirichlet (outflow) faces, where the ghost -x adds 2 w to the diagonal.
    Coefficients accumulate in float64.
    """
    vec3r = wp.types.vector(3, real)

    @wp.func
    def beta(rho: wp.array3d(dtype=real), I: wp.vec3i, d: int) -> real:
        return real(2.0) / (at(rho, I) + at(rho, shift(I, d, -1)))

    @wp.kernel(enable_backward=False, module="unique")
    def slab_assemble(rho: wp.array3d(dtype=real), inv_dx: vec3r, n: wp.vec3i, bc_kind: wp.array(dtype=wp.int32),
                      diag: wp.array(dtype=wp.float64), upper: wp.array(dtype=wp.float64)):
        """Launch dim = cells; diag, upper zeroed before."""
        ti, tj, tk = wp.tid()
        I = wp.vec3i(ti + 1, tj + 1, tk + 1)
        k = I[axis] - 1
        for d in range(3):
            w2 = wp.float64(inv_dx[d] * inv_dx[d])
            # low face of the cell on the domain boundary
            if I[d] == 1 and bc_kind[2 * d] == 3:
                wp.atomic_add(diag, k, wp.float64(2.0) * w2 * wp.float64(beta(rho, I, d)))
            Ih = shift(I, d, 1)
            wh = w2 * wp.float64(beta(rho, Ih, d))
            if I[d] == n[d]:
                if bc_kind[2 * d + 1] == 3:
                    wp.atomic_add(diag, k, wp.float64(2.0) * wh)
            elif d == axis:
                wp.atomic_add(diag, k, wh)
                wp.atomic_add(diag, k + 1, wh)
                wp.atomic_add(upper, k, -wh)

    @wp.kernel(enable_backward=False, module="unique")
    def slab_restrict(r: wp.array3d(dtype=real), coarse: wp.array(dtype=wp.float64)):
        """coarse[k] += sum of r over slab k; launch dim = cells, coarse zeroed before."""
        ti, tj, tk = wp.tid()
        I = wp.vec3i(ti + 1, tj + 1, tk + 1)
        wp.atomic_add(coarse, I[axis] - 1, wp.float64(at(r, I)))

    @wp.kernel(enable_backward=False, module="unique")
    def slab_factor(diag: wp.array(dtype=wp.float64), upper: wp.array(dtype=wp.float64), m: int, singular: int,
                    work: wp.array(dtype=wp.float64), inv_pivot: wp.array(dtype=wp.float64)):
        """LU factors of the tridiagonal slab operator (Thomas), once per setup; one thread.

        For a singular (all-Neumann) problem the first slab is pinned by
        doubling its diagonal, which keeps the preconditioner SPD."""
        b = diag[0]
        if singular == 1:
            b = b + diag[0]
        inv_pivot[0] = wp.float64(1.0) / b
        for k in range(1, m):
            w = upper[k - 1] / b
            work[k] = w
            b = diag[k] - upper[k - 1] * w
            inv_pivot[k] = wp.float64(1.0) / b

    @wp.kernel(enable_backward=False, module="unique")
    def slab_solve(upper: wp.array(dtype=wp.float64), work: wp.array(dtype=wp.float64),
                   inv_pivot: wp.array(dtype=wp.float64), m: int, coarse: wp.array(dtype=wp.float64)):
        """Forward and back substitution in place on ``coarse``; one thread.

        The running value is carried in a register, so the only memory
        accesses are independent loads and stores (no load-after-store chain)."""
        y = coarse[0] * inv_pivot[0]
        coarse[0] = y
        for k in range(1, m):
            y = (coarse[k] - upper[k - 1] * y) * inv_pivot[k]
            coarse[k] = y
        x = y
        for kk in range(1, m):
            k = m - 1 - kk
            x = coarse[k] - work[k + 1] * x
            coarse[k] = x

    @wp.kernel(enable_backward=False, module="unique")
    def jacobi_plus_slab(r: wp.array3d(dtype=real), inv_diag: wp.array3d(dtype=real),
                         coarse: wp.array(dtype=wp.float64), z: wp.array3d(dtype=real)):
        """z = r / diag + P coarse; launch dim = cells."""
        ti, tj, tk = wp.tid()
        I = wp.vec3i(ti + 1, tj + 1, tk + 1)
        put(z, I, at(r, I) * at(inv_diag, I) + real(coarse[I[axis] - 1]))

    return slab_assemble, slab_factor, slab_restrict, slab_solve, jacobi_plus_slab
