"""Catmull-Rom bicubic interpolation of a regular grid, with its gradient.

This is the one interpolant of warp_rover's height model: ``HeightField.height_at``, the
DEM resampler and the Warp function ``kernels.heightfield.height_normal`` all evaluate it,
so placement, physics rest positions and export never disagree. At grid nodes it returns
the node values exactly; its gradient there is the central difference. The contact
surface adds the particles' height changes with cubic B-spline weights
(:func:`bspline_weights`, the numpy twin of ``kernels.contact``'s).

Grid convention: ``grid[j, i]`` is the sample at grid coordinates ``(gx, gy) = (i, j)``.
Outside the grid the edge values are repeated (clamped indices).
"""

from __future__ import annotations

import numpy as np

__all__ = ["bicubic", "bspline_weights", "catmull_rom_weights"]


def catmull_rom_weights(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weights of the four taps at offsets -1, 0, 1, 2 for fraction ``t`` in [0, 1).

    Returns:
        (w, dw): arrays of shape ``t.shape + (4,)``, the weights and their derivative
        with respect to ``t``.
    """
    t = np.asarray(t, dtype=np.float64)
    t2 = t * t
    t3 = t2 * t
    w = np.stack(
        [
            0.5 * (-t3 + 2.0 * t2 - t),
            0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
            0.5 * (-3.0 * t3 + 4.0 * t2 + t),
            0.5 * (t3 - t2),
        ],
        axis=-1,
    )
    dw = np.stack(
        [
            0.5 * (-3.0 * t2 + 4.0 * t - 1.0),
            0.5 * (9.0 * t2 - 10.0 * t),
            0.5 * (-9.0 * t2 + 8.0 * t + 1.0),
            0.5 * (3.0 * t2 - 2.0 * t),
        ],
        axis=-1,
    )
    return w, dw


def bspline_weights(t) -> np.ndarray:
    """Uniform cubic B-spline weights of the four taps at offsets -1, 0, 1, 2 for fraction
    ``t`` in [0, 1), shape ``t.shape + (4,)``: the interpolant of the particles' height
    changes in the contact surface (``kernels.contact``), and the weights with which a
    contact's reaction is spread to the nodes. Non-negative, summing to 1."""
    t = np.asarray(t, dtype=np.float64)
    u = 1.0 - t
    return np.stack(
        [u**3 / 6, (3 * t**3 - 6 * t**2 + 4) / 6, (-3 * t**3 + 3 * t**2 + 3 * t + 1) / 6,
         t**3 / 6], axis=-1,
    )  # fmt: skip


def bicubic(
    grid: np.ndarray, gx: np.ndarray, gy: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interpolate ``grid`` at fractional grid coordinates.

    Args:
        grid: samples, shape (ny, nx).
        gx: column coordinates (0 .. nx-1), any shape.
        gy: row coordinates (0 .. ny-1), same shape as ``gx``.

    Returns:
        (value, d_dgx, d_dgy), each of the shape of ``gx``: the interpolated value and its
        derivatives with respect to the grid coordinates (divide by the cell size to get
        per-metre slopes).
    """
    grid = np.asarray(grid, dtype=np.float64)
    ny, nx = grid.shape
    gx = np.clip(np.asarray(gx, dtype=np.float64), 0.0, nx - 1)
    gy = np.clip(np.asarray(gy, dtype=np.float64), 0.0, ny - 1)
    i0 = np.minimum(np.floor(gx).astype(np.int64), max(nx - 2, 0))
    j0 = np.minimum(np.floor(gy).astype(np.int64), max(ny - 2, 0))
    tx = gx - i0
    ty = gy - j0
    wx, dwx = catmull_rom_weights(tx)
    wy, dwy = catmull_rom_weights(ty)
    offs = np.arange(-1, 3)
    ii = np.clip(i0[..., None] + offs, 0, nx - 1)  # (..., 4)
    jj = np.clip(j0[..., None] + offs, 0, ny - 1)
    taps = grid[jj[..., :, None], ii[..., None, :]]  # (..., 4 rows, 4 cols)
    rows_w = np.einsum("...c,...rc->...r", wx, taps)
    rows_dw = np.einsum("...c,...rc->...r", dwx, taps)
    value = np.einsum("...r,...r->...", wy, rows_w)
    d_dgx = np.einsum("...r,...r->...", wy, rows_dw)
    d_dgy = np.einsum("...r,...r->...", dwy, rows_w)
    return value, d_dgx, d_dgy
