"""The drift stage: the drift volume X_d of eq 22, counted on the device every step.

Built by the solver after the particle stage when the particle set has a
``drift_zone`` (:class:`warpvofdp.scene.drift.DriftZone`).  It moves nothing (``step``
is empty); each step's ``record`` counts the particles above the zone's ``top`` (one
grid-stride pass, a few float64 atomics) and writes two diagnostics columns:

``drift_particles``  N_d, the particles above the initial top of the suspension;
``drift_volume``     X_d = N_d V_s / (N_p V_b) (eq 22).

At each sync the last values join :attr:`DriftStage.history` (time, step, N_d, X_d: the
per-sync series for the case's metrics; the per-step one is ``/diagnostics``).  The
particle stage colours the drift zone's particles apart in its Rerun cloud.
"""
from __future__ import annotations

import numpy as np
import warp as wp

from warpvofdp.kernels.drift import drift_kernels
from warpvofdp.stages.stage import RerunLayout, Stage, StageContext


class DriftStage(Stage):
    """N_d and X_d of the particle stage ``particles`` (its device positions ``x``, vec3 float64)."""

    name = "drift"
    diagnostic_names = ("drift_particles", "drift_volume")

    def __init__(self, context: StageContext, particles):
        super().__init__(context)
        zone = context.scene.particles.drift_zone
        self.zone, self.particles, self.device = zone, particles, context.device
        self.count = int(particles.count)
        self.scale = zone.scale(self.count)
        self.threads = 1 if wp.get_device(self.device).is_cpu else int(max(1, min(self.count, 1 << 14)))
        with wp.ScopedDevice(self.device):
            self.acc = wp.zeros(1, dtype=wp.float64)
            self.last = wp.zeros(2, dtype=wp.float64)
        self._count, self._write = drift_kernels()
        # the series starts at t = 0 from the initial positions (host copies of the scene's)
        n0 = float(np.count_nonzero(zone.contains(context.scene.particles.arrays().positions))) if self.count else 0.0
        self.history: list[dict[str, float]] = [{"time": 0.0, "step": 0.0, "drift_particles": n0,
                                                 "drift_volume": n0 * self.scale}]

    def record(self, rows, row, column: int) -> None:
        if self.count:
            wp.launch(self._count, dim=self.threads,
                      inputs=[self.threads, self.particles.x, int(self.zone.axis), float(self.zone.top), self.acc],
                      device=self.device)
        wp.launch(self._write, dim=1, inputs=[self.acc, float(self.scale), rows, row, column, self.last],
                  device=self.device)

    def on_sync(self, time: float, step: int) -> dict:
        n, x = (float(v) for v in self.last.numpy())
        self.history.append({"time": float(time), "step": float(step), "drift_particles": n, "drift_volume": x})
        return {}

    def rerun_layout(self) -> RerunLayout:
        return RerunLayout(series=[("/diagnostics/drift_volume", "drift volume X_d [-]")])

    def checkpoint_arrays(self) -> dict:
        """The last step's N_d and X_d."""
        return {"last": self.last}

    def checkpoint_host(self) -> dict:
        return {"history": self.history}

    def restore_host(self, host: dict) -> None:
        self.history = [dict(row) for row in host["history"]]

    def summary(self) -> dict:
        n, x = (float(v) for v in self.last.numpy())
        z = self.zone
        return {"top": z.top, "suspension_volume": z.suspension_volume, "bubble_volume": z.bubble_volume,
                "particles": self.count, "drift_particles": n, "drift_volume": x}
