"""Matrix-free preconditioned conjugate gradients on ghosted 3-D arrays.

An *operator* is any object with

- ``shape``: the ghosted array shape, ``offset`` and ``box``: the first
  index and the extent of the unknowns;
- ``apply(x, y)``: ``y = A x`` on the box (it fills x's ghosts itself);
- ``inverse_diagonal(out)``: ``1/diag(A)`` (or any positive stand-in) on the box.

A *preconditioner* has ``setup()`` and ``apply(r, z)`` (z = M^-1 r on the box).
:class:`JacobiPreconditioner` is the simple one; the multigrid V-cycle
(:mod:`warpvofdp.solvers.multigrid`) plugs in through the same two methods.

The solve is capturable in a CUDA graph: the loop runs through
``wp.capture_while`` on a device flag, scalars never leave the device, and the
iteration count and residual are read only when the caller wants them.
"""
from __future__ import annotations

import logging

import warp as wp

from warpvofdp.kernels.linalg import DOT_CHUNK, PAP, RR, RZ_NEW, cg_kernels, dot_kernels

logger = logging.getLogger(__name__)


class JacobiPreconditioner:
    """z = r / diag(A)."""

    def __init__(self, operator, dtype, device):
        self.operator = operator
        self.inv_diag = wp.zeros(operator.shape, dtype=dtype, device=device)
        self._jacobi = cg_kernels(dtype)[0]
        self.device = device

    def setup(self) -> None:
        self.operator.inverse_diagonal(self.inv_diag)

    def apply(self, r, z) -> None:
        op = self.operator
        wp.launch(self._jacobi, dim=op.box, inputs=[r, self.inv_diag, op.offset, z], device=self.device)


class ConjugateGradient:
    """Solves ``A x = b`` for ``x``; the caller puts ``b - A x0`` in :attr:`residual`.

    ``rtol`` is the reduction of the residual 2-norm; ``singular`` removes the
    mean of the residual first and after every update (pure-Neumann Poisson
    problems, whose null space is the constant).  In exact arithmetic the
    updates keep the mean zero; in float32 it drifts by round-off, and PCG on
    the inconsistent system that leaves stalls and then diverges (measured:
    a closed 12^3 box with a bubble of density ratio 1000, slab preconditioner,
    residual down to 1e-6 relative by iteration 80, then growing to 1e2).
    """

    def __init__(self, operator, preconditioner, dtype, device, rtol: float, max_iter: int,
                 singular: bool = False):
        self.op = operator
        self.pre = preconditioner
        self.dtype = dtype
        self.device = device
        self.rtol = float(rtol)
        self.max_iter = int(max_iter)
        self.singular = singular
        shape = operator.shape
        self.residual = wp.zeros(shape, dtype=dtype, device=device)
        self._z = wp.zeros(shape, dtype=dtype, device=device)
        self._p = wp.zeros(shape, dtype=dtype, device=device)
        self._Ap = wp.zeros(shape, dtype=dtype, device=device)
        self.scalars = wp.zeros(8, dtype=wp.float64, device=device)
        self.iteration = wp.zeros(1, dtype=wp.int32, device=device)
        self._active = wp.zeros(1, dtype=wp.int32, device=device)
        self._sum = wp.zeros(1, dtype=wp.float64, device=device)
        (_, self._copy, self._start, self._update_xr, self._next, self._update_p,
         self._mean_remove, _) = cg_kernels(dtype)
        self._count = float(operator.box[0] * operator.box[1] * operator.box[2])
        # flat views, made once (stable pointers for graph capture)
        self._flat = {id(a): a.flatten() for a in (self.residual, self._z, self._p, self._Ap)}
        self._n = self.residual.size
        self._threads = (self._n + DOT_CHUNK - 1) // DOT_CHUNK
        self._dot_kernel, self._dot_norm_kernel, self._total_kernel = dot_kernels(dtype)

    def _dot(self, a, b, slot: int) -> None:
        """scalars[slot] += (a, b) over the whole arrays (zero outside the box; the slot is zero)."""
        wp.launch(self._dot_kernel, dim=self._threads,
                  inputs=[self._flat[id(a)], self._flat[id(b)], self._n, self._threads, self.scalars, slot],
                  device=self.device)

    def _dot_rz_rr(self) -> None:
        """scalars[RZ_NEW] += (r, z), scalars[RR] += (r, r) in one pass."""
        wp.launch(self._dot_norm_kernel, dim=self._threads,
                  inputs=[self._flat[id(self.residual)], self._flat[id(self._z)], self._n, self._threads,
                          self.scalars, RZ_NEW, RR], device=self.device)

    def _remove_mean(self) -> None:
        """residual -= its mean over the box (singular problems)."""
        r = self.residual
        self._sum.zero_()
        wp.launch(self._total_kernel, dim=self._threads, inputs=[self._flat[id(r)], self._n, self._threads,
                                                                 self._sum, 0], device=self.device)
        wp.launch(self._mean_remove, dim=self.op.box, inputs=[r, self._sum, self._count, self.op.offset],
                  device=self.device)

    def solve(self, x) -> None:
        """Iterate on ``x`` (its box) from the residual already in :attr:`residual`."""
        op, dev = self.op, self.device
        r, z, p = self.residual, self._z, self._p
        if self.singular:
            self._remove_mean()
        self.pre.apply(r, z)
        wp.launch(self._copy, dim=op.box, inputs=[z, op.offset, p], device=dev)
        self.scalars.zero_()  # the last solve left its final (r, r) readable in RR
        self._dot_rz_rr()
        wp.launch(self._start, dim=1, inputs=[self.scalars, self.rtol, self.max_iter,
                                               self.iteration, self._active], device=dev)
        wp.capture_while(self._active, self._iterate, x=x)

    def _iterate(self, x) -> None:
        op, dev = self.op, self.device
        r, z, p, Ap = self.residual, self._z, self._p, self._Ap
        op.apply(p, Ap)
        self._dot(p, Ap, PAP)
        wp.launch(self._update_xr, dim=op.box, inputs=[x, r, p, Ap, self.scalars, op.offset], device=dev)
        if self.singular:
            self._remove_mean()
        self.pre.apply(r, z)
        self._dot_rz_rr()
        wp.launch(self._next, dim=1, inputs=[self.scalars, self.max_iter, self.iteration, self._active], device=dev)
        wp.launch(self._update_p, dim=op.box, inputs=[p, z, self.scalars, op.offset], device=dev)

    def result(self) -> tuple[int, float]:
        """(iterations, relative residual) of the last solve (a host sync)."""
        s = self.scalars.numpy()
        rr0 = float(s[7])
        rel = (float(s[6]) / rr0) ** 0.5 if rr0 > 0 else 0.0
        return int(self.iteration.numpy()[0]), rel


class SlabJacobiPreconditioner(JacobiPreconditioner):
    """Jacobi plus an exact solve on the slab averages along the domain's longest axis.

    M^-1 = D^-1 + P (P^T A P)^-1 P^T, an additive two-level preconditioner
    whose coarse space is the vectors constant on each slab normal to
    ``axis``.  The smallest eigenvalues of the Poisson operator in a long
    duct or tall column belong to modes that vary only along that axis
    (lambda ~ (pi/L)^2 against ~12/dx^2 at the top), which Jacobi-PCG needs
    O(L/dx) iterations to resolve; the coarse solve removes them exactly.
    Only for the cell-centred Poisson operator (:class:`warpvofdp.solvers.pressure.PoissonOperator`;
    it reads the operator's face coefficients ``beta``).
    """

    def __init__(self, operator, dtype, device, axis: int, bc_kind, singular: bool):
        super().__init__(operator, dtype, device)
        from warpvofdp.kernels.pressure import slab_kernels

        self.axis = axis
        self.m = operator.box[axis]
        self.bc_kind = bc_kind
        self.singular = int(singular)
        self._diag = wp.zeros(self.m, dtype=wp.float64, device=device)
        self._upper = wp.zeros(self.m, dtype=wp.float64, device=device)
        self._work = wp.zeros(self.m, dtype=wp.float64, device=device)
        self._inv_pivot = wp.zeros(self.m, dtype=wp.float64, device=device)
        self._coarse = wp.zeros(self.m, dtype=wp.float64, device=device)
        self._assemble, self._factor, self._restrict, self._solve, self._apply = slab_kernels(dtype, axis)

    def setup(self) -> None:
        super().setup()
        op = self.operator
        self._diag.zero_()
        self._upper.zero_()
        wp.launch(self._assemble, dim=op.box,
                  inputs=[*op.beta, op.inv_dx, wp.vec3i(*op.box), self.bc_kind, self._diag, self._upper],
                  device=self.device)
        wp.launch(self._factor, dim=1, inputs=[self._diag, self._upper, self.m, self.singular, self._work,
                                               self._inv_pivot], device=self.device)

    def apply(self, r, z) -> None:
        op, dev = self.operator, self.device
        self._coarse.zero_()
        wp.launch(self._restrict, dim=op.box, inputs=[r, self._coarse], device=dev)
        wp.launch(self._solve, dim=1, inputs=[self._upper, self._work, self._inv_pivot, self.m, self.singular,
                                              self._coarse],
                  device=dev)
        wp.launch(self._apply, dim=op.box, inputs=[r, self.inv_diag, self._coarse, z], device=dev)
