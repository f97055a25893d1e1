"""The physical terrain model: particles under the surface, connectors, corridors.

Spheres of radius r sit under the surface, one per grid node, each centred at the node's
surface point moved by r along the inward normal, so the sphere touches the surface
there. A particle (a point mass with that sphere as its elastic non-penetration shell)
sits at each centre. The virtual surface that wheels feel is the union of the spheres;
``covering_max_error_m`` is the largest distance found between the real surface and the
boundary of that union.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..kernels.types import NEIGHBOR_AT_REST, NEIGHBOR_NONE, NEIGHBOR_OFFSETS
from ..scene import Scene
from ..scene.shapes import friction_map, keep_out_mask
from .heightfield import HeightField
from .surface import build_heightfield

__all__ = ["TerrainModel", "build_terrain", "covering_error", "neighbor_offsets"]

# The kernels' neighbour order (kernels.types.NEIGHBOR_DI / NEIGHBOR_DJ).
_DI = np.array([di for di, _ in NEIGHBOR_OFFSETS], dtype=np.int64)
_DJ = np.array([dj for _, dj in NEIGHBOR_OFFSETS], dtype=np.int64)


def neighbor_offsets() -> tuple[np.ndarray, np.ndarray]:
    """Grid offsets (di, dj) of the 8 neighbour connectors, in kernel order."""
    return _DI.copy(), _DJ.copy()


@dataclass
class TerrainModel:
    """Static terrain data, built once per scene.

    Attributes:
        heightfield: the surface.
        sphere_radius: particle shell radius r [m].
        particle_mass: mass of every particle [kg] (ρ · spacing² · depth).
        rest_q: particle rest positions [m], shape (ny·nx, 3), id = j·nx + i.
        mu: friction coefficient of each particle, shape (ny·nx,).
        keep_out: True where a grid node lies in a keep-out zone, shape (ny, nx).
        anchor_ke, anchor_kd, neighbor_ke, neighbor_kd: connector gains [N/m], [N·s/m].
        covering_max_error_m: covering tolerance ε measured on the surface [m].
        envelope_max_error_m: distance from the surface to the sphere union [m].
    """

    heightfield: HeightField
    sphere_radius: float
    particle_mass: float
    rest_q: np.ndarray
    mu: np.ndarray
    keep_out: np.ndarray
    anchor_ke: float
    anchor_kd: float
    neighbor_ke: float
    neighbor_kd: float
    covering_max_error_m: float = float("nan")
    envelope_max_error_m: float = float("nan")
    _node_g: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    def node_gradients(self) -> np.ndarray:
        """(−∂h/∂x, −∂h/∂y, 1) at every node of the map, (ny·nx, 3) float32: turns a
        particle's displacement into the height change of the displaced surface
        (``kernels.contact``). Computed on the first call (a bicubic over the whole
        map, tens of milliseconds) and kept: every batch's window tables read it."""
        if self._node_g is None:
            normals = self.heightfield.node_normals().reshape(-1, 3)
            self._node_g = (normals / normals[:, 2:3]).astype(np.float32)
        return self._node_g

    @property
    def nx(self) -> int:
        return self.heightfield.shape[1]

    @property
    def ny(self) -> int:
        return self.heightfield.shape[0]

    @property
    def spacing(self) -> float:
        return self.heightfield.spacing

    @property
    def particle_count(self) -> int:
        return self.nx * self.ny

    @property
    def connector_count(self) -> int:
        """Neighbour connectors (each counted once) plus one anchor per particle."""
        nx, ny = self.nx, self.ny
        axis = (nx - 1) * ny + nx * (ny - 1)
        diagonal = 2 * (nx - 1) * (ny - 1)
        return axis + diagonal + nx * ny

    def mu_grid(self) -> np.ndarray:
        return self.mu.reshape(self.ny, self.nx)

    def corridor(self, xy: np.ndarray, radius: float | np.ndarray) -> np.ndarray:
        """Global ids of the particles within ``radius`` [m] of any point of ``xy`` (M, 2).

        Rasterises one disc per point, so it costs O(M · (radius/spacing)²), independent
        of the map size. Returns sorted unique ids.
        """
        s = self.spacing
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        rad = np.broadcast_to(np.asarray(radius, dtype=np.float64), (len(xy),))
        rmax = float(rad.max()) if len(xy) else 0.0
        lo = np.floor((xy.min(axis=0) - rmax) / s).astype(int)
        hi = np.ceil((xy.max(axis=0) + rmax) / s).astype(int)
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, [self.nx - 1, self.ny - 1])
        if np.any(hi < lo):
            return np.zeros(0, dtype=np.int64)
        ii = np.arange(lo[0], hi[0] + 1)
        jj = np.arange(lo[1], hi[1] + 1)
        mask = np.zeros((len(jj), len(ii)), dtype=bool)
        gx = ii * s
        gy = jj * s
        for (px, py), r in zip(xy, rad):
            i0, i1 = np.searchsorted(gx, [px - r, px + r + 1e-12])
            j0, j1 = np.searchsorted(gy, [py - r, py + r + 1e-12])
            if i1 <= i0 or j1 <= j0:
                continue
            dx = gx[i0:i1] - px
            dy = gy[j0:j1] - py
            mask[j0:j1, i0:i1] |= dx[None, :] ** 2 + dy[:, None] ** 2 <= r * r
        jl, il = np.nonzero(mask)
        return np.sort((jl + lo[1]) * self.nx + (il + lo[0]))

    def corridor_polygon(self, points: np.ndarray) -> np.ndarray:
        """Global ids of the particles inside a polygon ``points`` (n, 2) [m] (even–odd
        rule), sorted; the alternative to ``corridor`` for a swept region given as an
        outline. Costs O(n · cells of the polygon's bounding box)."""
        from ..scene.shapes import _in_polygon

        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        s = self.spacing
        lo = np.maximum(np.floor(pts.min(axis=0) / s).astype(int), 0)
        hi = np.minimum(np.ceil(pts.max(axis=0) / s).astype(int), [self.nx - 1, self.ny - 1])
        if np.any(hi < lo):
            return np.zeros(0, dtype=np.int64)
        ii, jj = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
        inside = _in_polygon(pts, ii * s, jj * s)
        return np.sort((jj[inside] * self.nx + ii[inside]).astype(np.int64))

    def local_neighbors(self, gids: np.ndarray) -> np.ndarray:
        """Neighbour table of a corridor, shape (len(gids), 8), int32.

        Entry k of particle p is the local index of its k-th neighbour in ``gids``, -1
        when that neighbour lies outside the corridor (held at rest), or -2 when it lies
        outside the map.
        """
        gids = np.asarray(gids, dtype=np.int64)
        i = gids % self.nx
        j = gids // self.nx
        ni = i[:, None] + _DI[None, :]
        nj = j[:, None] + _DJ[None, :]
        inside = (ni >= 0) & (ni < self.nx) & (nj >= 0) & (nj < self.ny)
        ngid = np.where(inside, nj * self.nx + ni, -1)
        pos = np.searchsorted(gids, ngid)
        pos = np.clip(pos, 0, max(len(gids) - 1, 0))
        found = inside & (gids[pos] == ngid) if len(gids) else inside & False
        out = np.where(found, pos, NEIGHBOR_AT_REST)
        out = np.where(inside, out, NEIGHBOR_NONE)
        return out.astype(np.int32)


def rest_lengths(model: TerrainModel, gids: np.ndarray, neighbors: np.ndarray) -> np.ndarray:
    """Rest length [m] of each of the 8 neighbour connectors, shape (len(gids), 8); 0
    where the neighbour lies outside the map."""
    gids = np.asarray(gids, dtype=np.int64)
    i = gids % model.nx
    j = gids // model.nx
    ni = np.clip(i[:, None] + _DI[None, :], 0, model.nx - 1)
    nj = np.clip(j[:, None] + _DJ[None, :], 0, model.ny - 1)
    d = model.rest_q[nj * model.nx + ni] - model.rest_q[gids][:, None, :]
    out = np.linalg.norm(d, axis=-1)
    return np.where(neighbors == NEIGHBOR_NONE, 0.0, out)


def covering_error(
    hf: HeightField, radius: float, rest_q: np.ndarray, *, samples: int = 60000, seed: int = 0
) -> tuple[float, float]:
    """Covering tolerance of the sphere model, measured on sampled surface points [m].

    Returns:
        (covering, envelope): ``covering`` is max over samples p of min_i ||p - c_i| - r|,
        how far p is from lying on the surface of at least one sphere (the paper's
        property). ``envelope`` is the stricter distance from p to the boundary of the
        union of spheres (what a wheel feels): (min_i |p - c_i|) - r for a point outside
        every sphere, at least max_i (r - |p - c_i|) for a point inside one; it is large
        where a concave feature is sharper than the sphere radius.
    Points are drawn uniformly over the map (seeded), plus the centre of every cell of a
    sub-grid, where the gap between neighbouring spheres is largest on flat ground.
    """
    rng = np.random.default_rng(seed)
    w, h = hf.size
    s = hf.spacing
    x = rng.uniform(0.0, w, samples)
    y = rng.uniform(0.0, h, samples)
    stride = max(1, int(np.sqrt(hf.shape[0] * hf.shape[1] / max(samples, 1))))
    cx, cy = np.meshgrid(
        (np.arange(0, hf.shape[1] - 1, stride) + 0.5) * s,
        (np.arange(0, hf.shape[0] - 1, stride) + 0.5) * s,
    )
    x = np.concatenate([x, cx.ravel()])
    y = np.concatenate([y, cy.ravel()])
    z, _ = hf.height_at(x, y)
    p = np.stack([x, y, z], axis=-1)
    nx, ny = hf.shape[1], hf.shape[0]
    i0 = np.floor(x / s).astype(np.int64)
    j0 = np.floor(y / s).astype(np.int64)
    reach = int(np.ceil(radius / s)) + 1
    dmin = np.full(len(x), np.inf)
    on_one = np.full(len(x), np.inf)
    depth = np.zeros(len(x))
    for dj in range(-reach, reach + 2):
        for di in range(-reach, reach + 2):
            ii = np.clip(i0 + di, 0, nx - 1)
            jj = np.clip(j0 + dj, 0, ny - 1)
            d = np.linalg.norm(p - rest_q[jj * nx + ii], axis=-1)
            dmin = np.minimum(dmin, d)
            on_one = np.minimum(on_one, np.abs(d - radius))
            depth = np.maximum(depth, radius - d)
    envelope = np.where(dmin >= radius, dmin - radius, depth)
    return float(on_one.max()), float(envelope.max())


def build_terrain(scene: Scene, hf: HeightField | None = None, *, device: str = "cpu"):
    """Build the static :class:`TerrainModel` of a scene."""
    t = scene.terrain
    hf = hf if hf is not None else build_heightfield(scene, device=device)
    soil = t.soil
    r = soil.sphere_radius or 2.5 * t.spacing
    x, y = hf.node_xy()
    z = hf.heights
    n = hf.node_normals()
    surface = np.stack([x, y, z], axis=-1)
    rest_q = (surface - r * n).reshape(-1, 3)
    # The source's own friction (a USD mesh's primvar) replaces default_mu; the scene's
    # patches are painted over either (later entries win).
    base = hf.friction if hf.friction is not None else t.default_mu
    mu = friction_map(base, scene.friction, x, y).ravel()
    keep = keep_out_mask(scene.keep_out, x, y)
    model = TerrainModel(
        heightfield=hf,
        sphere_radius=r,
        particle_mass=soil.density * t.spacing**2 * soil.depth,
        rest_q=rest_q,
        mu=mu,
        keep_out=keep,
        anchor_ke=soil.anchor_stiffness,
        anchor_kd=soil.anchor_damping,
        neighbor_ke=soil.neighbor_stiffness,
        neighbor_kd=soil.neighbor_damping,
    )
    cov, env = covering_error(hf, r, rest_q, seed=t.seed)
    model.covering_max_error_m = cov
    model.envelope_max_error_m = env
    return model
