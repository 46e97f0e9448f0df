"""The paper's run table (cases a-f and the three coalescence runs, full and quick sets),
its reference values, and the small CSV series that the runs write and the report reads.

Shared by :mod:`warpvofdp.paper.runs` (which runs the table) and
:mod:`warpvofdp.paper.report` (which reads what they left), so neither imports the other.
"""
from __future__ import annotations

import csv
import math
import pathlib
from dataclasses import dataclass, field

import numpy as np

from warpvofdp.output.hdf5 import atomic_write_text
from warpvofdp.paper.suspension import PAPER_COUNTS, PAPER_DIAMETER

PAPER_RE_SINGLE = 46.0       # the paper's computed bubble Re in the pure liquid (Grace's diagram: 60)
PAPER_RE_LEADING = 40.0      # the paper's leading bubble of the coalescence cases (experiment 43)
PAPER_XD_F = 2.0             # Fig 5: X_d of case f "reaches ... twice the bubble volume" at 0.3 s
XD_TIME = 0.3                # [s] Fig 6: X_d 0.30 s after release
COALESCENCE_PARTICLES = 100_000   # our choice (the paper gives none): eps_s of case f in the same layer
SINGLE_KEYS = tuple(PAPER_COUNTS)             # a ... f
COALESCENCE_KEYS = ("coaxial", "oblique", "leading")
QUICK_SCALE = 2              # quick set, single bubble: lengths x 2 (grid and particles), N_p / 8
QUICK_SCALE_COALESCENCE = 2.5   # quick set, coalescence: 8 cells per bubble diameter, N_p / 15.6


@dataclass(frozen=True)
class PaperRun:
    """One run of the set: ``key`` (a-f, coaxial, oblique, leading), the case file name, the
    parameter overrides (strings, as ``--set`` takes them), and its group."""

    key: str
    case: str
    overrides: dict = field(default_factory=dict)
    group: str = "single"

    @property
    def label(self) -> str:
        return f"case {self.key}" if self.group == "single" else f"{self.key} coalescence"


def paper_runs(quick: bool = False) -> list[PaperRun]:
    """The paper's set (``quick``: coarsened for a CPU, see the module docstring)."""
    runs = []
    for group, keys, counts, scale in (("single", SINGLE_KEYS, [PAPER_COUNTS[k] for k in SINGLE_KEYS], QUICK_SCALE),
                                       ("coalescence", COALESCENCE_KEYS, [COALESCENCE_PARTICLES] * 3,
                                        QUICK_SCALE_COALESCENCE)):
        s = scale if quick else 1
        common = {"particle_diameter": repr(round(PAPER_DIAMETER * s, 12))}
        if quick:
            common.update({"resolution": str(round(20 / s)), "dt": "0"})
        else:   # the paper's fixed steps (Table 3: 1e-4 s; Figs 7-8: 5e-5 s, the coalescence case's default)
            common["dt"] = "1e-4" if group == "single" else "5e-5"
        case = "single_bubble.py" if group == "single" else "coalescence.py"
        for k, n in zip(keys, counts):
            extra = {"layout": k} if group == "coalescence" else {}
            runs.append(PaperRun(k, case, {**common, **extra, "particles": str(round(n / s ** 3))}, group))
    return runs


FULL = paper_runs(False)
QUICK = paper_runs(True)


def write_csv(path: pathlib.Path, header, rows) -> None:
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([_fmt(x) for x in r])
    atomic_write_text(path, buf.getvalue())


def _fmt(x) -> str:
    if isinstance(x, str):
        return x
    x = float(x)
    return "nan" if not math.isfinite(x) else f"{x:.8g}"


def read_csv(path: pathlib.Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return {}
    cols = list(zip(*rows[1:])) if len(rows) > 1 else [()] * len(rows[0])
    return {name: np.array([float(v) for v in col]) for name, col in zip(rows[0], cols)}
