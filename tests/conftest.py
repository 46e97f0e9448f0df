"""The test suite, on the CPU device, grouped by subsystem:

``scene/``      scene data: validation, shapes, particle sets, command-line overrides
``flow/``       the flow stage: kernels against NumPy, analytic flows, Poisson and multigrid, the loop
``interface/``  VOF geometry and advection, bubbles, surface tension, prescribed flows
``bubbles/``    rising bubbles against references, extreme cases, bubbles in a suspension
``particles/``  collisions, particle forces and coupling, the mapping filter, the drift zone
``drivers/``    command line, output files, study, paper report, every case and benchmark smoke-run
``structure/``  the stage protocol, the pruning of unused physics, the layer contracts

``support/`` holds the helpers several folders share; this file (pytest imports it first and
puts its folder on ``sys.path``) makes them importable as ``support.<module>``.  Tests run from
the repository root (case files are opened as ``cases/<name>.py``).
"""
