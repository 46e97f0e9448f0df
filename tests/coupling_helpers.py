"""A minimal particle stage for the coupling tests: straight-line motion, no collisions.

It carries the arrays the coupling stage reads (x, v, radius, inv_mass, count) and its
``velocity_update`` hook, like :class:`warpvofdp.stages.particles.ParticleStage`, so that the
coupling can be tested without the collision machinery.
"""
from types import SimpleNamespace
import numpy as np
import warp as wp
from warpvofdp.stages.coupling import CouplingStage
from warpvofdp.scene.coupling import Coupling
from warpvofdp.stages.flow import FlowStage
from warpvofdp.simulation import Simulation

vec3d = wp.types.vector(3, wp.float64)


@wp.kernel
def _free_flight(x: wp.array(dtype=vec3d), v: wp.array(dtype=vec3d), dt32: wp.array(dtype=wp.float32),
                 dt64: wp.array(dtype=wp.float64), use64: int):
    q = wp.tid()
    dt = wp.float64(0.0)
    if use64 == 1:
        dt = dt64[0]
    else:
        dt = wp.float64(dt32[0])
    x[q] = x[q] + dt * v[q]


class FreeParticles:
    """x, v, radius, inv_mass like the particle stage; moves on straight lines."""
    name = "particles"

    def __init__(self, sim, position, velocity, diameter, density, fixed):
        d = np.asarray(diameter, float)
        mass = density * np.pi / 6 * d**3
        fixed = np.asarray(fixed, bool)
        self.sim = sim
        self.count = len(d)
        dev = sim.device
        self.x = wp.array(np.asarray(position, float), dtype=vec3d, device=dev)
        self.v = wp.array(np.asarray(velocity, float), dtype=vec3d, device=dev)
        self.radius = wp.array(d / 2, dtype=wp.float64, device=dev)
        self.inv_mass = wp.array(np.where(fixed, 0.0, 1.0 / mass), dtype=wp.float64, device=dev)
        self.any_moving = bool((~fixed).any())
        self.velocity_update = lambda: None
        self._dummy32 = wp.zeros(1, dtype=wp.float32, device=dev)
        self._dummy64 = wp.zeros(1, dtype=wp.float64, device=dev)

    def step(self):
        if not self.any_moving:
            return   # like the particle stage: fixed particles only, nothing to do
        self.velocity_update()
        if self.count:
            use64 = int(self.sim.real == wp.float64)
            wp.launch(_free_flight, dim=self.count,
                      inputs=[self.x, self.v, self._dummy32 if use64 else self.sim.dt,
                              self.sim.dt if use64 else self._dummy64, use64], device=self.sim.device)


FORCES = SimpleNamespace(drag="ergun_wen_yu", lift_coefficient=0.5, virtual_mass_coefficient=0.5,
                         pressure_gradient=True)


class WithParticles(Simulation):
    """A simulation of ``scene`` (without scene particles) with the particles ``particles``
    (keyword arguments of :class:`FreeParticles`) coupled through :class:`CouplingStage`."""

    def __init__(self, scene, particles: dict, options=Coupling(), forces=FORCES, move=True, device="cpu",
                 use_graph=True):
        self._pdata, self._options, self._forces = particles, options, forces
        super().__init__(scene, device, use_graph=use_graph)

    def _build_stages(self):
        self.flow = FlowStage(self.scene, self.grid, self.real, self.device, self.dt,
                              liquid_fraction=self._options.two_way)
        self.velocity = self.flow
        self.particles = FreeParticles(self, **self._pdata)
        self.coupling = CouplingStage(self, self.particles, self._forces, self._options)
        return [self.particles, self.coupling, self.flow]
