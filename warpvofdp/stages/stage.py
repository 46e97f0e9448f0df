"""The stage protocol: what the solver expects of one physics step.

A stage is any object with the members below; only ``name`` and ``step``
are required (the solver checks the others with ``hasattr``).  Stages are
built by :class:`warpvofdp.solver.Simulation` from the scene, as
``Stage(sim)``, after the flow stage exists, and run each step in the
paper's order: [prescribed flow] -> [VOF] -> [particles] -> [flow].

``name: str``
    Unique; used for the summary entry and in log lines.
``step() -> None``
    Launches only: no host sync, no allocation (the step is captured once in
    a CUDA graph, or Warp's CPU API capture, and replayed).  Reads the
    current dt from ``sim.dt`` (one-element device array [s]) and the time at
    the start of the step from ``sim.time`` (float64, one element [s]).
``diagnostic_names: tuple[str, ...]``
    Per-step diagnostics columns the stage adds to ``/diagnostics``.
``record(rows, row, column) -> None``
    Launches a kernel writing this step's values of ``diagnostic_names`` into
    ``rows[row[0] - 1, column + j]`` (``rows`` float64 2-D, ``row`` int32, the
    solver's core record kernel has already advanced ``row[0]``).
``fields() -> dict[str, ndarray]``
    Host copies of cell-centred fields, each (nx, ny, nz), for snapshots.
``dt_limit() -> float``
    A constant time-step limit [s] (``math.inf`` if none): it joins ``dt_max``
    of the device-side step choice.  The matching refusal of a fixed dt over
    it belongs in the scene validation.
``on_sync(time, step) -> dict[str, dict[str, ndarray]]``
    Host side, at each diagnostics sync (may sync the device): named tables of
    rows, appended to ``/<table>/<column>`` of the HDF5 file.
``on_output(time, step, writer, rerun) -> None``
    At field-output times: snapshots of the stage's own data
    (``writer.write_group``), Rerun entities (``rerun`` may be None).
``summary() -> dict``
    Run-level figures for ``summary.json`` (``stages.<name>``).

Coupling through the flow stage (``sim.flow``, None without a flow solve):
``flow.rho``, ``flow.mu`` (cell-centred, ghosted) are written by the stages
that own the material properties, which then call ``flow.properties_changed()``;
``flow.request_face_force()`` (in the stage's constructor) allocates
``flow.face_force`` = [fx, fy, fz] [N/m^3], zeroed by the solver at the start
of each step, which stages add into and the predictor applies.  The face
velocities are ``sim.velocity.u`` (the flow stage, a prescribed-flow stage,
or None without a fluid), with their unknown boxes ``sim.velocity.boxes``.
"""
