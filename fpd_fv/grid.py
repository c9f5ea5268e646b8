"""The periodic MAC (staggered) grid and its four sample locations.

Index diagram (one cell, lattice spacing 1; arrays are indexed ``[i, j]`` with
``i`` along x and ``j`` along y, shape ``(L, L)``, periodic in both directions)::

        NODE(i,j+1) ---- YFACE v(i,j+1) ---- NODE(i+1,j+1)
            |                                   |
            |                                   |
        XFACE u(i,j)      CENTER p(i,j)     XFACE u(i+1,j)
            |           (eta, sum phi)          |
            |                                   |
        NODE(i,j)   ---- YFACE v(i,j)   ---- NODE(i+1,j)

    CENTER (i+1/2, j+1/2): pressure p, viscosity eta_c, sum_i phi_i, tau_xx, tau_yy
    XFACE  (i,     j+1/2): x velocity u, x force density
    YFACE  (i+1/2, j    ): y velocity v, y force density
    NODE   (i,     j    ): viscosity eta_n and the shear stress tau_xy

Operator names in :mod:`fpd_fv.operators` say where their input lives and where the
result lands (``div_faces_to_center``, ``grad_center_to_faces``, ...).
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np


class Loc(Enum):
    """A sample location of the MAC cell, with its offset in lattice units."""

    CENTER = (0.5, 0.5)
    XFACE = (0.0, 0.5)
    YFACE = (0.5, 0.0)
    NODE = (0.0, 0.0)

    @property
    def offset(self) -> tuple[float, float]:
        return self.value


@dataclass(frozen=True)
class Grid:
    """Periodic L x L lattice with spacing 1."""

    L: int

    def __post_init__(self):
        if int(self.L) != self.L or self.L < 4:
            raise ValueError(f"grid size L must be an integer >= 4, got {self.L!r}")

    @property
    def shape(self) -> tuple[int, int]:
        return (self.L, self.L)

    @property
    def n_cells(self) -> int:
        return self.L * self.L

    def coords(self, loc: Loc) -> tuple[np.ndarray, np.ndarray]:
        """1D coordinates (x along axis 0, y along axis 1) of the samples at ``loc``."""
        ox, oy = loc.offset
        i = np.arange(self.L, dtype=np.float64)
        return i + ox, i + oy

    def mesh(self, loc: Loc) -> tuple[np.ndarray, np.ndarray]:
        """2D coordinate arrays ``X[i, j], Y[i, j]`` of the samples at ``loc``."""
        x, y = self.coords(loc)
        return np.meshgrid(x, y, indexing="ij")

    def zeros(self) -> np.ndarray:
        return np.zeros(self.shape)
