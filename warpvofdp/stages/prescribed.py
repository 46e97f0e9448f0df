"""The prescribed-flow stage: writes an analytic face velocity field every step.

The stage runs first in every step and writes the face velocities at the middle of
the step from the device time, so the VOF stage (and anything else reading
velocities) sees them as it would the flow stage's.  The field itself is scene data
(:class:`warpvofdp.scene.prescribed.PrescribedFlow`).
"""
from __future__ import annotations

import math

import numpy as np
import warp as wp

from warpvofdp.kernels.prescribed import enright_kernel, scale_kernel, vec3d
from warpvofdp.scene.prescribed import convective_dt_limit


class PrescribedFlowStage:
    """Owns the face velocities ``u = [u, v, w]`` (ghosted face arrays [m/s]) of a scene
    without a flow solve and rewrites them every step; ``boxes`` are the real faces of
    each component (offset, extent) for the solver's reductions."""

    name = "prescribed_flow"

    def __init__(self, sim):
        scene, grid = sim.scene, sim.grid
        self.sim, self.flow_spec = sim, scene.prescribed_flow
        self.device, self.real = sim.device, sim.real
        self.u = [wp.zeros(grid.face_shape(c), dtype=sim.real, device=sim.device) for c in range(3)]
        self.boxes = []
        for c in range(3):
            extent = list(grid.cells)
            extent[c] += 1
            self.boxes.append((wp.vec3i(1, 1, 1), tuple(extent)))
        self._dim = tuple(n + 3 for n in grid.cells)
        self._limit = convective_dt_limit(scene)
        spec = self.flow_spec
        # the field is a fixed pattern (float64) times a factor of time
        self._pattern = [wp.zeros(grid.face_shape(c), dtype=wp.float64, device=sim.device) for c in range(3)]
        if spec.name == "enright_deformation":
            wp.launch(enright_kernel(), dim=self._dim,
                      inputs=[*self._pattern, vec3d(*[1.0 / n for n in grid.cells]), vec3d(*grid.lengths)],
                      device=sim.device)
        else:
            for c in range(3):
                self._pattern[c].fill_(float(spec.velocity[c]))
        periodic = spec.name == "enright_deformation" or bool(spec.reverse)
        self._scale = scale_kernel(sim.real, periodic)
        self._period = float(spec.period)
        # the field at t = 0 (dt is still 0), so that the first step's dt sees it
        self.step()

    def step(self) -> None:
        wp.launch(self._scale, dim=self._dim,
                  inputs=[*self._pattern, *self.u, self._period, self.sim.time, self.sim.dt], device=self.device)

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
