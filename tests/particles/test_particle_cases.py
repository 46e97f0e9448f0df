"""cases/fixed_bed.py and cases/settling_sphere.py through the whole pipeline (scene, particle
stage, coupling stage, flow), short runs on the CPU."""
from pathlib import Path

import pytest

from warpvofdp.drivers.run import run_case

CASES = Path(__file__).resolve().parents[2] / "cases"


def test_fixed_bed_case_meets_ergun(tmp_path):
    """The paper's grid and bed (10 x 10 x 50 cells, 78,125 fixed spheres): the pressure field
    settles within ~6 steps (continuity fixes the velocity at once), so 0.5 s (10 steps) is
    steady; the error against eq. 18 from the inputs is then round-off (the model reproduces
    it term by term for a uniformly mapped bed, see the case's docstring): below 1e-4."""
    summary = run_case(str(CASES / "fixed_bed.py"), {"end_time": "0.5"}, tmp_path, device="cpu", rrd=False)
    m = summary["metrics"]
    assert summary["completed"]
    assert m["pressure_gradient_error"] < 1e-4
    assert m["ergun_pressure_gradient"] == pytest.approx(38384.4, abs=0.1)   # eq. 18, the stated inputs
    assert m["ergun_viscous_term"] == pytest.approx(20054.8, abs=0.1)
    assert m["paper_pressure_gradient_error"] == pytest.approx(38384.4 / 20335 - 1, rel=1e-3)
    assert summary["stages"]["coupling"]["eps_floor_cells"] == 0


def test_fixed_bed_case_with_the_mapping_filter_stays_on_ergun(tmp_path):
    """The paper's grid maps the bed uniformly (2.5 lattice spacings per cell); the filter (12 mm =
    3 d_p, the case's parameter plumbed to Coupling.mapping_filter_width) keeps a uniform field
    uniform and conserves the force, so inside the bed nothing changes: Ergun to round-off as
    without it, with the sweeps of the schedule (here the filter acts across, not along the 20 mm
    cells)."""
    from warpvofdp.stages.mapping_filter import filter_schedule
    summary = run_case(str(CASES / "fixed_bed.py"), {"end_time": "0.5", "mapping_filter_width": "0.012"}, tmp_path,
                       device="cpu", rrd=False)
    m = summary["metrics"]
    assert summary["completed"]
    assert summary["stages"]["coupling"]["mapping_filter_sweeps"] == \
        filter_schedule(0.012, (0.01, 0.01, 0.02), (10, 10, 50))[1] > 0
    assert m["pressure_gradient_error"] < 1e-4
    assert m["bed_eps_max"] - m["bed_eps_min"] < 1e-5   # float32 round-off of a uniform field


def test_settling_sphere_case_one_way(tmp_path):
    """One-way coupling, 8 cells across (the bead falls 44 of its 54 mm in 0.3 s): the case's own
    analytic balance of the drag law is met to 1e-5: the transient left after 50 backward-Euler
    steps of dt = 0.2 tau_p, (1 + dt/tau_lin)^-50 = e^-14 ~ 1e-6 (tau_lin = M/(K (1 + a)),
    a = 0.58), plus float32 round-off of the buoyancy from pressure differences, ~1e-6."""
    summary = run_case(str(CASES / "settling_sphere.py"),
                       {"resolution": "8", "two_way": "false", "end_time": "0.3", "dt_per_tau": "0.2"}, tmp_path,
                       device="cpu", rrd=False)
    m = summary["metrics"]
    assert m["terminal_velocity_error"] < 1e-5
    assert m["time_to_99"] == pytest.approx(m["analytic_time_to_99"], rel=0.15)  # first order in dt/tau = 0.2
