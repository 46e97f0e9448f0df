"""The package's structure: the import-linter contracts of pyproject.toml (the layers, a scene
free of Warp), no import circle anywhere in the host package, and device code that imports
nothing of the host side.  A structural defect fails here, not in review."""
import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_import_linter_contracts_are_kept():
    pytest.importorskip("importlinter")
    r = subprocess.run([sys.executable, "-c", "import sys; from importlinter.cli import lint_imports_command; "
                        "sys.exit(lint_imports_command())", str(ROOT / "pyproject.toml")],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert "0 broken" in r.stdout


def test_no_import_circles_in_the_package():
    """For every direct import A -> B inside warpvofdp, no chain leads from B back to A
    (lazy imports inside functions count: a circle there is still a circle)."""
    grimp = pytest.importorskip("grimp")
    graph = grimp.build_graph("warpvofdp")
    circles = []
    for a in sorted(graph.modules):
        for b in sorted(graph.find_modules_directly_imported_by(a)):
            chain = graph.find_shortest_chain(importer=b, imported=a)
            if chain:
                circles.append(" -> ".join((a,) + tuple(chain)))
    assert not circles, "import circles:\n" + "\n".join(circles)


def test_kernels_import_only_warp_numpy_and_each_other():
    """kernels/ is device code: Warp, NumPy, the standard library's small helpers and its own
    modules, never the host package (which would make a layer circle once installed)."""
    allowed = {"warp", "numpy", "functools", "math", "typing", "__future__"}
    bad = []
    for path in sorted((ROOT / "kernels").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [] if node.level > 0 else [(node.module or "").split(".")[0]]
            else:
                continue
            bad += [f"{path.name}: {n}" for n in names if n not in allowed]
    assert not bad, bad
