"""Scene data of a prescribed flow: a named analytic velocity field in place of the Navier-Stokes solve.

A scene with ``prescribed_flow = PrescribedFlow(...)`` builds no flow stage; the
:class:`warpvofdp.stages.prescribed.PrescribedFlowStage` writes the face velocities
every step.  This module holds the data, its speed bounds and its validation only.

Fields (:mod:`warpvofdp.kernels.prescribed` gives the formulas):

- ``enright_deformation``: the LeVeque/Enright 3-D deformation field on the domain mapped
  to the unit cube, time factor cos(pi t / period); exact face means, discretely
  divergence-free to round-off.  Speeds at most (2 Lx, Ly, Lz) per second.
- ``uniform``: the constant ``velocity`` [m/s], or with ``reverse`` the velocity times
  cos(pi t / period): the displacement over one period is zero (there and back).

The prescribed field is imposed on every face, boundary faces included; the boundary
kinds of the scene only set the ghost values of F (zero gradient, or an inflow's liquid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from warpvofdp.scene.checks import SceneError

FIELDS = ("enright_deformation", "uniform")


@dataclass(frozen=True)
class PrescribedFlow:
    """``name`` one of :data:`FIELDS`; ``period`` T [s] of the time factor cos(pi t / T)
    (Enright's field always carries it; ``uniform`` only with ``reverse``); ``velocity``
    [m/s] of the uniform field."""

    name: Literal["enright_deformation", "uniform"]
    period: float = 3.0
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    reverse: bool = False

    def max_speeds(self, lengths) -> tuple[float, float, float]:
        """Upper bounds of |u_d| over space and time [m/s]."""
        if self.name == "enright_deformation":
            return (2.0 * lengths[0], float(lengths[1]), float(lengths[2]))
        return tuple(abs(float(v)) for v in self.velocity)


def convective_dt_limit(scene) -> float:
    """cfl / sum_d (max |u_d| / dx_d) [s] for the scene's prescribed flow (inf if at rest)."""
    speeds = scene.prescribed_flow.max_speeds(scene.domain.lengths)
    rate = sum(s / d for s, d in zip(speeds, scene.spacing()))
    return scene.time.cfl / rate if rate > 0 else math.inf


def validate_prescribed_flow(scene) -> None:
    pf = scene.prescribed_flow
    if not isinstance(pf, PrescribedFlow):
        raise SceneError("prescribed_flow", f"must be a PrescribedFlow (got {type(pf).__name__})")
    if pf.name not in FIELDS:
        raise SceneError("prescribed_flow.name", f"must be one of {', '.join(FIELDS)} (got {pf.name!r})")
    if not (isinstance(pf.period, (int, float)) and math.isfinite(pf.period) and pf.period > 0):
        raise SceneError("prescribed_flow.period", f"must be a positive number of seconds (got {pf.period!r})")
    try:
        vel = tuple(float(x) for x in pf.velocity)
    except (TypeError, ValueError):
        raise SceneError("prescribed_flow.velocity", f"must be a 3-vector (got {pf.velocity!r})") from None
    if len(vel) != 3 or not all(math.isfinite(x) for x in vel):
        raise SceneError("prescribed_flow.velocity", f"must be a finite 3-vector (got {pf.velocity!r})")
    if pf.reverse and pf.name != "uniform":
        raise SceneError("prescribed_flow.reverse", "only the uniform field has a reverse option")
    dt = scene.time.dt
    if dt is not None and dt > convective_dt_limit(scene) * (1 + 1e-12):
        raise SceneError("time.dt", f"{dt:.4g} s exceeds the convective limit {convective_dt_limit(scene):.4g} s "
                                    f"of the prescribed flow (cfl {scene.time.cfl} / sum_d max|u_d|/dx_d)")
