"""Every benchmark script answers ``--help``: it imports, parses its arguments first, and exits 0.

The scripts under ``benchmarks/`` (and ``benchmarks/investigations/``) are not run by CI: they
take minutes to hours, most of them on a GPU.  So nothing else notices when a refactoring of the
package breaks their imports, or when one patches ``sys.path`` to find the package or a test
helper instead of using the installed one.  This smoke test runs ``python <script> --help`` from
the repository root for each script, in a fresh interpreter (``sys.executable``: the installed
package, no ``sys.path`` help from pytest), and checks that it prints its usage and exits 0
without compiling a kernel or starting a simulation: each script must parse its arguments before
any heavy work.  It also checks that no script patches ``sys.path``.
"""
from __future__ import annotations

import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
BENCHMARKS = ROOT / "benchmarks"
# a module whose name starts with "_" is a helper the scripts beside it import, not a script
SCRIPTS = sorted(p for p in BENCHMARKS.rglob("*.py")
                 if "results" not in p.relative_to(BENCHMARKS).parts and not p.name.startswith("_"))


def _id(path: pathlib.Path) -> str:
    return path.relative_to(BENCHMARKS).as_posix()


def test_benchmarks_found():
    assert SCRIPTS, f"no scripts under {BENCHMARKS}"


@pytest.mark.parametrize("script", SCRIPTS, ids=_id)
def test_help_exits_zero(script: pathlib.Path):
    proc = subprocess.run([sys.executable, str(script.relative_to(ROOT)), "--help"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{_id(script)} --help exited {proc.returncode}:\n{output}"
    assert "usage" in proc.stdout.lower(), f"{_id(script)} --help printed no usage:\n{output}"
    # Warp prints a line per module it loads ("Module ... load on device ... took ...") unless quiet
    assert "load on device" not in output, f"{_id(script)} --help loaded (compiled) kernels:\n{output}"


@pytest.mark.parametrize("script", SCRIPTS, ids=_id)
def test_no_sys_path_patching(script: pathlib.Path):
    text = script.read_text()
    for call in ("sys.path.insert", "sys.path.append"):
        assert call not in text, f"{_id(script)} patches sys.path ({call}): import the installed warpvofdp instead"
