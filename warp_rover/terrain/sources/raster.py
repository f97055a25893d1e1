"""Sample a value carried by a triangle mesh (a primvar) at the heightfield's grid nodes.

The heights of a mesh come from Warp ray casts (:mod:`warp_rover.terrain.sources.mesh`);
a value given per vertex, per face or per face corner (a USD ``friction`` primvar) is
sampled here, in numpy, by rasterising the triangles onto the same grid: at each node the
top-most triangle over it (the one the downward ray hits first) gives the value,
interpolated with the node's barycentric coordinates in it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sample_corner_values"]

# Triangles whose bounding box covers more grid nodes than this are rasterised one by one
# (vectorised over their nodes); the many small ones are done together, one node offset
# inside their boxes at a time.
_BIG_TRIANGLE_NODES = 64


def _candidates(p, tri, vals, idx, ii, jj, spacing, nx, x_max, y_max, inset):
    """Node (ii[k], jj[k]) against triangle idx[k]: flat node ids, z and value where the
    node lies inside its triangle."""
    a, b, c = p[tri[idx, 0]], p[tri[idx, 1]], p[tri[idx, 2]]
    x = np.clip(ii * spacing, inset, x_max - inset)
    y = np.clip(jj * spacing, inset, y_max - inset)
    d = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    ok = np.abs(d) > 1e-18
    d = np.where(ok, d, 1.0)
    w1 = ((x - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (y - a[:, 1])) / d
    w2 = ((b[:, 0] - a[:, 0]) * (y - a[:, 1]) - (x - a[:, 0]) * (b[:, 1] - a[:, 1])) / d
    w0 = 1.0 - w1 - w2
    tol = -1e-9
    inside = ok & (w0 >= tol) & (w1 >= tol) & (w2 >= tol)
    z = w0 * a[:, 2] + w1 * b[:, 2] + w2 * c[:, 2]
    v = w0 * vals[idx, 0] + w1 * vals[idx, 1] + w2 * vals[idx, 2]
    return (jj * nx + ii)[inside], z[inside], v[inside]


def sample_corner_values(
    vertices: np.ndarray,
    triangles: np.ndarray,
    corner_values: np.ndarray,
    spacing: float,
    shape: tuple[int, int],
    box: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """Values of the top-most triangle at every grid node.

    Args:
        vertices: vertex positions [m], shape (V, 3), with the grid's south-west corner at
            (0, 0) in x and y.
        triangles: vertex indices, shape (T, 3).
        corner_values: the value at each triangle's three corners, shape (T, 3).
        spacing: grid spacing [m].
        shape: (ny, nx) nodes; node (j, i) at (i·spacing, j·spacing).
        box: (width, height) [m] of the mesh's XY box; nodes on its outer edges are taken
            1e-5·extent inside it, as the ray casts are.

    Returns:
        (values, hit): values, float64, shape (ny, nx) (0 where no triangle covers the
        node), and True where one does.
    """
    p = np.asarray(vertices, dtype=np.float64)
    tri = np.asarray(triangles, dtype=np.int64)
    vals = np.asarray(corner_values, dtype=np.float64)
    ny, nx = shape
    x_max, y_max = box
    inset = 1e-5 * max(x_max, y_max)
    corners = p[tri]  # (T, 3, 3)
    lo = corners.min(axis=1)
    hi = corners.max(axis=1)
    i0 = np.clip(np.ceil(lo[:, 0] / spacing - 1e-9), 0, nx - 1).astype(np.int64)
    i1 = np.clip(np.floor(hi[:, 0] / spacing + 1e-9), 0, nx - 1).astype(np.int64)
    j0 = np.clip(np.ceil(lo[:, 1] / spacing - 1e-9), 0, ny - 1).astype(np.int64)
    j1 = np.clip(np.floor(hi[:, 1] / spacing + 1e-9), 0, ny - 1).astype(np.int64)
    # A node on the box's outer edge is sampled just inside it, so the triangles along
    # that edge must reach the last row or column too.
    i1 = np.where(hi[:, 0] >= x_max - inset, nx - 1, i1)
    j1 = np.where(hi[:, 1] >= y_max - inset, ny - 1, j1)
    bw, bh = i1 - i0 + 1, j1 - j0 + 1
    live = (bw > 0) & (bh > 0)
    big = live & (bw * bh > _BIG_TRIANGLE_NODES)
    small = np.flatnonzero(live & ~big)

    ids, zs, vs = [], [], []
    if len(small):
        for dj in range(int(bh[small].max())):
            for di in range(int(bw[small].max())):
                sel = small[(di < bw[small]) & (dj < bh[small])]
                f, z, v = _candidates(
                    p, tri, vals, sel, i0[sel] + di, j0[sel] + dj, spacing, nx, x_max, y_max, inset
                )
                ids.append(f)
                zs.append(z)
                vs.append(v)
    for t in np.flatnonzero(big):
        jj, ii = np.mgrid[j0[t] : j1[t] + 1, i0[t] : i1[t] + 1]
        sel = np.full(ii.size, t)
        f, z, v = _candidates(
            p, tri, vals, sel, ii.ravel(), jj.ravel(), spacing, nx, x_max, y_max, inset
        )
        ids.append(f)
        zs.append(z)
        vs.append(v)

    values = np.zeros(ny * nx)
    hit = np.zeros(ny * nx, dtype=bool)
    if ids:
        f = np.concatenate(ids)
        z = np.concatenate(zs)
        v = np.concatenate(vs)
        if len(f):
            order = np.lexsort((z, f))  # by node, then height: the last of a node is on top
            f, v = f[order], v[order]
            last = np.r_[f[1:] != f[:-1], True]
            values[f[last]] = v[last]
            hit[f[last]] = True
    return values.reshape(ny, nx), hit.reshape(ny, nx)
