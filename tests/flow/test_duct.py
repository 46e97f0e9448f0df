"""The paper's square-duct verification (eq. 17) on coarse grids, and its observed orders.

Error model, for the central-plane profile w/<w> of the steady solution (N cells across
the duct, dx/a = 2/N):

- with the default second-order no-slip closure (quadratic ghost) the scheme is second
  order everywhere: max and L2 errors behave as C (dx/a)^2, with C of order one (the
  profile's curvature scale is the half-width a), so (dx/a)^2 bounds both;
- with the classic linear ghost w_g = -w_1 the discrete wall lies dx^2/(8a) outside the
  real one (exact for a parabola: the discrete solution is the parabola through -s and
  2a+s with s(2a+s) = (dx/2)^2), so the *relative* error in the wall cell is first order,
  about dx/(4a) = 1/(2N) asymptotically, while the L2 error stays second order (the
  README's table: 1.6 % at N = 40, the paper's figure; at N = 10..20 the opposite-signed
  O(dx^2) term still masks the first-order one, so no rate is asserted for it here).
"""
import math

import pytest

from warpvofdp.drivers.run import run_case

DUCT = "cases/duct_flow.py"


def duct(tmp_path, n, **extra):
    overrides = {"resolution": str(n), "steady_tol": "1e-4", **extra}
    return run_case(DUCT, overrides, tmp_path / f"n{n}", device="cpu", rrd=False)


def test_coarse_duct_matches_eq17(tmp_path):
    s = duct(tmp_path, 8)
    m = s["metrics"]
    assert s["steady"], "the duct must reach its steady state before end_time"
    dx_a = 2.0 / 8
    assert m["l2_rel_error"] < dx_a**2    # second-order estimate, 6.25 %
    assert m["max_rel_error"] < dx_a**2



def test_duct_converges_at_second_order(tmp_path):
    coarse = duct(tmp_path, 8)["metrics"]["l2_rel_error"]
    fine = duct(tmp_path, 16)["metrics"]["l2_rel_error"]
    order = math.log(coarse / fine) / math.log(2.0)
    assert order >= 1.8, f"observed L2 order {order:.2f}"


def test_steady_state_does_not_depend_on_the_viscous_time_scheme(tmp_path):
    """Explicit (paper) and implicit (backward Euler + deferred wall closure) viscosity must reach
    the same discrete steady state: both satisfy the same steady equations.

    Tolerance: the run stops when the change rate is below steady_tol = 1e-4 1/s; the slowest
    viscous mode decays at nu 2 (pi/2a)^2 ~ 49 1/s, so the transient left is below
    1e-4/49 ~ 2e-6 of |w|; the solvers stop at a relative residual of 1e-6; float32 round-off
    is ~1e-7 |w|.  A bound of 1e-5 max|w| covers these with a margin of ~3.
    """
    import h5py
    import numpy as np

    finals = []
    for scheme in ("implicit", "explicit"):
        s = duct(tmp_path / scheme, 8, viscous=scheme)
        assert s["steady"], scheme
        with h5py.File(tmp_path / scheme / "n8" / "duct_flow.h5") as f:
            last = sorted(k for k in f["fields"] if k != "times")[-1]
            finals.append({n: f["fields"][last][n][()] for n in ("velocity_z", "pressure")})
    w_imp, w_exp = finals[0]["velocity_z"], finals[1]["velocity_z"]
    assert np.abs(w_imp - w_exp).max() <= 1e-5 * np.abs(w_imp).max()
    p_imp, p_exp = finals[0]["pressure"], finals[1]["pressure"]
    assert np.abs(p_imp - p_exp).max() <= 1e-5 * np.abs(p_imp).max()


@pytest.mark.slow
def test_paper_grid_meets_the_paper_and_the_goal(tmp_path):
    """The paper's 40 x 40 x 100 grid (~4 min on one CPU core): the paper reports a maximum
    relative error of 1.6 %; the goal set for this code is 1.0 %.  The second-order error
    model of this file's docstring, with the constant measured at N = 10 and 20 (~0.33 (dx/a)^2),
    predicts 0.08 % here, so 1.0 % is a bound with a wide margin, not a fit."""
    s = run_case(DUCT, {"resolution": "40"}, tmp_path / "n40", device="cpu", rrd=False)
    assert s["steady"]
    assert s["metrics"]["max_rel_error"] <= 0.010
