"""Stage pruning (issue 5 item 10): a scene without gas allocates no VOF array and launches no
VOF, smoothing or surface-tension kernel; sigma = 0 launches no surface-tension kernel.

Counted, not grepped: every ``wp.launch`` is recorded with the module that defines the
kernel's function (``warpvofdp.kernels.vof`` for the VOF kernels, ``warpvofdp.kernels.smoothing``
for smoothing, curvature and the surface force), and every Warp array constructed (the
``wp.array`` constructor, through which ``wp.zeros``, ``wp.full``, ``wp.clone``... all go)
with the first module outside Warp on the call stack (``warpvofdp.stages.vof``,
``warpvofdp.stages.surface_tension``).  Each test also
runs the counted scene's positive control, so a counter that saw nothing cannot pass.
"""
import sys

import pytest
import warp as wp

from warpvofdp.scene import Boundaries, Domain, FreeSlip, Fluid, OutputControl, Scene, TimeControl
from warpvofdp.scene.shapes import Sphere
from warpvofdp.simulation import Simulation

VOF_KERNELS, SURFACE_KERNELS = "warpvofdp.kernels.vof", "warpvofdp.kernels.smoothing"
VOF_HOST, SURFACE_HOST = "warpvofdp.stages.vof", "warpvofdp.stages.surface_tension"


@pytest.fixture
def counted(monkeypatch):
    """(launches, allocations): lists of module names, filled while the test runs."""
    launches, allocations = [], []
    real_launch = wp.launch

    def launch(kernel, *args, **kwargs):
        launches.append(kernel.func.__module__)
        return real_launch(kernel, *args, **kwargs)

    monkeypatch.setattr(wp, "launch", launch)
    real_init = wp.array.__init__

    def init(self, *args, **kwargs):
        frame = sys._getframe(1)
        while frame is not None and frame.f_globals.get("__name__", "").split(".")[0] == "warp":
            frame = frame.f_back
        allocations.append(frame.f_globals.get("__name__", "?") if frame is not None else "?")
        real_init(self, *args, **kwargs)

    monkeypatch.setattr(wp.array, "__init__", init)
    return launches, allocations


def box_scene(gas: bool, sigma: float = 0.0) -> Scene:
    """A closed free-slip box of liquid under gravity, with or without a bubble (dx = 1 mm)."""
    kw = dict(gas=Fluid(10.0, 1e-3), surface_tension=sigma, interface=(Sphere((4e-3, 4e-3, 4e-3), 2e-3),)) \
        if gas else {}
    return Scene(name="box", domain=Domain((8e-3, 8e-3, 8e-3), (8, 8, 8)), liquid=Fluid(1000.0, 0.1),
                 boundaries=Boundaries(*(FreeSlip() for _ in range(6))), gravity=(0.0, 0.0, -9.81),
                 time=TimeControl(end_time=1.0, dt=1e-4), output=OutputControl(sync_interval=2), **kw)


def run_steps(scene: Scene, steps: int = 3) -> Simulation:
    """Build and step eagerly (every launch goes through wp.launch), then one sync."""
    sim = Simulation(scene, "cpu", use_graph=False)
    sim.advance(steps)
    sim.read_diagnostics()
    sim.stage_tables(0.0, steps)
    return sim


def test_no_gas_allocates_and_launches_no_vof_or_surface_kernel(counted):
    launches, allocations = counted
    sim = run_steps(box_scene(gas=False))
    assert [s.name for s in sim.stages] == ["flow"]
    assert launches and allocations  # the counters saw the flow stage
    assert VOF_KERNELS not in launches and SURFACE_KERNELS not in launches
    assert VOF_HOST not in allocations and SURFACE_HOST not in allocations
    # positive control: the same counters see the VOF and surface-tension stages with a gas and sigma > 0
    launches.clear()
    allocations.clear()
    run_steps(box_scene(gas=True, sigma=0.07))
    assert VOF_KERNELS in launches and SURFACE_KERNELS in launches
    assert VOF_HOST in allocations and SURFACE_HOST in allocations


def test_zero_surface_tension_launches_no_surface_kernel(counted):
    launches, allocations = counted
    sim = run_steps(box_scene(gas=True, sigma=0.0))
    assert [s.name for s in sim.stages] == ["vof", "flow"]
    assert VOF_KERNELS in launches and VOF_HOST in allocations
    assert SURFACE_KERNELS not in launches and SURFACE_HOST not in allocations
    assert sim.stage("flow").face_force is None  # nothing asked for a face force: the predictor compiles it out
