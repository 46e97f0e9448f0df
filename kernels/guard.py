"""The blow-up guard's scans: the first entry of an array outside its bounds (or not finite).

Each scan keeps the smallest offending flat index with one ``atomic_min`` into ``out[0]``
(initialised to the array's size: "none"), so the host reads one integer per array.
"""
import functools

import warp as wp


@functools.cache
def first_outside_kernel(real):
    """Over a flattened real array: out[0] = min index i with a[i] not finite or outside [lo, hi]."""

    @wp.kernel(enable_backward=False, module="unique")
    def first_outside(a: wp.array(dtype=real), lo: wp.float64, hi: wp.float64, out: wp.array(dtype=wp.int32)):
        i = wp.tid()
        v = wp.float64(a[i])
        if not (v >= lo and v <= hi) or wp.isinf(v):
            wp.atomic_min(out, 0, i)

    return first_outside


@functools.cache
def first_outside_vec3_kernel():
    """Over a vec3d array (particle positions or velocities): the first entry with a component
    not finite or outside [lo_c, hi_c]."""
    vec3d = wp.types.vector(3, wp.float64)

    @wp.kernel(enable_backward=False, module="unique")
    def first_outside_vec3(a: wp.array(dtype=vec3d), lo: vec3d, hi: vec3d, out: wp.array(dtype=wp.int32)):
        i = wp.tid()
        v = a[i]
        bad = int(0)
        for c in range(3):
            if not (v[c] >= lo[c] and v[c] <= hi[c]) or wp.isinf(v[c]):
                bad = 1
        if bad == 1:
            wp.atomic_min(out, 0, i)

    return first_outside_vec3
