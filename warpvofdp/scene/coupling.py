"""Scene data of the particle-liquid coupling: which fluid forces act and how they feed back.

Plain data (no Warp), carried by the particle set of the scene
(:mod:`warpvofdp.scene.particles`) and read by :mod:`warpvofdp.stages.coupling`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from warpvofdp.scene.checks import SceneError


@dataclass(frozen=True)
class Coupling:
    """How the particles feed back on the liquid (eqs 1-2).

    (The coefficients of the fluid forces on the particles, eq 6, are the
    particle set's ``forces``.)  ``two_way``: the particles' volume enters the liquid fraction eps_f of
    the flow and their reaction forces the momentum equation; False gives
    one-way coupling (the liquid does not see the particles; eps_f = 1 at the
    particles), for verification.  ``eps_floor`` [-]: the smallest liquid
    fraction the mapping may produce (cells below it are set to it and
    counted, diagnostic ``eps_floor_cells``: the particle volume there is then
    not fully seen by the liquid).  ``mapping_filter_width`` [m]: 0 (the default)
    maps particle volume and force with the paper's trilinear weights alone; a
    width delta_f > 0 filters the mapped solids fraction 1 - eps (before the
    floor), the reaction force and the faces' drag coefficients with a Gaussian of
    full width at half maximum delta_f for the whole mapping kernel (trilinear
    weights included; Capecelatro & Desjardins 2013), applied as explicit
    diffusion sweeps that conserve the mapped volume and force
    (:mod:`warpvofdp.stages.mapping_filter`); typically a few particle diameters.  A
    width not above the cell size filters nothing.
    """

    two_way: bool = True
    eps_floor: float = 0.1
    mapping_filter_width: float = 0.0

    def validate(self, prefix: str) -> None:
        if not isinstance(self.two_way, bool):
            raise SceneError(f"{prefix}.two_way", f"must be True or False (got {self.two_way!r})")
        if not (isinstance(self.eps_floor, (int, float)) and 0.0 < self.eps_floor < 1.0):
            raise SceneError(f"{prefix}.eps_floor", f"must lie in (0, 1) (got {self.eps_floor!r})")
        w = self.mapping_filter_width
        if isinstance(w, bool) or not (isinstance(w, (int, float)) and math.isfinite(w) and w >= 0.0):
            raise SceneError(f"{prefix}.mapping_filter_width",
                             f"must be a finite length >= 0 [m], 0 for no filter (got {w!r})")


def two_way_coupled(scene) -> bool:
    """True when the particles feed back on a solved flow (eps_f and F_f->s in eqs 1-2)."""
    return scene.particles is not None and scene.has_flow_solve and scene.particles.coupling.two_way
