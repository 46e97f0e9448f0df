"""The ordered table of stage kinds: which stages a scene gets, in step order, and what each needs.

One time step runs the stages in this table's order (the paper's: interface, its
surface force, particles and their coupling, then the liquid's momentum and
pressure).  Each entry says when a scene wants the stage (``wanted(scene)``) and
which other stages it is built with (``needs``: passed to its constructor by name,
``None`` where the scene has no such stage).  Building resolves ``needs`` first, so
the flow stage, which runs last, is built before the stages that write into it.

A new physics is one new entry here and one module under :mod:`warpvofdp.stages`;
its module is imported only when a scene wants it.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class StageKind:
    """``name`` of the stage it builds; ``factory`` as ``"module:Class"`` under
    :mod:`warpvofdp.stages` (or a class, e.g. a test's own stage); ``wanted(scene) -> bool``;
    ``needs`` the names of the stages passed to the constructor; ``words_per_cell`` and
    ``bytes_per_particle`` bound the device memory the stage allocates (field-precision words
    per ghosted cell, bytes per particle: upper bounds of what the CPU build allocates,
    checked by a test), for the estimate made before anything is allocated."""

    name: str
    factory: str | type
    wanted: Callable[[object], bool] = lambda scene: True
    needs: tuple[str, ...] = ()
    words_per_cell: int = 0
    bytes_per_particle: int = 0

    def load(self) -> type:
        """The stage class (its module imported now)."""
        if not isinstance(self.factory, str):
            return self.factory
        module, _, cls = self.factory.partition(":")
        return getattr(importlib.import_module(f"warpvofdp.stages.{module}"), cls)


def _particles_in_fluid(scene) -> bool:
    return scene.particles is not None and scene.has_flow_solve


STAGE_KINDS: tuple[StageKind, ...] = (
    StageKind("prescribed_flow", "prescribed:PrescribedFlowStage", lambda s: s.prescribed_flow is not None,
              words_per_cell=12),
    StageKind("vof", "vof:VOFStage", lambda s: s.gas is not None, needs=("prescribed_flow", "flow"),
              words_per_cell=24),
    StageKind("surface_tension", "surface_tension:SurfaceTension",
              lambda s: s.gas is not None and s.surface_tension > 0.0 and s.has_flow_solve, needs=("vof", "flow"),
              words_per_cell=8),
    StageKind("particles", "particles:ParticleStage", lambda s: s.particles is not None, needs=("flow",),
              bytes_per_particle=512),
    StageKind("coupling", "coupling:CouplingStage", _particles_in_fluid, needs=("particles", "flow"),
              words_per_cell=12),
    StageKind("drift", "drift:DriftStage",
              lambda s: s.particles is not None and s.particles.drift_zone is not None, needs=("particles",)),
    StageKind("flow", "flow:FlowStage", lambda s: s.has_flow_solve, words_per_cell=64),
)


def estimate_device_bytes(scene, kinds: list[StageKind] | None = None) -> int:
    """An upper bound of the device memory [bytes] the stages of ``scene`` allocate, from the
    table's per-cell and per-particle figures and the particles' hash grid; computed from the
    scene alone (nothing allocated on the device)."""
    kinds = kinds_for(scene) if kinds is None else kinds
    itemsize = 4 if scene.numerics.precision == "float32" else 8
    ghosted = 1
    for n in scene.domain.cells:
        ghosted *= n + 2
    total = ghosted * itemsize * sum(k.words_per_cell for k in kinds)
    if scene.particles is not None:
        count = scene.particles.count
        total += count * sum(k.bytes_per_particle for k in kinds) + 8 * 128 ** 3   # + the hash grid's cells
    return total


def kinds_for(scene, kinds: tuple[StageKind, ...] = STAGE_KINDS) -> list[StageKind]:
    """The entries of ``kinds`` that ``scene`` wants, in step order."""
    return [k for k in kinds if k.wanted(scene)]


def with_stage(scene, kind: StageKind, before: str | None = "flow") -> list[StageKind]:
    """The kinds ``scene`` wants with ``kind`` added, in step order just before the stage
    ``before`` (appended when the scene has none): a user's own stage in a run, as
    ``Simulation(scene, device, stages=with_stage(scene, kind))``."""
    kinds = kinds_for(scene)
    names = [k.name for k in kinds]
    kinds.insert(names.index(before) if before in names else len(kinds), kind)
    return kinds


def build_stages(context, kinds: list[StageKind]) -> list:
    """Construct ``kinds`` (in step order) with their needs resolved; returns the stages in step order."""
    by_name = {k.name: k for k in kinds}
    if len(by_name) != len(kinds):
        raise ValueError(f"stage names must be unique, got {[k.name for k in kinds]}")
    built: dict[str, object] = {}

    def build(kind: StageKind, chain: tuple[str, ...]) -> object:
        if kind.name in built:
            return built[kind.name]
        if kind.name in chain:
            raise ValueError(f"stage needs form a circle: {' -> '.join(chain + (kind.name,))}")
        needed = {n: (build(by_name[n], chain + (kind.name,)) if n in by_name else None) for n in kind.needs}
        built[kind.name] = kind.load()(context, **needed)
        return built[kind.name]

    for kind in kinds:
        build(kind, ())
    return [built[k.name] for k in kinds]
