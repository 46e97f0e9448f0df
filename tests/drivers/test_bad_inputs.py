"""Every bad input a user can give the command line: one line on stderr naming what is wrong,
exit code 2, and nothing written (the output folder is not created, or left as it was).
Run, study and paper, through a subprocess as a user runs them."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BUBBLE, DUCT, BOX = "cases/single_bubble.py", "cases/duct_flow.py", "cases/granular_box.py"

BROKEN_CASES = {
    "syntax.py": "PARAMETERS = ()\ndef build(p):\n    return (\n",
    "imports.py": "import no_such_module_here\nPARAMETERS = ()\ndef build(p):\n    pass\n",
    "raises.py": "PARAMETERS = ()\n\ndef build(p):\n    raise ValueError('the width must be even')\n",
    "nobuild.py": "PARAMETERS = ()\n",
}

# (id, arguments with {out} for a fresh folder and {cases} for the broken cases' folder, expected text)
BAD = [
    ("no-such-case", ["cases/nope.py", "--out", "{out}"], "case: no such file"),
    ("not-python", ["README.md", "--out", "{out}"], "not a Python case file"),
    ("syntax-error", ["{cases}/syntax.py", "--out", "{out}"], "syntax.py, line 3: importing it raised SyntaxError"),
    ("import-error", ["{cases}/imports.py", "--out", "{out}"], "ModuleNotFoundError: No module named"),
    ("build-raises", ["{cases}/raises.py", "--out", "{out}"], "raises.py, line 4: build() raised ValueError: the width"),
    ("no-build", ["{cases}/nobuild.py", "--out", "{out}"], "defines no build"),
    ("unknown-parameter", [BUBBLE, "--set", "resolutoin=10", "--out", "{out}"], "resolutoin: unknown parameter"),
    ("parameter-type", [BUBBLE, "--set", "resolution=ten", "--out", "{out}"], "resolution: expected int"),
    ("parameter-range", [BUBBLE, "--set", "resolution=1", "--out", "{out}"], "resolution: must be >= 2"),
    ("unknown-scene-field", [BUBBLE, "--set", "numerics.presure_rtol=1e-8", "--out", "{out}"],
     "valid names in numerics"),
    ("scene-field-value", [BUBBLE, "--set", "numerics.pressure_rtol=2", "--out", "{out}"],
     "numerics.pressure_rtol: must lie in (0, 1)"),
    ("set-twice", [BUBBLE, "--set", "cfl=0.3", "--set", "cfl=0.4", "--out", "{out}"], "cfl: set twice"),
    ("set-without-value", [BUBBLE, "--set", "cfl", "--out", "{out}"], "expected name=value"),
    ("end-time", [BUBBLE, "--end-time", "-1", "--out", "{out}"], "--end-time: must be a positive number"),
    ("device-bogus", [BUBBLE, "--device", "bogus", "--out", "{out}"], "--device: unknown device 'bogus'"),
    ("out-is-a-file", [BUBBLE, "--out", "README.md"], "--out: README.md exists and is not a folder"),
    ("out-dev-null", [BUBBLE, "--out", "/dev/null"], "--out: /dev/null exists and is not a folder"),
    ("out-uncreatable", [BUBBLE, "--out", "/proc/no/such/place"], "--out: cannot create /proc/no/such/place"),
    ("out-empty", [BUBBLE, "--out", ""], "an empty folder name"),
    ("out-holds-a-run", [DUCT, "--out", "{held}"], "holds a run already"),
    ("checkpoint-every", [BUBBLE, "--checkpoint-every", "0", "--out", "{out}"], "--checkpoint-every: must be"),
    ("restart-nothing", ["--restart", "{out}"], "--restart: no checkpoint at"),
    ("no-case", ["--out", "{out}"], "case: give a case file"),
    ("particles-cannot-fit", [BUBBLE, "--set", "particles=10000000", "--set", "resolution=10", "--out", "{out}"],
     "particles would fill"),
    ("memory", [BUBBLE, "--set", "resolution=2000", "--out", "{out}"], "GiB on cpu"),
    ("study-device", ["study", DUCT, "--resolutions", "4", "6", "--device", "bogus", "--out", "{out}"],
     "--device: unknown device"),
    ("study-out-file", ["study", DUCT, "--resolutions", "4", "6", "--out", "README.md"], "not a folder"),
    ("study-no-study-parameter", ["study", BOX, "--resolutions", "4", "6", "--out", "{out}"], "STUDY_PARAMETER"),
    ("study-parameter", ["study", DUCT, "--resolutions", "4", "--set", "mu=-1", "--out", "{out}"], "mu"),
    ("paper-device", ["paper", "--quick", "--device", "bogus", "--out", "{out}"], "--device: unknown device"),
    ("paper-cases", ["paper", "--quick", "--cases", "/nonexistent", "--out", "{out}"], "--cases: /nonexistent"),
    ("paper-only", ["paper", "--quick", "--only", "z", "--out", "{out}"], "--only: unknown run(s) z"),
    ("paper-factor", ["paper", "--quick", "--end-time-factor", "2", "--out", "{out}"], "--end-time-factor"),
    ("bench-case-and-grid", ["bench", "--case", DUCT, "--grid", "8", "--json", "{out}/b.json"], "not both"),
    ("bench-steps", ["bench", "--grid", "8", "--steps", "0", "--json", "{out}/b.json"], "--steps: must be"),
    ("bench-device", ["bench", "--grid", "8", "--device", "bogus", "--json", "{out}/b.json"], "--device: unknown"),
]


@pytest.fixture(scope="module")
def broken_cases(tmp_path_factory):
    folder = tmp_path_factory.mktemp("broken_cases")
    for name, text in BROKEN_CASES.items():
        (folder / name).write_text(text)
    return folder


@pytest.mark.parametrize("args, expected", [(a, e) for _, a, e in BAD], ids=[i for i, _, _ in BAD])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(args, expected, broken_cases, tmp_path):
    out, held = tmp_path / "out", tmp_path / "held"
    held.mkdir()
    (held / "summary.json").write_text("{}")
    argv = [a.format(out=out, cases=broken_cases, held=held) for a in args]
    r = subprocess.run([sys.executable, "-m", "warpvofdp", *argv, "--quiet"], cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2, r.stderr[-3000:]
    assert len(lines) == 1 or lines[-1].startswith("python -m warpvofdp"), lines   # argparse: usage + error
    assert expected in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()                                   # nothing written
    assert sorted(p.name for p in held.iterdir()) == ["summary.json"]
