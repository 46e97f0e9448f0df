"""The prescribed-flow stage: writes an analytic face velocity field every step.

The stage runs first in every step and writes the face velocities at the middle of
the step from the device time, so the VOF stage (and anything else reading
velocities) sees them as it would the flow stage's.  The field itself is scene data
(:class:`warpvofdp.scene.prescribed.PrescribedFlow`).
"""
from __future__ import annotations

import numpy as np
import warp as wp

from warpvofdp.kernels.diagnostics import (ACC_MAXU0, ACC_SPEED2, NUM_ACC, VELOCITY_DIAGNOSTIC_NAMES,
                                           record_velocity_kernel, reduction_kernels)
from warpvofdp.kernels.prescribed import enright_kernel, scale_kernel, vec3d
from warpvofdp.scene.prescribed import convective_dt_limit
from warpvofdp.stages.stage import Guarded, Stage, StageContext


class PrescribedFlowStage(Stage):
    """Owns the face velocities ``u = [u, v, w]`` (ghosted face arrays [m/s]) of a scene
    without a flow solve and rewrites them every step; ``boxes`` are the real faces of
    each component (offset, extent).  Diagnostics per step: max |div u| dt and the
    specific kinetic energy [m^2/s^2] (:data:`VELOCITY_DIAGNOSTIC_NAMES`)."""

    name = "prescribed_flow"
    owns_velocity = True
    diagnostic_names = VELOCITY_DIAGNOSTIC_NAMES

    def __init__(self, context: StageContext):
        super().__init__(context)
        scene, grid = context.scene, context.grid
        self.flow_spec = scene.prescribed_flow
        self.grid = grid
        self.device, self.real = context.device, context.real
        dev = self.device
        self.u = [wp.zeros(grid.face_shape(c), dtype=self.real, device=dev) for c in range(3)]
        self.boxes = []
        for c in range(3):
            extent = list(grid.cells)
            extent[c] += 1
            self.boxes.append((wp.vec3i(1, 1, 1), tuple(extent)))
        self._dim = tuple(n + 3 for n in grid.cells)
        self._limit = convective_dt_limit(scene)
        spec = self.flow_spec
        # the field is a fixed pattern (float64) times a factor of time
        self._pattern = [wp.zeros(grid.face_shape(c), dtype=wp.float64, device=dev) for c in range(3)]
        if spec.name == "enright_deformation":
            wp.launch(enright_kernel(), dim=self._dim,
                      inputs=[*self._pattern, vec3d(*[1.0 / n for n in grid.cells]), vec3d(*grid.lengths)],
                      device=dev)
        else:
            for c in range(3):
                self._pattern[c].fill_(float(spec.velocity[c]))
        periodic = spec.name == "enright_deformation" or bool(spec.reverse)
        self._scale = scale_kernel(self.real, periodic)
        self._period = float(spec.period)
        self._sumsq, self._maxdiv = reduction_kernels(self.real)
        self._record = record_velocity_kernel()
        self._inv_dx = wp.types.vector(3, self.real)(*[1.0 / d for d in grid.spacing])
        self.acc = wp.zeros(NUM_ACC, dtype=wp.float64, device=dev)
        # the field at t = 0 (dt is still 0), so that the first step's dt sees it
        self.step()

    def step(self) -> None:
        wp.launch(self._scale, dim=self._dim,
                  inputs=[*self._pattern, *self.u, self._period, self.context.time, self.context.dt],
                  device=self.device)

    def velocity_maxima(self, acc) -> None:
        """max |u_c| over all real faces into acc[ACC_MAXU0 + c] (the CFL limit)."""
        for c in range(3):
            offset, box = self.boxes[c]
            wp.launch(self._sumsq, dim=(box[0], box[1]), inputs=[self.u[c], offset, box[2], acc, -1, ACC_MAXU0 + c],
                      device=self.device)

    def record(self, rows, row, column: int) -> None:
        acc, n = self.acc, self.grid.cells
        acc.zero_()
        for c in range(3):
            offset, box = self.boxes[c]
            wp.launch(self._sumsq, dim=(box[0], box[1]), inputs=[self.u[c], offset, box[2], acc, ACC_SPEED2, -1],
                      device=self.device)
        wp.launch(self._maxdiv, dim=n[:2], inputs=[self.u[0], self.u[1], self.u[2], self._inv_dx, n[2], acc],
                  device=self.device)
        wp.launch(self._record, dim=1, inputs=[acc, self.context.dt64, float(self.grid.num_cells), rows, row, column],
                  device=self.device)

    def guard_arrays(self) -> dict:
        return {f"velocity_{'xyz'[c]}": Guarded(self.u[c], where=f"face_{'xyz'[c]}") for c in range(3)}

    def checkpoint_arrays(self) -> dict:
        """The face velocities of the last step (they set the next step's CFL limit)."""
        return {f"velocity_{'xyz'[c]}": self.u[c] for c in range(3)}

    def dt_limit(self) -> float:
        """The Courant limit of the field's largest speeds (constant over the run)."""
        return self._limit

    def fields(self) -> dict[str, np.ndarray]:
        out = {}
        for c, name in enumerate(("velocity_x", "velocity_y", "velocity_z")):
            a = self.u[c].numpy()
            lo = [slice(1, -1)] * 3
            hi = [slice(1, -1)] * 3
            lo[c] = slice(1, -2)
            hi[c] = slice(2, -1)
            out[name] = 0.5 * (a[tuple(lo)] + a[tuple(hi)])
        return out

    def summary(self) -> dict:
        return {"field": self.flow_spec.name, "period": self.flow_spec.period, "dt_limit": self._limit}
