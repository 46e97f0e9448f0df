"""The helpers the investigation scripts share: the Poisson system of a simulation, rebuilt in a
chosen precision, with its solvers and its true residual.  Imported by the scripts beside it
(the folder of a script run as ``python benchmarks/investigations/X.py`` is on its path)."""
from __future__ import annotations

import numpy as np
import warp as wp

from warpvofdp.solvers.linear import ConjugateGradient
from warpvofdp.solvers.pressure import PoissonOperator, make_pressure_preconditioner
from warpvofdp.stages.flow import BoundaryData


def interior(a):
    return a[1:-1, 1:-1, 1:-1]


class System:
    """The Poisson operator of ``sim`` in precision ``real`` (rho copied, beta recomputed)."""

    def __init__(self, sim, real):
        flow, dev = sim.stage("flow"), sim.device
        self.real, self.device = real, dev
        self.bc = BoundaryData(sim.scene, sim.grid, real, dev)
        self.rho = wp.array(flow.rho.numpy().astype(np.float64), dtype=real, device=dev)
        self.op = PoissonOperator(sim.grid, self.bc, self.rho, real, dev)
        self.op.update_coefficients()
        self.singular = not sim.scene.boundaries.has_pressure_outlet
        self.lengths = sim.scene.domain.lengths
        self.num = sim.scene.numerics

    def solver(self, name):
        pre = make_pressure_preconditioner(name, self.op, self.lengths, self.singular, self.real, self.device)
        pre.setup()
        return ConjugateGradient(self.op, pre, self.real, self.device, self.num.pressure_rtol,
                                 self.num.pressure_max_iter, singular=self.singular)

    def true_residual(self, b, x):
        """||b - A x|| with x and A x in float64 (this system's A in float64: ``self`` must be
        the float64 system), so that the product itself adds no float32 rounding."""
        Ax = wp.zeros(self.op.shape, dtype=wp.float64, device=self.device)
        xx = wp.array(x.numpy().astype(np.float64), dtype=wp.float64, device=self.device)
        self.op.apply(xx, Ax)
        return float(np.linalg.norm(interior(b) - interior(Ax.numpy())))


def mirror_group_mean(a):
    """Mean of the interior of ``a`` (cells, ghosted) over the square duct's mirror group
    (x -> W - x, y -> W - y, x <-> y): its symmetric part; the ghosts are copied unchanged."""
    out = a.astype(np.float64)
    s = interior(out)
    s = 0.5 * (s + s[::-1])
    s = 0.5 * (s + s[:, ::-1])
    out[1:-1, 1:-1, 1:-1] = 0.5 * (s + s.transpose(1, 0, 2))
    return out


def asymmetry(b):
    """||b - M b|| / (2 ||b||) over the interior for M = x-mirror, y-mirror, transpose."""
    s = interior(b).astype(np.float64)
    n = 2.0 * np.linalg.norm(s)
    return tuple(float(np.linalg.norm(s - m) / n) for m in (s[::-1], s[:, ::-1], s.transpose(1, 0, 2)))


def count(system, cg, b):
    """PCG iterations of ``cg`` on ``A x = b`` (host array, ghosted) from x = 0."""
    wp.copy(cg.residual, wp.array(b, dtype=system.real, device=system.device))
    x = wp.zeros(system.op.shape, dtype=system.real, device=system.device)
    cg.solve(x)
    return cg.result()[0]
