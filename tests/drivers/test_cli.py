"""The command line, through a subprocess, as a user runs it."""
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
DUCT = str(ROOT / "cases" / "duct_flow.py")


def cli(*args, cwd=None):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, "-m", "warpvofdp", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, env=env, timeout=600)


def error_lines(proc):
    """stderr lines that are ours (Warp may print a CUDA-driver warning on GPU-less machines)."""
    return [l for l in proc.stderr.splitlines() if l.strip() and not l.startswith("Warp CUDA warning")]


def test_help_documents_options():
    proc = cli("--help")
    assert proc.returncode == 0
    for option in ("--device", "--out", "--end-time", "--set", "--params", "--no-rrd", "--quiet", "study",
                   "--rerun-connect"):
        assert option in proc.stdout


def test_params_lists_names_defaults_units():
    proc = cli(DUCT, "--params")
    assert proc.returncode == 0
    for name in ("resolution", "rho", "mu", "inflow_velocity", "steady_tol"):
        assert name in proc.stdout
    assert "Pa s" in proc.stdout and "kg/m^3" in proc.stdout


@pytest.mark.parametrize("setting, field", [("mu=-1", "mu"), ("rho=0", "rho"), ("resolution=1", "resolution"),
                                             ("mu=abc", "mu")])
def test_bad_value_exits_2_naming_the_field(tmp_path, setting, field):
    out = tmp_path / "o"
    proc = cli(DUCT, "--set", setting, "--out", str(out))
    assert proc.returncode == 2
    lines = error_lines(proc)
    assert len(lines) == 1 and field in lines[0]
    assert not out.exists(), "no output may be left behind by a rejected input"


@pytest.mark.parametrize("device", ["gpu", "cuda:x"])
def test_unknown_device_exits_2(tmp_path, device):
    proc = cli(DUCT, "--set", "resolution=4", "--device", device, "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    lines = error_lines(proc)
    assert len(lines) == 1 and "--device" in lines[0] and device in lines[0]
    assert not (tmp_path / "o").exists()


def test_unknown_parameter_lists_valid_names(tmp_path):
    proc = cli(DUCT, "--set", "nosuch=1", "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    lines = error_lines(proc)
    assert len(lines) == 1 and "nosuch" in lines[0]
    for name in ("resolution", "mu", "rho"):
        assert name in lines[0]


def test_fixed_dt_over_viscous_limit_is_refused(tmp_path):
    case = tmp_path / "stiff.py"
    case.write_text(
        "from warpvofdp.scene.params import Param\n"
        "from warpvofdp.scene import Scene, Domain, Fluid, TimeControl\n"
        "PARAMETERS = (Param('dt', 1e-2, 's'),)\n"
        "def build(p):\n"
        "    return Scene(name='stiff', domain=Domain(lengths=(0.01, 0.01, 0.01), cells=(8, 8, 8)),\n"
        "                 liquid=Fluid(1000.0, 1.0), time=TimeControl(end_time=1.0, dt=p.dt))\n")
    proc = cli(str(case), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    lines = error_lines(proc)
    # nu = 1e-3, dx = 1.25e-3, walls all round: limit = 0.9 * 2 / (nu * 3 * 4.62 / dx^2) = 2.029e-4 s
    assert len(lines) == 1 and "time.dt" in lines[0] and "0.0002029 s" in lines[0]
    assert not (tmp_path / "o").exists()


def test_duct_run_writes_all_outputs(tmp_path):
    out = tmp_path / "X"
    proc = cli(DUCT, "--set", "resolution=6", "--end-time", "0.05", "--out", str(out), "--quiet",
               "--device", "cpu")
    assert proc.returncode == 0, proc.stderr
    for name in ("duct_flow.h5", "duct_flow.xdmf", "duct_flow.rrd", "summary.json"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["device"] == "cpu" and summary["cells"] == 6 * 6 * 15
    assert summary["wall_time_s"] > 0 and "max_rel_error" in summary["metrics"]
    with h5py.File(out / "duct_flow.h5") as f:
        steps = f["diagnostics/step"][()]
        assert len(steps) == summary["steps"] and steps[-1] == summary["steps"]
        assert abs(f["diagnostics/time"][-1] - 0.05) < 1e-12  # the last step lands on --end-time
        assert len(f["fields/times"]) == 2  # initial and final snapshot


def test_no_rrd_run_does_not_import_rerun(tmp_path):
    out = tmp_path / "Y"
    code = ("import sys; from warpvofdp.cli import main; "
            f"rc = main([{DUCT!r}, '--set', 'resolution=4', '--end-time', '0.02', '--out', {str(out)!r}, "
            "'--quiet', '--no-rrd', '--device', 'cpu']); "
            "assert 'rerun' not in sys.modules, 'rerun imported'; sys.exit(rc)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert not (out / "duct_flow.rrd").exists()


def test_interrupted_run_keeps_its_state(tmp_path):
    """Ctrl-C mid-run: exit 130, the state reached is the last snapshot, summary says why."""
    import signal
    import time

    out = tmp_path / "I"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "warpvofdp", DUCT, "--set", "resolution=6",
                             "--set", "steady_tol=1e-12", "--end-time", "1000", "--out", str(out),
                             "--quiet", "--no-rrd", "--device", "cpu"],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    h5 = out / "duct_flow.h5"
    # generous: on a loaded 2-core CI box the start-up (imports, kernel cache) alone can take a minute
    deadline = time.time() + 600
    rows = 0
    while time.time() < deadline and rows < 100 and proc.poll() is None:  # wait for 100 steps on disk
        time.sleep(0.5)
        if h5.exists():
            try:
                with h5py.File(h5, "r", locking=False) as f:
                    rows = len(f["diagnostics/step"])
            except Exception:  # noqa: BLE001 - a file being written may not open cleanly yet
                pass
    assert proc.poll() is None, "the run ended before it could be interrupted"
    assert rows > 0, "no diagnostics row reached the file within 600 s"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and summary["stopped_by"] == "interrupt"
    with h5py.File(h5) as f:
        times = f["fields/times"][()]
        assert len(times) == 2 and times[-1] >= f["diagnostics/time"][-1] > 0
        assert np.isfinite(f[f"fields/{len(times) - 1:06d}/velocity_z"][()]).all()


def test_rerun_connect_without_a_viewer_is_an_input_error(tmp_path):
    """--rerun-connect to an address where no viewer listens: exit 2 with one line, no output."""
    out = tmp_path / "run"
    proc = cli(DUCT, "--set", "resolution=4", "--out", str(out), "--rerun-connect", "rerun+http://127.0.0.1:9/proxy")
    assert proc.returncode == 2
    assert error_lines(proc)[-1].startswith("error: --rerun-connect: no Rerun viewer answers")
    assert not out.exists()


def test_rerun_connect_streams_to_a_live_server_and_writes_the_file(tmp_path):
    """With a gRPC server listening (`rerun --serve-grpc`, headless), the run streams to it and
    still writes its .rrd file."""
    import shutil
    import socket
    import time

    exe = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # its own process group: `rerun` is a wrapper that starts the real server binary, which
    # must go with it
    server = subprocess.Popen([exe, "--serve-grpc", "--port", str(port)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        time.sleep(2.0)
        out = tmp_path / "run"
        proc = cli(DUCT, "--set", "resolution=4", "--end-time", "0.01", "--out", str(out), "--quiet",
                   "--rerun-connect", f"rerun+http://127.0.0.1:{port}/proxy")
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert (out / "duct_flow.rrd").stat().st_size > 0
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)
