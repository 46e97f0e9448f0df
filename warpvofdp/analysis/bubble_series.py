"""Host-side helpers for the per-bubble time series of the VOF stage (case metrics).

The VOF stage keeps every sync's bubble table (``VOFStage.bubble_history``: one dict of
columns per sync, :data:`warpvofdp.stages.vof.BUBBLE_COLUMNS`).  Syncs are not evenly spaced in time
(the solver steps singly before each field output, and an adaptive dt changes the spacing),
so averages over a time window are time-weighted here, not means over rows.
"""
from __future__ import annotations

import numpy as np


def largest_bubble_series(history) -> dict[str, np.ndarray]:
    """The row of the largest bubble of every sync that has one, as columns (time, z, ...)."""
    rows = []
    for table in history:
        if len(table["volume"]):
            b = int(np.argmax(table["volume"]))
            rows.append({k: float(v[b]) for k, v in table.items()})
    keys = rows[0].keys() if rows else ("time",)
    return {k: np.array([r[k] for r in rows]) for k in keys}


def time_average(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    """Mean of the samples y(t) over [t0, t1]: the trapezoidal integral over the samples inside
    the window divided by their time span (the plain mean when fewer than two are inside or
    they share one time); NaN when none is."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    sel = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    if not sel.any():
        return float("nan")
    ts, ys = t[sel], y[sel]
    span = ts[-1] - ts[0]
    if ts.size < 2 or span <= 0.0:
        return float(np.mean(ys))
    return float(np.sum(0.5 * (ys[1:] + ys[:-1]) * np.diff(ts)) / span)
