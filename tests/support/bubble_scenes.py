"""Small bubble scenes for the tests, and a runner that keeps what each sync saw."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from warpvofdp.scene import Boundaries, Domain, FreeSlip, Fluid, OutputControl, Scene, TimeControl, Wall
from warpvofdp.scene.shapes import HalfSpace, Sphere
from warpvofdp.simulation import Simulation

G = 9.81
WATER, AIR = Fluid(1000.0, 1e-3), Fluid(1.0, 1.8e-5)      # density ratio 1000, viscosity ratio 56
SIGMA_WATER = 0.072
PAPER_LIQUID, PAPER_GAS = Fluid(1000.0, 0.1), Fluid(10.0, 1e-3)  # the paper's ratio-100 fluids


def mendelson_velocity(d: float, rho: float = 1000.0, sigma: float = SIGMA_WATER) -> float:
    """Terminal rise velocity [m/s] of an air bubble of diameter d [m] in pure water,
    U = sqrt(2 sigma / (rho d) + g d / 2) (Mendelson 1967, the wave analogy; Clift, Grace &
    Weber 1978 ch. 7 show it follows the pure-water data for d > ~1.3 mm): 0.25 m/s at 3 mm."""
    return math.sqrt(2.0 * sigma / (rho * d) + G * d / 2.0)


def energy_bound(rec: "Record", surface_energy: float) -> np.ndarray:
    """The most kinetic energy [J] the flow may hold at each sync: the potential energy released
    so far plus ``surface_energy``, the most the interfaces can give up.  (In a closed box with
    walls that do no work, d/dt (KE + PE + sigma A) = -dissipation <= 0, and A >= A_min.)"""
    return np.asarray(rec.released) + surface_energy


def inviscid_acceleration(rho_l: float, rho_g: float) -> float:
    """Initial acceleration [m/s^2] of a sphere of rho_g released in rho_l at rest, inviscid
    (added-mass coefficient 1/2): g (rho_l - rho_g) / (rho_g + rho_l / 2).  Drag, history
    forces, confinement (more added mass) and deformation only lower it, so U(t) <= a0 t."""
    return G * (rho_l - rho_g) / (rho_g + 0.5 * rho_l)


def energies(sim: Simulation) -> tuple[float, float]:
    """(kinetic, potential) energy [J] of the flow: sum over the real faces of each component of
    rho_f u^2 / 2 dV (rho_f the mean of the two cells, as the momentum equation's), and
    sum over the cells of rho g z dV (host copies)."""
    grid, flow = sim.grid, sim.stage("flow")
    dV = float(np.prod(grid.spacing))
    rho = flow.rho.numpy().astype(np.float64)
    kinetic = 0.0
    for c in range(3):
        sl = [slice(1, -1)] * 3
        lo, hi = list(sl), list(sl)
        lo[c], hi[c] = slice(0, -1), slice(1, None)
        u = flow.u[c].numpy().astype(np.float64)[tuple(sl)]
        rho_f = 0.5 * (rho[tuple(lo)] + rho[tuple(hi)])
        kinetic += 0.5 * float(np.sum(rho_f * u**2)) * dV
    z = grid.centres(2)[None, None, :]
    g = -sim.scene.gravity[2]
    potential = g * float(np.sum(rho[1:-1, 1:-1, 1:-1] * z)) * dV
    return kinetic, potential


@dataclass
class Record:
    """What the syncs of a run saw: the bubble tables, the diagnostics rows, max|u|, the kinetic
    energy and the potential energy released (PE(0) - PE) per sync [J]."""

    sim: Simulation
    tables: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    umax: list = field(default_factory=list)
    kinetic: list = field(default_factory=list)
    released: list = field(default_factory=list)

    def column(self, name: str) -> np.ndarray:
        return np.concatenate([r[:, self.sim.diagnostic_names.index(name)] for r in self.rows])

    def counts(self) -> np.ndarray:
        return np.array([len(t["id"]) for t in self.tables])

    def largest(self, key: str) -> np.ndarray:
        """``key`` of the largest bubble of each sync."""
        return np.array([t[key][int(np.argmax(t["volume"]))] for t in self.tables])


def run(scene: Scene) -> Record:
    """Run ``scene`` on the CPU (graph replay), keeping every sync's bubbles, max |u| and energies."""
    sim = Simulation(scene, "cpu")
    rec = Record(sim)
    _, potential0 = energies(sim)

    def on_sync(status, rows):
        rec.tables.append(status.tables["bubbles"])
        rec.rows.append(rows)
        rec.umax.append(max(float(np.abs(u.numpy()).max()) for u in sim.stage("flow").u))
        kinetic, potential = energies(sim)
        rec.kinetic.append(kinetic)
        rec.released.append(potential0 - potential)

    sim.run(on_sync=on_sync)
    rec.times = np.array([float(t["time"][0]) if len(t["time"]) else math.nan for t in rec.tables])
    return rec


def air_water_bubble(d=3e-3, res=8, end_time=0.03, dt=None, height=6.0) -> Scene:
    """An air bubble of diameter d [m] in water (density ratio 1000) at rest, res cells per
    diameter, in a free-slip column 3 d wide and ``height`` d tall, released 1 d above the floor;
    adaptive dt (the capillary limit binds at the start) unless ``dt`` is given."""
    W, H = 3 * d, height * d
    n = (3 * res, 3 * res, int(round(height * res)))
    return Scene(name="air_water", domain=Domain((W, W, H), n), liquid=WATER, gas=AIR, surface_tension=SIGMA_WATER,
                 interface=(Sphere((W / 2, W / 2, d), d / 2),), gravity=(0.0, 0.0, -G),
                 boundaries=Boundaries(*(FreeSlip() for _ in range(6))),
                 time=TimeControl(end_time=end_time, dt=dt), output=OutputControl(sync_interval=10))


def bubble_under_a_wall(d=0.01, res=8, end_time=0.15) -> Scene:
    """The paper's fluids (ratio 100), a bubble of d [m] whose top is 0.5 d below a no-slip top
    wall, in a 3 d x 3 d x 2.5 d box (free slip elsewhere)."""
    W, H = 3 * d, 2.5 * d
    n = (3 * res, 3 * res, int(round(2.5 * res)))
    return Scene(name="under_wall", domain=Domain((W, W, H), n), liquid=PAPER_LIQUID, gas=PAPER_GAS,
                 surface_tension=0.1, interface=(Sphere((W / 2, W / 2, H - d), d / 2),), gravity=(0.0, 0.0, -G),
                 boundaries=Boundaries(*(FreeSlip() for _ in range(5)), z_hi=Wall()),
                 time=TimeControl(end_time=end_time), output=OutputControl(sync_interval=10))


def bubble_below_a_free_surface(d=3e-3, res=6, end_time=0.04) -> Scene:
    """Air-water (ratio 1000): a pool 2.5 d deep with air above it (a half-space) and a bubble of
    d [m] released 1 d above the floor, in a closed 3 d x 3 d x 4 d free-slip box."""
    W, H = 3 * d, 4 * d
    n = (3 * res, 3 * res, 4 * res)
    return Scene(name="burst", domain=Domain((W, W, H), n), liquid=WATER, gas=AIR, surface_tension=SIGMA_WATER,
                 interface=(HalfSpace.above(2.5 * d), Sphere((W / 2, W / 2, d), d / 2)), gravity=(0.0, 0.0, -G),
                 boundaries=Boundaries(*(FreeSlip() for _ in range(6))),
                 time=TimeControl(end_time=end_time), output=OutputControl(sync_interval=10))
