"""Stages: one physics step each (flow, VOF, surface tension, particles, coupling, drift, prescribed flow).

:mod:`~warpvofdp.stages.stage` is the protocol (the base class every stage derives from),
:mod:`~warpvofdp.stages.table` the ordered table of stage kinds the simulation assembles from.
"""
