"""The paper's square-duct verification (eq. 17) on coarse grids, and its observed order.

Error model, for the central-plane profile w/<w> of the steady solution:

- away from the walls the 7-point viscous operator and the ghost-cell
  no-slip condition are second-order: the L2 error over the plane behaves as
  C2 (dx/a)^2;
- in the wall cell the ghost condition w_g = -w_1 puts the discrete wall
  dx^2/(8a) outside the real one (exact for a parabola: the discrete
  solution is the parabola through -s and 2a+s with s(2a+s) = (dx/2)^2), so
  the *relative* error there is first-order, about dx/(4a) = 1/(2N).

The constants used below come from those estimates, not from a fit to this
code's output: at N = 8 (dx/a = 0.25) the wall-cell estimate is 1/16 = 6.2 %,
and the L2 error, whose leading term is the O(dx^2) interior error with a
coefficient of order (dx/a)^2 (a curvature scale of one half-width), must lie
below (dx/a)^2 = 6.2 %.
"""
import math

import pytest

from warpvofdp.run import run_case

DUCT = "cases/duct_flow.py"


def duct(tmp_path, n, **extra):
    overrides = {"resolution": str(n), "steady_tol": "1e-4", **extra}
    return run_case(DUCT, overrides, tmp_path / f"n{n}", device="cpu", rrd=False)


def test_coarse_duct_matches_eq17(tmp_path):
    s = duct(tmp_path, 8)
    m = s["metrics"]
    assert s["steady"], "the duct must reach its steady state before end_time"
    dx_a = 2.0 / 8
    assert m["l2_rel_error"] < dx_a**2          # second-order interior estimate, 6.25 %
    assert m["max_rel_error"] < 1.0 / (2 * 8)   # first-order wall-cell estimate, 6.25 %



def test_duct_converges_at_second_order(tmp_path):
    coarse = duct(tmp_path, 8)["metrics"]["l2_rel_error"]
    fine = duct(tmp_path, 16)["metrics"]["l2_rel_error"]
    order = math.log(coarse / fine) / math.log(2.0)
    assert order >= 1.8, f"observed L2 order {order:.2f}"
