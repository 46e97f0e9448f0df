"""Reductions and bookkeeping that stay on the device between host syncs.

Sums accumulate in float64 whatever the field precision, so a norm over
10^6 float32 cells keeps its digits.  The time step is chosen on the device
(:func:`timestep_kernel`) from the velocity maxima, so the step loop needs
no host round trip.
"""
import functools

import warp as wp

from .linalg import RR, RR0

# slots of the float64 accumulator array ``acc``
ACC_CHANGE2, ACC_SPEED2, ACC_MAXDIV, ACC_MAXU0, ACC_MAXU1, ACC_MAXU2 = range(6)
NUM_ACC = 6

#: the loop's own columns of a diagnostics row (the stages' columns follow them)
CORE_DIAGNOSTIC_NAMES = ("step", "time", "dt", "cfl")

#: the flow stage's columns
FLOW_DIAGNOSTIC_NAMES = ("pressure_iterations", "pressure_residual", "viscous_iterations", "change_rate",
                         "max_divergence_dt", "specific_kinetic_energy")

#: the columns of a stage that prescribes the velocity (no flow solve)
VELOCITY_DIAGNOSTIC_NAMES = ("max_divergence_dt", "specific_kinetic_energy")


def core_diagnostic_names(has_velocity: bool) -> tuple[str, ...]:
    """The core columns :func:`record_core_kernel` writes: the CFL number only with face velocities."""
    return CORE_DIAGNOSTIC_NAMES if has_velocity else CORE_DIAGNOSTIC_NAMES[:3]


@functools.cache
def reduction_kernels(real):
    @wp.kernel(enable_backward=False, module="unique")
    def box_sumsq_maxabs(a: wp.array3d(dtype=real), offset: wp.vec3i, length_k: int,
                         acc: wp.array(dtype=wp.float64), sum_slot: int, max_slot: int):
        """Sum of squares and max |a| over a box; one thread per (i, j) line (launch dim = box[0:2])."""
        ti, tj = wp.tid()
        i = ti + offset[0]
        j = tj + offset[1]
        s = wp.float64(0.0)
        m = wp.float64(0.0)
        for t in range(length_k):
            v = wp.float64(a[i, j, t + offset[2]])
            s += v * v
            m = wp.max(m, wp.abs(v))
        if sum_slot >= 0:
            wp.atomic_add(acc, sum_slot, s)
        if max_slot >= 0:
            wp.atomic_max(acc, max_slot, m)

    @wp.kernel(enable_backward=False, module="unique")
    def max_divergence(u0: wp.array3d(dtype=real), u1: wp.array3d(dtype=real), u2: wp.array3d(dtype=real),
                       inv_dx: wp.types.vector(3, real), nk: int, acc: wp.array(dtype=wp.float64)):
        """max |div u| over interior cells; launch dim (nx, ny)."""
        ti, tj = wp.tid()
        i = ti + 1
        j = tj + 1
        m = wp.float64(0.0)
        for t in range(nk):
            k = t + 1
            d = ((u0[i + 1, j, k] - u0[i, j, k]) * inv_dx[0] + (u1[i, j + 1, k] - u1[i, j, k]) * inv_dx[1]
                 + (u2[i, j, k + 1] - u2[i, j, k]) * inv_dx[2])
            m = wp.max(m, wp.abs(wp.float64(d)))
        wp.atomic_max(acc, ACC_MAXDIV, m)

    return box_sumsq_maxabs, max_divergence


@functools.cache
def fraction_divergence_kernel(real):
    """max |div(eps_f u) + (eps - eps_old)/dt| over interior cells (the continuity residual
    of eq 1 with a liquid fraction, eps_f on a face the mean of its cells); launch dim (nx, ny)."""

    @wp.kernel(enable_backward=False, module="unique")
    def max_fraction_divergence(u0: wp.array3d(dtype=real), u1: wp.array3d(dtype=real),
                                u2: wp.array3d(dtype=real), eps: wp.array3d(dtype=real),
                                eps_old: wp.array3d(dtype=real), dt_arr: wp.array(dtype=real),
                                inv_dx: wp.types.vector(3, real), nk: int, acc: wp.array(dtype=wp.float64)):
        ti, tj = wp.tid()
        i = ti + 1
        j = tj + 1
        m = wp.float64(0.0)
        half = real(0.5)
        for t in range(nk):
            k = t + 1
            e = eps[i, j, k]
            d = ((half * (e + eps[i + 1, j, k]) * u0[i + 1, j, k] - half * (e + eps[i - 1, j, k]) * u0[i, j, k])
                 * inv_dx[0]
                 + (half * (e + eps[i, j + 1, k]) * u1[i, j + 1, k] - half * (e + eps[i, j - 1, k]) * u1[i, j, k])
                 * inv_dx[1]
                 + (half * (e + eps[i, j, k + 1]) * u2[i, j, k + 1] - half * (e + eps[i, j, k - 1]) * u2[i, j, k])
                 * inv_dx[2])
            if dt_arr[0] > real(0.0):
                d += (e - eps_old[i, j, k]) / dt_arr[0]
            m = wp.max(m, wp.abs(wp.float64(d)))
        wp.atomic_max(acc, ACC_MAXDIV, m)

    return max_fraction_divergence


@functools.cache
def timestep_kernel(real):
    vec3d = wp.types.vector(3, wp.float64)

    @wp.kernel(enable_backward=False, module="unique")
    def choose_timestep(acc: wp.array(dtype=wp.float64), inv_dx: vec3d, fixed_dt: wp.float64,
                        cfl: wp.float64, dt_viscous: wp.float64, dt_max: wp.float64, dt_first: wp.float64,
                        growth: wp.float64, end_time: wp.float64,
                        time: wp.array(dtype=wp.float64), dt_arr: wp.array(dtype=real),
                        dt_prev: wp.array(dtype=wp.float64)):
        """dt for the coming step from the velocity maxima in ``acc``; clamps at ``end_time``.

        ``dt_viscous`` is +inf for implicit viscosity; ``fixed_dt`` > 0 overrides the limits.
        """
        rate = acc[ACC_MAXU0] * inv_dx[0] + acc[ACC_MAXU1] * inv_dx[1] + acc[ACC_MAXU2] * inv_dx[2]
        dt = fixed_dt
        if fixed_dt <= wp.float64(0.0):
            dt = wp.min(dt_max, dt_viscous)
            if rate > wp.float64(0.0):
                dt = wp.min(dt, cfl / rate)
            if dt_prev[0] > wp.float64(0.0):
                dt = wp.min(dt, growth * dt_prev[0])
            else:
                dt = wp.min(dt, dt_first)
        remaining = end_time - time[0]
        if dt >= remaining:
            dt = wp.max(remaining, wp.float64(0.0))
        dt_prev[0] = dt
        dt_arr[0] = real(dt)

    return choose_timestep


@functools.cache
def record_core_kernel(has_velocity: bool):
    """Advance time and step, then write the core columns of one row (:func:`core_diagnostic_names`)."""
    vec3d = wp.types.vector(3, wp.float64)

    @wp.kernel(enable_backward=False, module="unique")
    def record_core_diagnostics(acc: wp.array(dtype=wp.float64), inv_dx: vec3d,
                                dt_prev: wp.array(dtype=wp.float64), time: wp.array(dtype=wp.float64),
                                step: wp.array(dtype=wp.int32), row: wp.array(dtype=wp.int32),
                                rows: wp.array2d(dtype=wp.float64)):
        dt = dt_prev[0]
        t = time[0] + dt
        time[0] = t
        s = step[0] + 1
        step[0] = s
        r = row[0]
        if r >= rows.shape[0]:
            r = rows.shape[0] - 1
        row[0] = r + 1
        rows[r, 0] = wp.float64(s)
        rows[r, 1] = t
        rows[r, 2] = dt
        if wp.static(has_velocity):
            rows[r, 3] = dt * (acc[ACC_MAXU0] * inv_dx[0] + acc[ACC_MAXU1] * inv_dx[1] + acc[ACC_MAXU2] * inv_dx[2])

    return record_core_diagnostics


@functools.cache
def record_flow_kernel():
    """The flow stage's columns (:data:`FLOW_DIAGNOSTIC_NAMES`) from its accumulator ``acc``
    (ACC_CHANGE2, ACC_SPEED2, ACC_MAXDIV) and the PCG counters; the residual is
    sqrt(rr / rr0) of the pressure PCG's scalars (slots :data:`RR`, :data:`RR0` of
    :mod:`warpvofdp.kernels.linalg`)."""

    @wp.kernel(enable_backward=False, module="unique")
    def record_flow_diagnostics(acc: wp.array(dtype=wp.float64), dt_prev: wp.array(dtype=wp.float64),
                                p_iter: wp.array(dtype=wp.int32), p_scalars: wp.array(dtype=wp.float64),
                                v_iter0: wp.array(dtype=wp.int32), v_iter1: wp.array(dtype=wp.int32),
                                v_iter2: wp.array(dtype=wp.int32), num_cells: wp.float64,
                                rows: wp.array2d(dtype=wp.float64), row: wp.array(dtype=wp.int32), column: int):
        dt = dt_prev[0]
        r = row[0] - 1
        speed = wp.sqrt(acc[ACC_SPEED2])
        change = wp.float64(0.0)
        if speed > wp.float64(0.0) and dt > wp.float64(0.0):
            change = wp.sqrt(acc[ACC_CHANGE2]) / (speed * dt)
        rr0 = wp.float64(p_scalars[RR0])
        res = wp.float64(0.0)
        if rr0 > wp.float64(0.0):
            res = wp.sqrt(wp.float64(p_scalars[RR]) / rr0)
        rows[r, column + 0] = wp.float64(p_iter[0])
        rows[r, column + 1] = res
        rows[r, column + 2] = wp.float64(wp.max(v_iter0[0], wp.max(v_iter1[0], v_iter2[0])))
        rows[r, column + 3] = change
        rows[r, column + 4] = acc[ACC_MAXDIV] * dt
        rows[r, column + 5] = wp.float64(0.5) * acc[ACC_SPEED2] / num_cells

    return record_flow_diagnostics


@functools.cache
def record_velocity_kernel():
    """The columns of a prescribed velocity (:data:`VELOCITY_DIAGNOSTIC_NAMES`) from ``acc``."""

    @wp.kernel(enable_backward=False, module="unique")
    def record_velocity_diagnostics(acc: wp.array(dtype=wp.float64), dt_prev: wp.array(dtype=wp.float64),
                                    num_cells: wp.float64, rows: wp.array2d(dtype=wp.float64),
                                    row: wp.array(dtype=wp.int32), column: int):
        r = row[0] - 1
        rows[r, column + 0] = acc[ACC_MAXDIV] * dt_prev[0]
        rows[r, column + 1] = wp.float64(0.5) * acc[ACC_SPEED2] / num_cells

    return record_velocity_diagnostics


@functools.cache
def window_change_kernel(real):
    @wp.kernel(enable_backward=False, module="unique")
    def change_since_reference(u: wp.array3d(dtype=real), u_ref: wp.array3d(dtype=real), offset: wp.vec3i,
                               length_k: int, sums: wp.array(dtype=wp.float64)):
        """sums[0] += |u - u_ref|^2, sums[1] += |u|^2 over a box, then u_ref = u.

        One thread per (i, j) line (launch dim = box[0:2]); run at host syncs only."""
        ti, tj = wp.tid()
        i = ti + offset[0]
        j = tj + offset[1]
        d2 = wp.float64(0.0)
        s2 = wp.float64(0.0)
        for t in range(length_k):
            k = t + offset[2]
            v = wp.float64(u[i, j, k])
            d = v - wp.float64(u_ref[i, j, k])
            d2 += d * d
            s2 += v * v
            u_ref[i, j, k] = u[i, j, k]
        wp.atomic_add(sums, 0, d2)
        wp.atomic_add(sums, 1, s2)

    return change_since_reference
