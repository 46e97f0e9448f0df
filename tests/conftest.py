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
import os
import pathlib
import signal
import uuid

import pytest

#: every process the suite starts inherits this marker, so a process left behind is found
#: however it was started (a wrapper's child outlives the wrapper it was started through)
MARKER = "WARPVOFDP_TEST_SESSION"


def _marked_processes(token: str) -> list[int]:
    found = []
    for entry in pathlib.Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            env = (entry / "environ").read_bytes()
        except OSError:
            continue
        if f"{MARKER}={token}".encode() in env.split(b"\0"):
            found.append(int(entry.name))
    return found


@pytest.fixture(scope="session", autouse=True)
def no_process_left_behind():
    """Fail the session if a process it started (or one of theirs) still runs at its end
    (Linux: read from /proc; elsewhere the check is skipped)."""
    token = uuid.uuid4().hex
    os.environ[MARKER] = token
    yield
    if not pathlib.Path("/proc/self/environ").exists():
        return
    left = _marked_processes(token)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    assert not left, f"the test session left processes running: {left}"
