"""Checkpoint and restart: a run stopped after a checkpoint and restarted reaches the
uninterrupted run's file bit for bit (every field snapshot, diagnostic and table; flow, VOF
and particles in one scene, on the CPU whose kernels are deterministic); a kill while the
checkpoint is written keeps the previous one; a finished run extends to a later end time;
an output folder holding a run is not overwritten by accident."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import warpvofdp.output.checkpoint as checkpoint_module
from warpvofdp.drivers.run import InputError, run_case
from warpvofdp.output.checkpoint import read_checkpoint

CASE = "cases/single_bubble.py"
# flow, VOF, surface tension, particles, coupling and drift in one small scene (~4 s a run)
SCENE = {"resolution": "6", "particles": "300", "particle_diameter": "0.0012", "sync_interval": "5"}
END = 0.03


def datasets(path):
    out = {}
    with h5py.File(path) as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


def assert_same_file(a, b):
    da, db = datasets(a), datasets(b)
    assert sorted(da) == sorted(db)
    different = [n for n in da if not np.array_equal(da[n], db[n], equal_nan=True)]
    assert not different, different


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("uninterrupted")
    summary = run_case(CASE, SCENE, out, device="cpu", end_time=END, rrd=False)
    return out, summary


def test_restart_after_a_stop_is_bit_for_bit(uninterrupted, tmp_path, monkeypatch):
    """Stopped (Ctrl-C) right after its first checkpoint, the run leaves a snapshot of the step
    it reached; the restart cuts the file back to the checkpoint and goes on."""
    ref, ref_summary = uninterrupted
    write = checkpoint_module.write_checkpoint

    def write_then_stop(*args, **kwargs):
        write(*args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(checkpoint_module, "write_checkpoint", write_then_stop)
    with pytest.raises(KeyboardInterrupt):
        run_case(CASE, SCENE, tmp_path, device="cpu", end_time=END, rrd=False, checkpoint_every=END / 2)
    monkeypatch.undo()
    state, meta = read_checkpoint(tmp_path / "checkpoint.h5")
    assert 0 < meta["time"] < END and meta["step"] < ref_summary["steps"]
    assert json.loads((tmp_path / "summary.json").read_text())["completed"] is False
    summary = run_case(None, device="cpu", rrd=False, restart=tmp_path)
    assert summary["restarted_from"]["step"] == meta["step"]
    assert summary["steps"] == ref_summary["steps"] and summary["metrics"] == ref_summary["metrics"]
    assert_same_file(ref / "single_bubble.h5", tmp_path / "single_bubble.h5")


def test_a_failed_checkpoint_write_keeps_the_previous_one(tmp_path, monkeypatch):
    """A crash inside the write (here: at the fsync before the rename) leaves the checkpoint that
    was there, readable, and no temporary file."""
    run_case(CASE, SCENE, tmp_path, device="cpu", end_time=0.01, rrd=False, checkpoint_every=0.005)
    before = read_checkpoint(tmp_path / "checkpoint.h5")[1]["step"]

    def crash(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", crash)
    with pytest.raises(KeyboardInterrupt):
        run_case(None, device="cpu", end_time=0.02, rrd=False, restart=tmp_path, checkpoint_every=0.005)
    monkeypatch.undo()
    assert read_checkpoint(tmp_path / "checkpoint.h5")[1]["step"] == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_sigkill_while_checkpointing_leaves_a_checkpoint_to_restart_from(uninterrupted, tmp_path):
    """A real process, checkpointing at every sync, killed with SIGKILL a moment after its first
    checkpoint (often inside a later write): what is left restarts to the uninterrupted file."""
    ref, _ = uninterrupted
    args = [sys.executable, "-m", "warpvofdp", CASE, *[f"--set={k}={v}" for k, v in SCENE.items()],
            "--end-time", str(END), "--device", "cpu", "--no-rrd", "--quiet", "--out", str(tmp_path)]
    proc = subprocess.Popen(args + ["--checkpoint-every", "1e-6"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 600
    while not (tmp_path / "checkpoint.h5").exists():
        assert proc.poll() is None and time.monotonic() < deadline, "no checkpoint appeared"
        time.sleep(0.05)
    time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    r = subprocess.run([sys.executable, "-m", "warpvofdp", "--restart", str(tmp_path), "--device", "cpu",
                        "--no-rrd", "--quiet"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert_same_file(ref / "single_bubble.h5", tmp_path / "single_bubble.h5")


def test_a_finished_run_extends_to_a_later_end_time(tmp_path):
    first = run_case(CASE, SCENE, tmp_path, device="cpu", end_time=0.01, rrd=False, checkpoint_every=0.1)
    with pytest.raises(InputError, match="nothing to continue"):
        run_case(None, device="cpu", rrd=False, restart=tmp_path)
    with pytest.raises(InputError, match="another grid"):          # the checkpoint's arrays do not fit
        run_case(None, {"resolution": "8"}, device="cpu", end_time=0.02, rrd=False, restart=tmp_path)
    longer = run_case(None, device="cpu", end_time=0.02, rrd=False, restart=tmp_path)
    assert longer["end_time"] == pytest.approx(0.02, abs=1e-12) and longer["steps"] > first["steps"]
    with h5py.File(tmp_path / "single_bubble.h5") as f:
        steps = f["diagnostics/step"][()]
    assert np.array_equal(steps, np.arange(1, longer["steps"] + 1))   # one row per step, no gap, no repeat
    (tmp_path / "single_bubble.h5").unlink()
    with pytest.raises(InputError, match="cannot be continued"):
        run_case(None, device="cpu", end_time=0.03, rrd=False, restart=tmp_path)


def test_an_output_folder_holding_a_run_is_refused(tmp_path):
    run_case("cases/duct_flow.py", {"resolution": "4"}, tmp_path, device="cpu", end_time=0.002, rrd=False)
    with pytest.raises(InputError, match="holds a run already"):
        run_case("cases/duct_flow.py", {"resolution": "4"}, tmp_path, device="cpu", end_time=0.002, rrd=False)
    run_case("cases/duct_flow.py", {"resolution": "4"}, tmp_path, device="cpu", end_time=0.002, rrd=False,
             overwrite=True)
    with pytest.raises(InputError, match="not a folder"):
        run_case("cases/duct_flow.py", {"resolution": "4"}, tmp_path / "summary.json", device="cpu", rrd=False)
    with pytest.raises(InputError, match="no checkpoint"):
        run_case(None, device="cpu", rrd=False, restart=tmp_path)


def test_sigterm_stops_the_run_cleanly(tmp_path):
    """SIGTERM (a batch system's time limit) stops a run as Ctrl-C does: exit 143, the state and a
    summary written, and the Rerun recording closed so that it verifies."""
    import shutil

    proc = subprocess.Popen([sys.executable, "-m", "warpvofdp", CASE, "--set", "resolution=6", "--end-time", "5",
                             "--device", "cpu", "--quiet", "--out", str(tmp_path)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 600
    while not (tmp_path / "single_bubble.h5").exists():
        assert proc.poll() is None and time.monotonic() < deadline, "the run did not start"
        time.sleep(0.1)
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["completed"] is False and summary["stopped_by"] == "interrupt"
    with h5py.File(tmp_path / "single_bubble.h5") as f:
        assert f["fields"]["times"].shape[0] >= 2   # the start and the state it stopped in
    rerun = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
    if Path(rerun).exists():
        r = subprocess.run([rerun, "rrd", "verify", str(tmp_path / "single_bubble.rrd")], capture_output=True,
                           text=True, timeout=120, start_new_session=True)
        assert r.returncode == 0, r.stdout + r.stderr
