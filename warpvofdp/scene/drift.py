"""Scene data of the drift-zone diagnostic: the paper's eq 22 for a suspension under rising bubbles.

Plain data (no Warp), carried by the particle set of the scene
(``ParticleSet.drift_zone``, :mod:`warpvofdp.scene.particles`) and read by the drift stage
(:mod:`warpvofdp.stages.drift`).  Deen et al., "Single gas bubbles": "All particles which are
present above the initial (horizontal) interface of the suspension were assigned to the
drift zone and from this number of particles N_d the equivalent volume of the initially
uniform suspension was calculated.  This volume was finally divided by the bubble volume
V_b", eq 22:

    X_d = N_d V_s / (N_p V_b),

V_s the initial volume of the suspension, N_p the number of particles.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from warpvofdp.scene.checks import SceneError


@dataclass(frozen=True)
class DriftZone:
    """The drift zone of eq 22: particles whose centre lies above ``top`` [m] (the initial top
    of the suspension, along ``axis``, 2 = z, against gravity), ``suspension_volume`` V_s
    [m^3] and ``bubble_volume`` V_b [m^3].  N_p is the number of particles of the set."""

    top: float
    suspension_volume: float
    bubble_volume: float
    axis: int = 2

    def validate(self, prefix: str) -> None:
        for name in ("top", "suspension_volume", "bubble_volume"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise SceneError(f"{prefix}.{name}", f"must be a finite number (got {v!r})")
        for name in ("suspension_volume", "bubble_volume"):
            if not getattr(self, name) > 0:
                raise SceneError(f"{prefix}.{name}", f"must be positive (got {getattr(self, name)!r})")
        if self.axis not in (0, 1, 2):
            raise SceneError(f"{prefix}.axis", f"must be 0, 1 or 2 (got {self.axis!r})")

    def contains(self, positions):
        """Mask of the drift zone's particles among ``positions`` (n, 3) [m] (host arrays)."""
        return positions[:, self.axis] > self.top

    def scale(self, count: int) -> float:
        """X_d per drift particle, V_s / (N_p V_b) [-] (0 without particles)."""
        return self.suspension_volume / (count * self.bubble_volume) if count > 0 else 0.0
