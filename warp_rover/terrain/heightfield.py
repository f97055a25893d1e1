"""The height model: one surface, one query, used by placement, physics and export.

``HeightField`` holds surface heights on a regular grid at the particle spacing and answers
``height_at(x, y)`` with the Catmull-Rom bicubic interpolant of :mod:`warp_rover.terrain.interp`
and its exact normal. The Warp function ``kernels.heightfield.height_normal`` evaluates
the same interpolant inside kernels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .datum import HeightDatum
from .interp import bicubic

__all__ = ["HeightField"]


@dataclass
class HeightField:
    """Surface heights on a regular grid.

    Attributes:
        heights: surface heights [m], shape (ny, nx); row j at y = origin_y + j·spacing,
            column i at x = origin_x + i·spacing (row 0 is the south edge).
        spacing: grid spacing [m].
        origin: (x, y) [m] of sample (0, 0); the scene's south-west corner is (0, 0).
        datum: where z = 0 and (0, 0) lie on the terrain's source (DEM shift, crop
            corner, CRS).
        friction: friction coefficient the source itself gives at each sample (a USD
            mesh's ``friction`` primvar), shape (ny, nx); None: the scene's
            ``default_mu``. The scene's ``[[friction]]`` patches are painted over it.
    """

    heights: np.ndarray
    spacing: float
    origin: tuple[float, float] = (0.0, 0.0)
    datum: HeightDatum = field(default_factory=HeightDatum)
    friction: np.ndarray | None = None

    def __post_init__(self):
        self.heights = np.ascontiguousarray(self.heights, dtype=np.float64)
        if self.heights.ndim != 2 or min(self.heights.shape) < 2:
            raise ValueError("heights must be a 2-D grid of at least 2 x 2")
        if self.friction is not None:
            self.friction = np.ascontiguousarray(self.friction, dtype=np.float64)
            if self.friction.shape != self.heights.shape:
                raise ValueError(
                    f"friction shape {self.friction.shape} differs from heights "
                    f"{self.heights.shape}"
                )

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape

    @property
    def size(self) -> tuple[float, float]:
        """Extent (width along x, height along y) [m]."""
        ny, nx = self.heights.shape
        return ((nx - 1) * self.spacing, (ny - 1) * self.spacing)

    def node_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """Coordinates of every grid node, two arrays of shape (ny, nx) [m]."""
        ny, nx = self.heights.shape
        xs = self.origin[0] + np.arange(nx) * self.spacing
        ys = self.origin[1] + np.arange(ny) * self.spacing
        return np.meshgrid(xs, ys)

    def contains(self, x, y, margin: float = 0.0) -> np.ndarray:
        """True where (x, y) lies inside the map, at least ``margin`` [m] from its edge."""
        w, h = self.size
        x = np.asarray(x) - self.origin[0]
        y = np.asarray(y) - self.origin[1]
        return (x >= margin) & (x <= w - margin) & (y >= margin) & (y <= h - margin)

    def height_at(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Height [m] and unit upward normal at (x, y) [m].

        Returns:
            (z, n): z of the broadcast shape of x and y; n of that shape + (3,).
        """
        gx = (np.asarray(x, dtype=np.float64) - self.origin[0]) / self.spacing
        gy = (np.asarray(y, dtype=np.float64) - self.origin[1]) / self.spacing
        gx, gy = np.broadcast_arrays(gx, gy)
        z, dzx, dzy = bicubic(self.heights, gx, gy)
        n = np.stack([-dzx / self.spacing, -dzy / self.spacing, np.ones_like(z)], axis=-1)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        return z, n

    def node_normals(self) -> np.ndarray:
        """Unit normals at every grid node, shape (ny, nx, 3)."""
        x, y = self.node_xy()
        return self.height_at(x, y)[1]
