"""A one-line progress display for the terminal (the CLI owns the terminal)."""
from __future__ import annotations

import math
import sys
import time


def _hms(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--:--"
    s = int(seconds)
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"


class ProgressLine:
    """Simulated time, step, dt, wall time and ETA, redrawn in place on a TTY
    (or a plain line every ``every_s`` seconds otherwise).

    The ETA leaves the start-up (kernel compilation, graph capture) out.  A run that stops at a
    steady state (``steady_tol`` [1/s]) shows its change rate against the tolerance, and an ETA
    from the rate's decay (exponential in wall time, fitted to the last syncs) instead of the
    end time it will not reach."""

    def __init__(self, end_time: float, stream=None, every_s: float = 10.0, steady_tol: float | None = None):
        self.end_time = end_time
        self.steady_tol = steady_tol
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every_s = every_s
        self._last = -float("inf")
        self._start = time.perf_counter()
        self._rates: list[tuple[float, float]] = []   # (wall s, change rate 1/s) of recent syncs
        self._drawn = False

    def _steady_eta(self, wall: float, rate: float) -> float:
        if not (0 < rate < float("inf")):
            return float("inf")
        self._rates = (self._rates + [(wall, math.log(rate))])[-20:]
        if len(self._rates) < 3:
            return float("inf")
        (w0, r0), (w1, r1) = self._rates[0], self._rates[-1]
        slope = (r1 - r0) / (w1 - w0) if w1 > w0 else 0.0
        return (math.log(self.steady_tol) - r1) / slope if slope < 0 else float("inf")

    def __call__(self, status) -> None:
        now = time.perf_counter()
        wall = now - self._start
        steady = self.steady_tol is not None
        eta_steady = self._steady_eta(wall, status.window_change_rate) if steady else None
        if not self.tty and now - self._last < self.every_s:
            return
        self._last = now
        frac = min(status.time / self.end_time, 1.0) if self.end_time > 0 else 1.0
        running = max(wall - status.startup_s, 0.0)   # the start-up is no measure of the rest
        eta = running * (1 - frac) / frac if frac > 0 and running > 0 else float("inf")
        if steady:
            eta = min(eta, max(eta_steady, 0.0))
        width = 24
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        p_iter = status.last_row.get("pressure_iterations")
        solver = f"p-iter {int(p_iter)}  " if p_iter is not None else ""
        if steady:
            solver += f"change {status.window_change_rate:.3g} -> {self.steady_tol:g} 1/s  "
        line = (f"[{bar}] t={status.time:.4g}/{self.end_time:.4g} s  step {status.step}  dt={status.dt:.3g} s  "
                f"{solver}wall {_hms(wall)}  eta {_hms(eta)}")
        if self.tty:
            self.stream.write("\r" + line + "\033[K")
            self._drawn = True
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the line (once), so that what is printed next starts on its own."""
        if self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
        self._drawn = False
