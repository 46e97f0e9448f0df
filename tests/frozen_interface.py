"""A frozen interface for the surface-tension tests: a fixed liquid fraction F, the material
properties from it (eqs 4-5), and the surface force each step, in front of the flow stage.

It stands in for the VOF stage where a test wants the surface force and the flow solver
without interface motion (the Laplace jump of one projection from rest, the planar/slab
equivalence), so that those tests do not depend on the advection.
"""
from __future__ import annotations

import types

import numpy as np
import warp as wp

from warpvofdp.simulation import Simulation
from warpvofdp.scene.surface import SurfaceTensionOptions
from warpvofdp.stages.surface_tension import SurfaceTension


class FrozenInterface:
    """F fixed; rho linear in F (eq 4), mu harmonic in rho/mu (eq 5); the surface force added each step."""

    name = "frozen_interface"

    def __init__(self, sim, fraction: np.ndarray, liquid, gas, sigma: float, options: SurfaceTensionOptions):
        flow, dev = sim.stage("flow"), sim.device
        np_real = np.float32 if sim.real == wp.float32 else np.float64
        self.F = wp.array(fraction.astype(np_real), dtype=sim.real, device=dev)
        rho = fraction * liquid.density + (1.0 - fraction) * gas.density
        mu = rho / (fraction * liquid.density / liquid.viscosity + (1.0 - fraction) * gas.density / gas.viscosity)
        flow.rho.assign(rho.astype(np_real))
        flow.mu.assign(mu.astype(np_real))
        flow.properties_changed()
        scene = types.SimpleNamespace(surface_tension=sigma, surface=options, liquid=liquid, gas=gas,
                                      domain=sim.scene.domain)
        self.surface = SurfaceTension(scene, sim.grid, sim.real, dev, self.F, flow, options)

    def step(self) -> None:
        self.surface.step()

    def dt_limit(self) -> float:
        return self.surface.dt_limit()


class FrozenInterfaceSimulation(Simulation):
    """A single-phase scene's Simulation with a :class:`FrozenInterface` before the flow stage."""

    def __init__(self, scene, fraction, liquid, gas, sigma, options=None, device="cpu", use_graph=True):
        self._frozen_args = (fraction, liquid, gas, sigma, options or SurfaceTensionOptions())
        super().__init__(scene, device, use_graph)

    def _build_stages(self):
        self.frozen = FrozenInterface(self, *self._frozen_args)
        return [self.frozen, self.flow]
