"""The blow-up guard: a run that goes wrong stops within a few steps, naming where.

Every ``numerics.guard_interval`` steps the loop hands the guard the diagnostics rows written
since its last check (a host read of the rows buffer, without emptying it) and the guard
scans every stage's :meth:`~warpvofdp.stages.stage.Stage.guard_arrays` on the device (one
pass and one integer read each).  It stops the run with :class:`SimulationDiverged` on

- a non-finite value in any row, or in any guarded array (velocities, pressure, F, particle
  positions and velocities);
- a CFL number above ``numerics.guard_cfl`` (the step outran the grid: the next steps would
  grow without bound);
- a liquid fraction F outside [-tol, 1 + tol] (``numerics.guard_fraction_tolerance``);
- a particle outside the domain.

The message names the stage, the quantity, its value, the step and time, and the first
offending cell (ghosted index i, j, k and its position [m]) or particle id.
"""
from __future__ import annotations

import math

import numpy as np
import warp as wp

from warpvofdp.kernels.guard import first_outside_kernel, first_outside_vec3_kernel
from warpvofdp.stages.stage import Guarded, SimulationDiverged


class Guard:
    """The checks of one run: ``stages`` (their guard arrays), ``grid`` (positions of an index),
    ``names`` the diagnostics columns, ``numerics`` the scene's bounds."""

    def __init__(self, stages, grid, device, names: tuple[str, ...], numerics):
        self.grid, self.device, self.names = grid, device, tuple(names)
        self.cfl_bound = float(numerics.guard_cfl)
        tol = float(numerics.guard_fraction_tolerance)
        self.fraction_bounds = (-tol, 1.0 + tol)
        # the velocity owner first: a non-finite velocity spreads into everything it advects
        ordered = sorted(stages, key=lambda stage: not stage.owns_velocity)
        self.checks = [(stage.name, name, g) for stage in ordered for name, g in stage.guard_arrays().items()]
        self._out = wp.zeros(max(1, len(self.checks)), dtype=wp.int32, device=device)
        self._vec3 = wp.types.vector(3, wp.float64)

    # ---- the diagnostics rows (host) ------------------------------------------------------------
    def check_rows(self, rows: np.ndarray) -> None:
        """Rows of the steps since the last check, shape (n, len(names))."""
        if not rows.size:
            return
        col = {n: k for k, n in enumerate(self.names)}
        for r in rows:
            step, time = int(r[col["step"]]), float(r[col["time"]])
            bad = [n for n, v in zip(self.names, r) if not math.isfinite(v)]
            if bad:
                self.check_arrays(step, time)   # names the cell when the state shows it
                raise SimulationDiverged(self._stop(f"{bad[0]} is {r[col[bad[0]]]}", step, time))
            if "cfl" in col and r[col["cfl"]] > self.cfl_bound:
                raise SimulationDiverged(self._stop(f"cfl = {r[col['cfl']]:.4g} > numerics.guard_cfl = "
                                                    f"{self.cfl_bound:g}{self._fastest()}", step, time,
                                                    hint="a smaller time.dt (or the adaptive step)"))
            lo, hi = self.fraction_bounds
            if "vof_f_min" in col and not (lo <= r[col["vof_f_min"]] and r[col["vof_f_max"]] <= hi):
                self.check_arrays(step, time)
                value = r[col["vof_f_min"]] if r[col["vof_f_min"]] < lo else r[col["vof_f_max"]]
                raise SimulationDiverged(self._stop(f"vof: the liquid fraction reached {value:.6g} before "
                                                    f"clipping, outside [{lo:g}, {hi:g}]{self._fastest()}", step,
                                                    time))

    # ---- the stages' arrays (device scans) ------------------------------------------------------
    def check_arrays(self, step: int, time: float) -> None:
        """Scan every guarded array; raise naming the first offending entry of the first bad one."""
        if not self.checks:
            return
        sizes = np.array([g.array.size for _, _, g in self.checks], dtype=np.int32)
        self._out.assign(sizes[: len(self.checks)])
        for k, (_, _, g) in enumerate(self.checks):
            self._scan(g, self._out[k:k + 1])
        first = self._out.numpy()
        for k, (stage, name, g) in enumerate(self.checks):
            if first[k] < sizes[k]:
                raise SimulationDiverged(self._stop(f"{stage}: {name} = {self._value(g, int(first[k]))} "
                                                    f"{self._where(g, int(first[k]))}", step, time))

    def _scan(self, g: Guarded, out) -> None:
        a = g.array
        if a.ndim == 1 and a.dtype == self._vec3:
            lo = self._vec3(*(g.lo if isinstance(g.lo, tuple) else (g.lo,) * 3))
            hi = self._vec3(*(g.hi if isinstance(g.hi, tuple) else (g.hi,) * 3))
            wp.launch(first_outside_vec3_kernel(), dim=a.size, inputs=[a, lo, hi, out], device=self.device)
        else:
            flat = a.flatten()
            wp.launch(first_outside_kernel(a.dtype), dim=flat.size, inputs=[flat, float(g.lo), float(g.hi), out],
                      device=self.device)

    # ---- messages (host, on the way out) --------------------------------------------------------
    @staticmethod
    def _value(g: Guarded, index: int) -> str:
        host = g.array.numpy()
        v = host.reshape(-1, 3)[index] if g.where == "particle" and host.ndim == 2 else host.reshape(-1)[index]
        return np.array2string(np.asarray(v), precision=6) if np.ndim(v) else f"{float(v):.6g}"

    def _where(self, g: Guarded, index: int) -> str:
        if g.where == "particle":
            return f"(particle {index})"
        ijk = np.unravel_index(index, g.array.shape)
        stagger = {"cell": None, "face_x": 0, "face_y": 1, "face_z": 2}[g.where]
        pos = [self.grid.origin[a] + (ijk[a] - (1.0 if a == stagger else 0.5)) * self.grid.spacing[a]
               for a in range(3)]
        kind = "cell" if stagger is None else f"{'xyz'[stagger]}-face"
        return f"at {kind} (i, j, k) = {tuple(int(i) for i in ijk)} (ghosted), x = ({pos[0]:.4g}, {pos[1]:.4g}, " \
               f"{pos[2]:.4g}) m"

    def _fastest(self) -> str:
        """Where the largest face speed is (host copies: the run is stopping)."""
        best = None
        for stage, name, g in self.checks:
            if g.where.startswith("face_"):
                a = np.abs(g.array.numpy())
                k = int(np.argmax(a))
                if best is None or a.flat[k] > best[0]:
                    best = (float(a.flat[k]), stage, name, g, k)
        if best is None:
            return ""
        speed, stage, name, g, k = best
        return f"; the largest |{name}| = {speed:.4g} m/s is {self._where(g, k)}"

    @staticmethod
    def _stop(what: str, step: int, time: float, hint: str = "a smaller time.dt") -> str:
        return f"guard: {what}, at step {step} (t = {time:.6g} s); the run stopped (it needs {hint})"
