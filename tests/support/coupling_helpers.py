"""A minimal particle stage for the coupling tests: straight-line motion, no collisions.

It carries the arrays the coupling stage reads (x, v, radius, inv_mass, count) and its
``fluid_forces``, like :class:`warpvofdp.stages.particles.ParticleStage`, so that the
coupling can be tested without the collision machinery.
"""
from types import SimpleNamespace
import numpy as np
import warp as wp
from warpvofdp.stages.coupling import CouplingStage, FluidForces
from warpvofdp.stages.stage import Stage
from warpvofdp.stages.table import StageKind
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


class FreeParticles(Stage):
    """x, v, radius, inv_mass like the particle stage; moves on straight lines.  A subclass sets
    ``data`` (position, velocity, diameter, density, fixed), ``forces`` and ``options``."""

    name = "particles"
    data: dict = {}
    forces = options = None

    def __init__(self, context, flow):
        super().__init__(context)
        data = self.data
        d = np.asarray(data["diameter"], float)
        mass = data["density"] * np.pi / 6 * d**3
        fixed = np.asarray(data["fixed"], bool)
        self.count = len(d)
        dev = context.device
        self.x = wp.array(np.asarray(data["position"], float), dtype=vec3d, device=dev)
        self.v = wp.array(np.asarray(data["velocity"], float), dtype=vec3d, device=dev)
        self.radius = wp.array(d / 2, dtype=wp.float64, device=dev)
        self.inv_mass = wp.array(np.where(fixed, 0.0, 1.0 / mass), dtype=wp.float64, device=dev)
        self.any_moving = bool((~fixed).any())
        self._dummy32 = wp.zeros(1, dtype=wp.float32, device=dev)
        self._dummy64 = wp.zeros(1, dtype=wp.float64, device=dev)
        self.fluid_forces = FluidForces(context, self, flow, self.forces, self.options)

    def step(self):
        # like the particle stage: the fluid forces first; fixed particles only, nothing moves
        self.fluid_forces.update()
        if not self.any_moving:
            return
        if self.count:
            ctx = self.context
            use64 = int(ctx.real == wp.float64)
            wp.launch(_free_flight, dim=self.count,
                      inputs=[self.x, self.v, self._dummy32 if use64 else ctx.dt, ctx.dt if use64 else self._dummy64,
                              use64], device=ctx.device)


FORCES = SimpleNamespace(drag="ergun_wen_yu", lift_coefficient=0.5, virtual_mass_coefficient=0.5,
                         pressure_gradient=True)


class WithParticles(Simulation):
    """A simulation of ``scene`` (without scene particles) with the particles ``particles``
    (keyword arguments of :class:`FreeParticles`) coupled through :class:`CouplingStage`;
    ``self.particles``, ``self.coupling`` are those stages."""

    def __init__(self, scene, particles: dict, options=Coupling(), forces=FORCES, device="cpu", use_graph=True):
        free = type("Free", (FreeParticles,), {"data": particles, "forces": forces, "options": options})
        flow = type("Flow", (FlowStage,), {"carries_liquid_fraction": options.two_way})
        kinds = [StageKind("particles", free, needs=("flow",)),
                 StageKind("coupling", CouplingStage, needs=("particles", "flow")), StageKind("flow", flow)]
        super().__init__(scene, device, use_graph=use_graph, stages=kinds)
        self.particles, self.coupling = self.stage("particles"), self.stage("coupling")
