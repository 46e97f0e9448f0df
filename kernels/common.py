"""Small device helpers shared by all kernel files."""
from typing import Any

import warp as wp

# Boundary kinds as stored in the device array ``bc_kind[side]``,
# side = 0..5 for x_lo, x_hi, y_lo, y_hi, z_lo, z_hi.
BC_WALL = wp.constant(0)
BC_FREE_SLIP = wp.constant(1)
BC_INFLOW = wp.constant(2)
BC_OUTFLOW = wp.constant(3)

BC_CODES = {"wall": 0, "free_slip": 1, "inflow": 2, "outflow": 3}


@wp.func
def shift(I: wp.vec3i, axis: int, n: int) -> wp.vec3i:
    """Index ``I`` moved by ``n`` along ``axis``."""
    J = I
    J[axis] = J[axis] + n
    return J


@wp.func
def at(a: wp.array3d(dtype=Any), I: wp.vec3i):
    """``a[I]`` for a 3-vector index."""
    return a[I[0], I[1], I[2]]


@wp.func
def put(a: wp.array3d(dtype=Any), I: wp.vec3i, value: Any):
    """``a[I] = value`` for a 3-vector index."""
    a[I[0], I[1], I[2]] = value


@wp.func
def at_clamped(a: wp.array3d(dtype=Any), I: wp.vec3i):
    """``a[I]`` with ``I`` clamped into the array (for values a stencil reads but may discard)."""
    return a[wp.clamp(I[0], 0, a.shape[0] - 1), wp.clamp(I[1], 0, a.shape[1] - 1), wp.clamp(I[2], 0, a.shape[2] - 1)]
