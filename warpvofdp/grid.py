"""The staggered Cartesian grid and its index conventions.

Every array carries one layer of ghost cells on each side, so stencils never
test for the domain edge.  With ``N = (nx, ny, nz)`` interior cells::

    cell-centred  (p, rho, mu, F, eps_f)  shape (nx+2, ny+2, nz+2)
        index i = 1..nx is interior; cell i spans x in [(i-1) dx, i dx]
    u (x-faces)                           shape (nx+3, ny+2, nz+2)
    v (y-faces)                           shape (nx+2, ny+3, nz+2)
    w (z-faces)                           shape (nx+2, ny+2, nz+3)
        u[i, j, k] sits on the LOW-x face of cell (i, j, k), at x = (i-1) dx.
        The boundary faces are i = 1 (x = 0) and i = nx+1 (x = Lx); the
        faces i = 0 and i = nx+2 lie a cell outside the domain (ghost faces).

One cell (i, j, k) seen from +z, with its own faces::

               v[i, j+1]
            +-----^-----+
            |           |
    u[i, j] >   p[i,j]  > u[i+1, j]
            |           |
            +-----^-----+
                v[i, j]

Lengths are in metres.  ``component`` 0, 1, 2 means x, y, z throughout.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Grid:
    """Uniform staggered grid of ``cells`` cells over a box ``lengths`` [m]."""

    cells: tuple[int, int, int]
    lengths: tuple[float, float, float]
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def spacing(self) -> tuple[float, float, float]:
        """Cell size (dx, dy, dz) [m]."""
        return tuple(L / n for L, n in zip(self.lengths, self.cells))

    @property
    def num_cells(self) -> int:
        return int(np.prod(self.cells))

    @property
    def cell_shape(self) -> tuple[int, int, int]:
        """Shape of a ghosted cell-centred array."""
        return tuple(n + 2 for n in self.cells)

    def face_shape(self, component: int) -> tuple[int, int, int]:
        """Shape of the ghosted face array of velocity ``component``."""
        s = list(self.cell_shape)
        s[component] += 1
        return tuple(s)

    def centres(self, axis: int) -> np.ndarray:
        """Interior cell-centre coordinates along ``axis`` [m], shape (n,)."""
        n, d = self.cells[axis], self.spacing[axis]
        return self.origin[axis] + (np.arange(n) + 0.5) * d

    def faces(self, axis: int) -> np.ndarray:
        """Coordinates of the n+1 real faces along ``axis`` [m], shape (n+1,)."""
        n, d = self.cells[axis], self.spacing[axis]
        return self.origin[axis] + np.arange(n + 1) * d
