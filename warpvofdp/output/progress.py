"""A one-line progress display for the terminal (the CLI owns the terminal)."""
from __future__ import annotations

import sys
import time


def _hms(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--:--"
    s = int(seconds)
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"


class ProgressLine:
    """Simulated time, step, dt, wall time and ETA, redrawn in place on a TTY
    (or a plain line every ``every_s`` seconds otherwise)."""

    def __init__(self, end_time: float, stream=None, every_s: float = 10.0):
        self.end_time = end_time
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every_s = every_s
        self._last = -float("inf")
        self._start = time.perf_counter()

    def __call__(self, status) -> None:
        now = time.perf_counter()
        if not self.tty and now - self._last < self.every_s:
            return
        self._last = now
        wall = now - self._start
        frac = min(status.time / self.end_time, 1.0) if self.end_time > 0 else 1.0
        eta = wall * (1 - frac) / frac if frac > 0 else float("inf")
        width = 24
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        p_iter = status.last_row.get("pressure_iterations")
        solver = f"p-iter {int(p_iter)}  " if p_iter is not None else ""
        line = (f"[{bar}] t={status.time:.4g}/{self.end_time:.4g} s  step {status.step}  dt={status.dt:.3g} s  "
                f"{solver}wall {_hms(wall)}  eta {_hms(eta)}")
        if self.tty:
            self.stream.write("\r" + line + "\033[K")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
