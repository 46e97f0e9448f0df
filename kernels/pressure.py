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

    @wp.kernel(module="unique")
    def poisson_rhs(u0: wp.array3d(dtype=real), u1: wp.array3d(dtype=real), u2: wp.array3d(dtype=real),
                    dt_arr: wp.array(dtype=real), inv_dx: vec3r, r: wp.array3d(dtype=real)):
        """r = -div(u*)/dt on interior cells (launch dim = cells)."""
        t = wp.tid()
        I = wp.vec3i(t[0] + 1, t[1] + 1, t[2] + 1)
        put(r, I, -divergence(u0, u1, u2, I, inv_dx) / dt_arr[0])

    @wp.kernel(module="unique")
    def poisson_apply(x: wp.array3d(dtype=real), rho: wp.array3d(dtype=real), inv_dx: vec3r,
                      offset: wp.vec3i, y: wp.array3d(dtype=real)):
        """y = -div(beta grad x) (launch dim = cells, offset (1,1,1))."""
        t = wp.tid()
        I = wp.vec3i(t[0], t[1], t[2]) + offset
        xc = at(x, I)
        acc = real(0.0)
        for d in range(3):
            h = shift(I, d, 1)
            lo = shift(I, d, -1)
            acc += (beta(rho, h, d) * (at(x, h) - xc) - beta(rho, I, d) * (xc - at(x, lo))) * inv_dx[d] * inv_dx[d]
        put(y, I, -acc)

    @wp.kernel(module="unique")
    def poisson_inv_diagonal(rho: wp.array3d(dtype=real), inv_dx: vec3r, offset: wp.vec3i,
                             inv_diag: wp.array3d(dtype=real)):
        t = wp.tid()
        I = wp.vec3i(t[0], t[1], t[2]) + offset
        diag = real(0.0)
        for d in range(3):
            diag += (beta(rho, shift(I, d, 1), d) + beta(rho, I, d)) * inv_dx[d] * inv_dx[d]
        put(inv_diag, I, real(1.0) / diag)

    @wp.kernel(module="unique")
    def add_increment(phi: wp.array3d(dtype=real), p: wp.array3d(dtype=real)):
        """p += phi on interior cells (launch dim = cells)."""
        i, j, k = wp.tid()
        p[i + 1, j + 1, k + 1] = p[i + 1, j + 1, k + 1] + phi[i + 1, j + 1, k + 1]

    return poisson_rhs, poisson_apply, poisson_inv_diagonal, add_increment, divergence
