"""The search heuristic: h = max(terrain-aware 2-D cost-to-go, non-holonomic distance) [s],
both in the units of the edge cost (``cost.edge_cost``: seconds of travel plus penalties).

**2-D cost-to-go** (:class:`CostToGo`), as Hybrid A*'s holonomic-with-obstacles heuristic,
plus what the scene already says about the terrain. The map is divided into square
cells (``heuristic_cell``, coarser on big maps so that there are at most
``_MAX_CELLS``); the rover is placed by the batched placement kernel at every cell
centre for ``heuristic_headings`` headings in [0, π) (the footprint is front/back
symmetric). A cell is blocked when no heading passes the geometric filter of the
search (map, keep-out, static tilt, stability, clearance, wheels on the ground). A free
cell costs ``rate`` seconds per metre: 1 / cruise speed plus the edge cost's tilt term
(``w_tilt`` × the smallest placed tilt [deg] per ``primitive_length``), times the
friction prior's multiplier. The friction prior compares the quasi-static slope demand
tan α of the placed chassis with the smallest μ under its six wheels, at the best
heading: a cell where the rover cannot be held (tan α ≥ μ) costs ``friction_prior``
times as much, and the multiplier grows linearly from 1 at tan α = ``_PRIOR_ONSET`` μ.
It is a cost, not a block: the physics decides. A Dijkstra from the goal region over the
16-connected grid (``scipy.sparse.csgraph``) gives the cost-to-go of every cell.

**Region** (:func:`build_cost_to_go`). A map whose whole grid fits ``_MAX_CELLS`` cells
of ``heuristic_cell`` (up to 64 m x 64 m at 0.5 m: every bundled 40 m scene) is covered
whole, as before. On a larger map only a band is: the cells whose centres lie within a
half width w of the start–goal segment (a capsule), on the whole map's cell lattice
(cell (i, j) centred at ((i + ½) cell, (j + ½) cell) from the map's corner), inside its
axis-aligned bounding box, which is what the arrays span. w starts at
max(``_BAND_MIN_M``, ``_BAND_FRACTION`` × the start–goal distance); the cell is
``heuristic_cell``, or coarser so that the band holds at most ``_MAX_CELLS`` cells, so
a longer route costs coarser cells, not more time. When the start's cell has no finite
cost inside the band (a wall across it), w doubles and the band is rebuilt, at most
``_BAND_GROWTHS`` times; a band that would contain the whole map is the whole map.
Outside the band nothing is known: the 2-D term there is the straight-line bound
(distance to the tolerance disc over the cruise speed), which the non-holonomic term
already dominates, a free cell the band's Dijkstra did not reach (the way to it may
leave the band) gets the same, ``along`` counts the cruise rate and ``worst_hold`` 0.
The open list therefore keeps every node outside the band, with an admissible h
(smaller than the band's h beside it, so the search may look there, never blocked);
only the whole map calls a free, disconnected cell unreachable.

**Non-holonomic distance** (:func:`nonholonomic`): the Dubins length to the goal (Reeds–
Shepp when reverse is allowed: never longer, so the max stays a bound), less the goal's
position tolerance, over the cruise speed.

Admissibility (h never above the true remaining cost):

- the 2-D term is a lower bound on uniform ground (keep-out zones and the map border
  only, friction that holds): grid costs are divided by the largest excess of a
  16-connected path over a straight line (``_K16``), a pose's value is taken from its
  cell centre less the cost of the way from the pose to the centre, and the goal cells
  are seeded with their distance to the tolerance disc;
- inside a band (not the whole map) the Dijkstra only sees the band: a cell whose
  cheapest way leaves it gets the cost of the best way inside, an over-estimate that the
  band's growth keeps to cells near its edge, away from the start–goal route;
- it is *not* a bound where the friction prior applies (the physics may carry the rover
  across), where the tilt term uses the placed rather than the simulated tilt, next to
  obstacles (the clearance factor; and blocked cells a rover between two cell centres
  could pass), or where a
  pose lies in a blocked or disconnected cell (then it is the straight-line bound plus
  ``UNREACHABLE_S``, so the search stays complete);
- the non-holonomic term samples the goal's heading tolerance at three headings, not the
  whole interval, and the Kanayama law's k_x term lets the simulated rover exceed the
  cruise speed briefly; both make it slightly optimistic in principle, rarely by more
  than a few tenths of a second;
- the failure penalty (``cost.priority``) and the lazy edge estimates are not part of h.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..params import PlannerParams
from ..scene.shapes import friction_map
from ..terrain.model import TerrainModel
from ..vehicle.model import VehicleModel
from ..vehicle.placement import Placer
from .checks import placement_failures
from .cost import _wrap
from .dubins import dubins_shortest
from .reeds_shepp import reeds_shepp_length

__all__ = ["UNREACHABLE_S", "CostToGo", "build_cost_to_go", "nonholonomic", "pivot_distance"]

# The most cells of the 2-D grid (whole map or band): 128 x 128, so that a 64 m x 64 m
# map keeps 0.5 m cells and the build stays within about a second on two cores (about
# 9 µs of placement per configuration and heading).
_MAX_CELLS = 128 * 128
# The band's first half width [m]: at least _BAND_MIN_M, else this share of the
# start–goal distance (15 m on a 300 m route: room for a detour round a crater rim
# without the cell budget coarsening the cells past 0.8 m).
_BAND_MIN_M = 10.0
_BAND_FRACTION = 0.05
# How many times the band's half width may double before the search starts with it.
_BAND_GROWTHS = 3
# A 16-connected grid path exceeds the straight line by at most 1 / cos(θ/2), θ the
# widest angle between neighbouring directions (atan(1/2) = 26.57°).
_K16 = 1.0 / math.cos(0.5 * math.atan(0.5))
# The friction prior starts to cost at this fraction of the holding limit tan α = μ.
_PRIOR_ONSET = 0.5
# Cost factor of a free cell next to a blocked one (the route's clearance).
_CLEARANCE_FACTOR = 1.25
# Added to the straight-line bound for a pose the grid calls blocked or disconnected [s].
UNREACHABLE_S = 1000.0
# 16 neighbours (di, dj) and, for the knight moves, the two cells they pass between.
_STEPS = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]


@dataclass
class CostToGo:
    """The 2-D cost-to-go to the goal region over a grid of square cells.

    The arrays span the region's bounding box: local cell (i, j) is the map lattice's cell
    (i + i0, j + j0), centred at ((i + i0 + ½) cell, (j + j0 + ½) cell) [m] (``origin``
    (i0, j0) is (0, 0) for the whole map). Cells of the box outside the region (``inside``
    False) are unknown: not blocked, cost inf, the fallback rate (module docstring).

    Attributes:
        cell: cell size [m].
        cost: cost-to-go of each cell centre [s], (ny, nx); inf where blocked, not
            connected to the goal, or outside the region.
        rate: cost of crossing each cell [s/m], (ny, nx); inf where blocked.
        blocked: no heading passes the geometric filter, (ny, nx) bool (False outside).
        hold_ratio: slope demand over friction tan α / μ at the best heading, (ny, nx);
            inf where blocked, 0 outside the region.
        multiplier: the friction prior's factor on ``rate`` [-], (ny, nx).
        base_rate: what the edge cost counts per metre of the cell [s/m] (travel time
            and tilt term: no prior, no clearance), (ny, nx); inf where blocked.
        build_s: wall time of the build [s] (placement, prior and Dijkstra, every band
            tried).
        placements: configurations placed [-] (the last region's).
        predecessor: the next cell (local flat index j·nx + i) on the cheapest way from
            each cell to the goal region, (ny, nx); -1 where none, ``cost.size`` where
            the cell is a goal cell.
        origin: (i0, j0), the map lattice cell of local cell (0, 0).
        lattice: (nx, ny) cells of the whole map's lattice at ``cell``.
        inside: the region's cells, (ny, nx) bool; None: all (the whole map).
        fallback_rate: the rate outside the region [s/m] (1 / cruise speed).
        region: what the region is, for plan.json (kind, half width, growths, cells).
    """

    cell: float
    cost: np.ndarray
    rate: np.ndarray
    blocked: np.ndarray
    hold_ratio: np.ndarray
    multiplier: np.ndarray
    build_s: float
    placements: int
    predecessor: np.ndarray | None = None
    base_rate: np.ndarray | None = None
    goal_xy: tuple[float, float] = (0.0, 0.0)
    goal_tolerance: float = 0.0
    refinements: int = 0
    refine_s: float = 0.0
    origin: tuple[int, int] = (0, 0)
    lattice: tuple[int, int] | None = None
    inside: np.ndarray | None = None
    fallback_rate: float = 0.0
    region: dict | None = None

    @property
    def whole(self) -> bool:
        """Whether the grid covers the whole map (then nothing is unknown)."""
        return self.inside is None

    def inside_mask(self) -> np.ndarray:
        """The region's cells, (ny, nx) bool (all True on the whole map)."""
        return np.ones(self.cost.shape, bool) if self.inside is None else self.inside

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates [m]: xs (nx,), ys (ny,)."""
        ny, nx = self.cost.shape
        i0, j0 = self.origin
        return (np.arange(nx) + i0 + 0.5) * self.cell, (np.arange(ny) + j0 + 0.5) * self.cell

    def index(self, x, y):
        """Local cells (i, j) of the points (x, y) [m] and whether each is known (inside
        the region): points past the map's edge take its edge cell, as on the whole map;
        points of the lattice outside the box are unknown (their i, j clipped)."""
        ny, nx = self.cost.shape
        lx, ly = self.lattice if self.lattice is not None else (nx, ny)
        i0, j0 = self.origin
        gi = np.clip(np.floor(np.asarray(x, dtype=np.float64) / self.cell), 0, lx - 1)
        gj = np.clip(np.floor(np.asarray(y, dtype=np.float64) / self.cell), 0, ly - 1)
        i = gi.astype(np.int64) - i0
        j = gj.astype(np.int64) - j0
        known = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        i, j = np.clip(i, 0, nx - 1), np.clip(j, 0, ny - 1)
        if self.inside is not None:
            known &= self.inside[j, i]
        return i, j, known

    def fallback(self, x: float, y: float) -> float:
        """The 2-D term where the grid knows nothing [s]: the straight line to the goal's
        tolerance disc at ``fallback_rate``."""
        gx, gy = self.goal_xy
        return max(math.hypot(x - gx, y - gy) - self.goal_tolerance, 0.0) * self.fallback_rate

    def refine(self, points, radius: float, factor: float) -> None:
        """Learn from a failed rollout: the free cells whose centres lie within ``radius``
        [m] of any of ``points`` (K, 2) [m] cost ``factor`` times more (``rate``, and so
        ``along``), and the cost-to-go and its routes are solved again (milliseconds).
        The cheapest route, and with it the guided successor, then goes around where the
        physics failed; h only grows there (not admissible: the physics may succeed
        there on another heading). Cells outside the region are left as they are."""
        t0 = time.perf_counter()
        xs, ys = self.centres()
        hit = np.zeros(self.cost.shape, dtype=bool)
        for px, py in np.asarray(points, dtype=np.float64).reshape(-1, 2):
            hit |= (xs[None, :] - px) ** 2 + (ys[:, None] - py) ** 2 <= radius * radius
        free = ~self.blocked & self.inside_mask()
        hit &= free
        if not hit.any():
            return
        self.rate = np.where(hit, self.rate * factor, self.rate)
        self.multiplier = np.where(hit, self.multiplier * factor, self.multiplier)
        self.cost, self.predecessor = _solve(
            free, self.rate, self.cell, self.goal_xy, self.goal_tolerance, self.origin
        )
        self.refinements += 1
        self.refine_s += time.perf_counter() - t0

    def _ring_best(self, x: float, y: float, i: int, j: int) -> float:
        """The ring bound of ``at`` from local cell (i, j) (-inf when no cell of the ring
        has a finite cost)."""
        ny, nx = self.cost.shape
        i0, j0 = self.origin
        own = self.rate[j, i]
        best = -math.inf
        for di, dj in _RING:
            ii, jj = i + di, j + dj
            if not (0 <= ii < nx and 0 <= jj < ny):
                continue
            d = self.cost[jj, ii]
            if not math.isfinite(d):  # blocked, disconnected or outside the region
                continue
            cx, cy = (ii + i0 + 0.5) * self.cell, (jj + j0 + 0.5) * self.cell
            rate = self.rate[jj, ii] if (di, dj) == (0, 0) else max(self.rate[jj, ii], own)
            if not math.isfinite(rate):
                # The way from that centre crosses a blocked cell (x, y)'s own: its
                # cost is unknown, so it bounds nothing; the rate of the far cell does.
                rate = self.rate[jj, ii]
            best = max(best, d / _K16 - math.hypot(x - cx, y - cy) * rate)
        return best

    def reaches(self, x: float, y: float) -> bool:
        """Whether the cell of (x, y) [m] or one of its 8 neighbours has a finite
        cost-to-go: the region holds a way from there to the goal."""
        i, j, known = self.index(x, y)
        return bool(known) and self._ring_best(x, y, int(i), int(j)) > -math.inf

    def at(self, x: float, y: float) -> float:
        """Lower bound (see the module docstring) of the cost [s] from (x, y) [m] to the
        goal region; inf when neither the cell nor a neighbour reaches the goal (on the
        whole map, or in a blocked cell of a band); ``fallback`` outside the region and
        in a free cell of a band that the band's Dijkstra did not reach.

        Each of the 3 × 3 cells around gives a bound, its cost-to-go less the most the
        straight way from its centre to (x, y) can cost (the larger of its rate and that
        of the cell of (x, y)); the largest of them is the tightest."""
        i, j, known = self.index(x, y)
        if not known:
            return self.fallback(x, y)
        i, j = int(i), int(j)
        best = self._ring_best(x, y, i, j)
        if best > -math.inf:
            return max(best, 0.0)
        if self.inside is not None and not self.blocked[j, i]:
            return self.fallback(x, y)
        return math.inf

    def along(self, poses: np.ndarray, *, prior: bool = True) -> float:
        """Estimated cost [s] of driving through the sampled poses (N, 3) (x [m], y [m],
        …): each step's length times the rate of the cell at its midpoint (``prior``
        False: the base rate, the travel time and tilt term the edge cost would count;
        ``fallback_rate`` outside the region); inf when a midpoint lies in a blocked
        cell."""
        xy = np.asarray(poses, dtype=np.float64)[:, :2]
        if len(xy) < 2:
            return 0.0
        ds = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        mid = 0.5 * (xy[1:] + xy[:-1])
        i, j, known = self.index(mid[:, 0], mid[:, 1])
        rate = self.rate[j, i] if prior else self.base_rate[j, i]
        rate = np.where(known, rate, self.fallback_rate)
        # A zero-length step costs nothing, even in a blocked cell (0 * inf is NaN).
        return float(np.where(ds > 0, ds * np.where(ds > 0, rate, 0.0), 0.0).sum())

    def worst_hold(self, poses: np.ndarray) -> float:
        """The largest slope demand over friction tan α / μ (``hold_ratio``) of the cells
        the sampled poses (N, 3) (x [m], y [m], …) pass through; inf through a blocked
        cell, 0 outside the region (nothing known: the geometric check and the physics
        decide)."""
        xy = np.asarray(poses, dtype=np.float64)[:, :2]
        if not len(xy):
            return 0.0
        i, j, known = self.index(xy[:, 0], xy[:, 1])
        return float(np.where(known, self.hold_ratio[j, i], 0.0).max())

    def route(self, x: float, y: float) -> np.ndarray | None:
        """The cell centres (K, 2) [m] of the cheapest grid way from the cell of (x, y)
        to the goal region, that cell first; None when it has none (or lies outside the
        region)."""
        if self.predecessor is None:
            return None
        nx = self.cost.shape[1]
        i, j, known = self.index(x, y)
        if not known or not math.isfinite(self.cost[j, i]):
            return None
        k = int(j) * nx + int(i)
        pred = self.predecessor.ravel()
        out = []
        for _ in range(self.cost.size):
            out.append(k)
            nxt = pred[k]
            if nxt < 0 or nxt >= self.cost.size:
                break
            k = int(nxt)
        idx = np.asarray(out)
        i0, j0 = self.origin
        return np.stack(
            [(idx % nx + i0 + 0.5) * self.cell, (idx // nx + j0 + 0.5) * self.cell], axis=-1
        )


_RING = [(di, dj) for dj in (-1, 0, 1) for di in (-1, 0, 1)]


def _grid_cell(width: float, height: float, cell: float) -> float:
    """The cell size [m]: ``cell``, or coarser so that the grid has at most _MAX_CELLS."""
    return max(cell, math.sqrt(width * height / _MAX_CELLS))


def _place_parallel(placer: Placer, configs: np.ndarray, threads: int):
    """Place ``configs`` (N, 3) split over ``threads`` host threads (a Warp CPU launch
    releases the GIL); returns the placements in order."""
    if threads <= 1 or len(configs) < 2000:
        return [placer.place(configs)]
    parts = np.array_split(configs, threads)
    with ThreadPoolExecutor(threads) as pool:
        return list(pool.map(placer.place, parts))


def _concat(placements):
    """One Placement of a list of them (arrays concatenated)."""
    if len(placements) == 1:
        return placements[0]
    first = placements[0]
    kw = {k: np.concatenate([getattr(p, k) for p in placements]) for k in first.__dict__}
    return type(first)(**kw)


def _edges(free: np.ndarray, rate: np.ndarray, cell: float):
    """The 16-connected grid graph of the free cells: (rows, cols, weights), both
    directions. A step costs its length times the mean rate of its two cells; a knight
    move also needs the two cells it passes between to be free."""
    ny, nx = free.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    rows, cols, w = [], [], []
    for di, dj in _STEPS:
        # Cells (j, i) and (j + dj, i + di), both inside the grid.
        j0, j1 = max(0, -dj), min(ny, ny - dj)
        i0, i1 = max(0, -di), min(nx, nx - di)
        a = (slice(j0, j1), slice(i0, i1))
        b = (slice(j0 + dj, j1 + dj), slice(i0 + di, i1 + di))
        ok = free[a] & free[b]
        if abs(di) + abs(dj) == 3:  # knight move: the two cells it passes between
            si, sj = int(np.sign(di)), int(np.sign(dj))
            c1 = (slice(j0 + sj * (abs(dj) == 2), j1 + sj * (abs(dj) == 2)),
                  slice(i0 + si * (abs(di) == 2), i1 + si * (abs(di) == 2)))  # fmt: skip
            c2 = (slice(j0 + sj, j1 + sj), slice(i0 + si, i1 + si))
            ok &= free[c1] & free[c2]
        length = cell * math.hypot(di, dj)
        weight = length * 0.5 * (rate[a] + rate[b])
        rows.append(idx[a][ok])
        cols.append(idx[b][ok])
        w.append(weight[ok])
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    ww = np.concatenate(w)
    return np.concatenate([r, c]), np.concatenate([c, r]), np.concatenate([ww, ww])


@dataclass(frozen=True)
class _Region:
    """Cells to place: the box [i0, i0 + nx) x [j0, j0 + ny) of a map lattice of ``cell``
    [m] with (lx, ly) cells, and the box's cells in the region (None: all of them)."""

    cell: float
    i0: int
    j0: int
    nx: int
    ny: int
    lx: int
    ly: int
    inside: np.ndarray | None
    kind: str
    half_width: float = math.inf


def _whole_region(width: float, height: float, cell: float) -> _Region:
    """The whole map's lattice at ``cell`` [m] (coarser when it would exceed _MAX_CELLS)."""
    cell = _grid_cell(width, height, cell)
    nx, ny = max(1, int(math.ceil(width / cell))), max(1, int(math.ceil(height / cell)))
    return _Region(cell, 0, 0, nx, ny, nx, ny, None, "map")


def _band_region(width: float, height: float, start, goal, half_width: float, cell: float):
    """The capsule of cell centres within ``half_width`` [m] of the segment start–goal
    (module docstring), on the map lattice of ``cell`` [m] or coarser so that it holds
    at most _MAX_CELLS cells; the whole map when the capsule contains it."""
    a = np.asarray(start[:2], dtype=np.float64)
    b = np.asarray(goal[:2], dtype=np.float64)
    corners = np.array([[0.0, 0.0], [width, 0.0], [0.0, height], [width, height]])
    if (_segment_distance(corners, a, b) <= half_width).all():
        return _whole_region(width, height, cell)
    length = float(np.linalg.norm(b - a))
    # The capsule's area (unclipped: an upper bound) sets the cell, as the map's area
    # does for a whole-map grid.
    area = 2.0 * half_width * length + math.pi * half_width**2
    cell = max(cell, math.sqrt(area / _MAX_CELLS))
    lx, ly = max(1, int(math.ceil(width / cell))), max(1, int(math.ceil(height / cell)))
    lo = np.minimum(a, b) - half_width
    hi = np.maximum(a, b) + half_width
    i0 = int(np.clip(math.floor(lo[0] / cell), 0, lx - 1))
    j0 = int(np.clip(math.floor(lo[1] / cell), 0, ly - 1))
    i1 = int(np.clip(math.ceil(hi[0] / cell), i0 + 1, lx))
    j1 = int(np.clip(math.ceil(hi[1] / cell), j0 + 1, ly))
    xs = np.minimum((np.arange(i0, i1) + 0.5) * cell, width)
    ys = np.minimum((np.arange(j0, j1) + 0.5) * cell, height)
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    pts = np.stack([xx.ravel(), yy.ravel()], axis=-1)
    inside = (_segment_distance(pts, a, b) <= half_width).reshape(len(ys), len(xs))
    return _Region(cell, i0, j0, i1 - i0, j1 - j0, lx, ly, inside, "band", half_width)


def _segment_distance(pts: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance [m] of the points (N, 2) to the segment a–b."""
    ab = b - a
    den = float(ab @ ab)
    t = np.clip(((pts - a) @ ab) / den, 0.0, 1.0) if den > 0 else np.zeros(len(pts))
    return np.linalg.norm(pts - (a + t[:, None] * ab), axis=1)


def build_cost_to_go(
    terrain: TerrainModel,
    vehicle: VehicleModel,
    placer: Placer,
    params: PlannerParams,
    goal_xy: tuple[float, float],
    goal_tolerance: float,
    cruise: float,
    *,
    start_xy: tuple[float, float] | None = None,
    region: str = "auto",
    band_half_width: float | None = None,
    friction_prior: bool = True,
    clearance: bool = True,
    discs=None,
    threads: int = 2,
) -> CostToGo:
    """Build the 2-D cost-to-go of a scene (module docstring).

    Args:
        terrain, vehicle, placer: the scene's models and its placement kernel.
        params: the planner parameters (cell, headings, filter limits, cost weights).
        goal_xy: goal position (x, y) [m]; goal_tolerance: its radius [m].
        cruise: the reference speed [m/s].
        start_xy: the start (x, y) [m]: the band's other end; None: the whole map.
        region: "auto" (the whole map when its grid fits ``_MAX_CELLS`` cells of
            ``heuristic_cell``, else the band), "map" or "band".
        band_half_width: the band's first half width [m] (default: module docstring).
        friction_prior: apply the friction multiplier (off: geometry only, as a Hybrid
            A* heuristic knows it).
        clearance: cells next to blocked ones cost ``_CLEARANCE_FACTOR`` times more.
        discs: extra blocked regions (M, 3) of (x, y, radius) [m] for the chassis centre.
        threads: host threads for the placements.
    """
    if region not in ("auto", "map", "band"):
        raise ValueError(f"region must be 'auto', 'map' or 'band', not {region!r}")
    t0 = time.perf_counter()
    p = params
    width, height = terrain.heightfield.size
    small = width * height <= _MAX_CELLS * p.heuristic_cell**2
    args = (terrain, vehicle, placer, p, goal_xy, goal_tolerance, cruise)
    kw = dict(friction_prior=friction_prior, clearance=clearance, discs=discs, threads=threads)
    if start_xy is None or region == "map" or (region == "auto" and small):
        c = _build(_whole_region(width, height, p.heuristic_cell), *args, **kw)
        c.region = {"kind": "map", "cells": int(c.cost.size), "growths": 0}
    else:
        length = math.hypot(goal_xy[0] - start_xy[0], goal_xy[1] - start_xy[1])
        w = band_half_width or max(_BAND_MIN_M, _BAND_FRACTION * length)
        for growth in range(_BAND_GROWTHS + 1):
            reg = _band_region(width, height, start_xy, goal_xy, w, p.heuristic_cell)
            c = _build(reg, *args, **kw)
            cells = int(c.cost.size if reg.inside is None else reg.inside.sum())
            c.region = {
                "kind": reg.kind,
                "half_width_m": None if reg.inside is None else round(w, 6),
                "box_cells": int(c.cost.size),
                "cells": cells,
                "growths": growth,
            }
            if reg.inside is None or c.reaches(float(start_xy[0]), float(start_xy[1])):
                break
            # The start has no way to the goal inside the band: widen it, so that a wall
            # across the straight band can be passed round (the cell coarsens with it).
            w *= 2.0
    c.region["reached"] = bool(start_xy is not None and c.reaches(*map(float, start_xy[:2])))
    c.build_s = time.perf_counter() - t0
    return c


def _build(
    reg: _Region,
    terrain: TerrainModel,
    vehicle: VehicleModel,
    placer: Placer,
    p: PlannerParams,
    goal_xy,
    goal_tolerance: float,
    cruise: float,
    *,
    friction_prior: bool,
    clearance: bool,
    discs,
    threads: int,
) -> CostToGo:
    """The cost-to-go over one region (``build_cost_to_go``)."""
    width, height = terrain.heightfield.size
    cell, nx, ny = reg.cell, reg.nx, reg.ny
    xs = np.minimum((np.arange(reg.i0, reg.i0 + nx) + 0.5) * cell, width)
    ys = np.minimum((np.arange(reg.j0, reg.j0 + ny) + 0.5) * cell, height)
    nh = p.heuristic_headings
    heads = np.arange(nh) * (math.pi / nh)
    yy, xx, hh = np.meshgrid(ys, xs, heads, indexing="ij")  # (ny, nx, nh)
    configs = np.stack([xx.ravel(), yy.ravel(), hh.ravel()], axis=-1)
    inside = np.ones((ny, nx), bool) if reg.inside is None else reg.inside
    # Only the region's cells are placed (in the whole map's order on the whole map).
    sel = np.repeat(inside.ravel(), nh)
    configs = configs[sel]
    pl = _concat(_place_parallel(placer, configs, threads))

    def full(values, fill):
        """Scatter per-configuration ``values`` into (ny, nx, nh), ``fill`` outside."""
        out = np.full(ny * nx * nh, fill, dtype=np.asarray(values).dtype)
        out[sel] = values
        return out.reshape(ny, nx, nh)

    ok = full(placement_failures(pl, p, discs) == 0, False)
    # Slope demand: tan of the chassis tilt, from the body z axis's vertical component.
    q = pl.chassis_q
    nz = np.clip(1.0 - 2.0 * (q[:, 0] ** 2 + q[:, 1] ** 2), 1e-6, 1.0)
    tan_a = np.sqrt(np.maximum(1.0 - nz * nz, 0.0)) / nz
    mu = _wheel_mu(terrain, vehicle, configs)
    ratio = full(np.where(mu > 0, tan_a / np.maximum(mu, 1e-9), np.inf), np.inf)
    tilt = full(np.degrees(np.maximum(np.abs(pl.roll), np.abs(pl.pitch))), np.inf)

    free = ok.any(axis=2)
    blocked = inside & ~free
    hold = np.where(inside, np.where(ok, ratio, np.inf).min(axis=2), 0.0)
    tilt_min = np.where(ok, tilt, np.inf).min(axis=2)
    if friction_prior and p.friction_prior > 1.0:
        frac = np.clip((hold - _PRIOR_ONSET) / (1.0 - _PRIOR_ONSET), 0.0, 1.0)
        mult = 1.0 + (p.friction_prior - 1.0) * frac
    else:
        mult = np.ones_like(hold)
    fallback = 1.0 / cruise
    per_m = fallback + p.w_tilt * np.where(free, tilt_min, 0.0) / p.primitive_length
    # Cells next to a blocked one cost a little more, so that the cheapest route keeps
    # half a cell off obstacles instead of grazing them: the guided successor follows
    # it with arcs, which cut the corners a grazing route takes. Cells outside the
    # region are not blocked: they add no clearance cost.
    near = _next_to(blocked) if clearance else np.zeros_like(free)
    rate = np.where(free, mult * np.where(near, _CLEARANCE_FACTOR, 1.0) * per_m, np.inf)
    rate = np.where(inside, rate, fallback)
    base_rate = np.where(inside, np.where(free, per_m, np.inf), fallback)

    origin = (reg.i0, reg.j0)
    cost, pred = _solve(free, rate, cell, goal_xy, goal_tolerance, origin)
    return CostToGo(
        cell=cell,
        cost=cost,
        rate=rate,
        blocked=blocked,
        hold_ratio=hold,
        multiplier=mult,
        build_s=0.0,
        placements=len(configs),
        predecessor=pred,
        base_rate=base_rate,
        goal_xy=(float(goal_xy[0]), float(goal_xy[1])),
        goal_tolerance=float(goal_tolerance),
        origin=origin,
        lattice=(reg.lx, reg.ly),
        inside=reg.inside,
        fallback_rate=fallback,
    )


def _solve(
    free: np.ndarray, rate: np.ndarray, cell: float, goal_xy, goal_tolerance: float, origin=(0, 0)
):
    """Dijkstra from a virtual source joined to the free cells near the goal, each at the
    cost of its way to the tolerance disc: (cost-to-go (ny, nx) [s], predecessor (ny, nx):
    the next cell towards the goal, -1 where none, ``cost.size`` at a goal cell). ``free``
    holds only the region's free cells: the graph has no edge into anything else.
    ``origin``: the map lattice cell (i0, j0) of local cell (0, 0)."""
    ny, nx = free.shape
    n = nx * ny
    rows, cols, w = _edges(free, rate, cell)
    gx, gy = goal_xy
    jj, ii = np.nonzero(free)
    dist = np.hypot((ii + origin[0] + 0.5) * cell - gx, (jj + origin[1] + 0.5) * cell - gy)
    near = dist <= goal_tolerance + 2.0 * cell
    seeds = jj[near] * nx + ii[near]
    seed_w = np.maximum(dist[near] - goal_tolerance, 0.0) * rate[jj[near], ii[near]]
    # csgraph drops explicit zeros as missing edges: a tiny weight keeps them.
    seed_w = np.maximum(seed_w, 1e-12)
    rows = np.concatenate([rows, np.full(len(seeds), n)])
    cols = np.concatenate([cols, seeds])
    w = np.concatenate([w, seed_w])
    graph = csr_matrix((w, (rows, cols)), shape=(n + 1, n + 1))
    dist, pred = dijkstra(graph, directed=True, indices=n, return_predecessors=True)
    cost = dist[:n].reshape(ny, nx)
    # From the source, predecessors point back towards it: from a cell, towards the goal.
    pred = pred[:n].reshape(ny, nx)
    return cost, np.where(pred < 0, -1, pred)


def _next_to(blocked: np.ndarray) -> np.ndarray:
    """Cells with a blocked cell among their 8 neighbours, (ny, nx) bool."""
    out = np.zeros_like(blocked)
    ny, nx = blocked.shape
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            src = blocked[max(0, dj) : ny + min(0, dj), max(0, di) : nx + min(0, di)]
            out[max(0, -dj) : ny - max(0, dj), max(0, -di) : nx - max(0, di)] |= src
    return out


def _wheel_mu(terrain: TerrainModel, vehicle: VehicleModel, configs: np.ndarray) -> np.ndarray:
    """The smallest μ under the six wheels at each configuration (N, 3): the friction of
    the particle node nearest each wheel centre, evaluated from the scene's patches (and
    the source's own friction) at that node's coordinates, as the terrain's tiles
    evaluate it, so it equals ``terrain.mu_grid()`` there without building a tile."""
    off = vehicle.wheel_offset[:, :2]
    c, s = np.cos(configs[:, 2]), np.sin(configs[:, 2])
    wx = configs[:, None, 0] + c[:, None] * off[None, :, 0] - s[:, None] * off[None, :, 1]
    wy = configs[:, None, 1] + s[:, None] * off[None, :, 0] + c[:, None] * off[None, :, 1]
    sp = terrain.spacing
    i = np.clip(np.rint(wx / sp).astype(np.int64), 0, terrain.nx - 1)
    j = np.clip(np.rint(wy / sp).astype(np.int64), 0, terrain.ny - 1)
    x, y = i * sp, j * sp
    hf = terrain.heightfield
    base = hf.friction_at(x, y) if hf.friction is not None else terrain.friction_base
    return friction_map(base, terrain.friction_patches, x, y).min(axis=1)


def nonholonomic(
    pose,
    goal_pose,
    goal_tolerance: tuple[float, float],
    min_turn_radius: float,
    cruise: float,
    *,
    reverse: bool,
) -> float:
    """Non-holonomic lower bound [s] from ``pose`` to the goal (x [m], y [m], θ [rad]):
    the shortest Dubins (``reverse``: Reeds–Shepp) length to the goal position at the
    goal heading or either end of its tolerance, less the position tolerance, over
    ``cruise`` [m/s]. ``goal_tolerance``: (position [m], heading [rad])."""
    gx, gy, gth = goal_pose
    tol, tol_h = goal_tolerance
    best = math.inf
    start = tuple(float(v) for v in pose[:3])
    for dth in (0.0, -tol_h, tol_h):
        g = (gx, gy, gth + dth)
        if reverse:
            length = reeds_shepp_length(start, g, min_turn_radius)
        else:
            length = dubins_shortest(start, g, min_turn_radius).length
        best = min(best, length)
    return max(best - tol, 0.0) / cruise


def pivot_distance(
    pose,
    goal_pose,
    goal_tolerance: tuple[float, float],
    cruise: float,
    pivot_rate: float,
    *,
    reverse: bool,
    reverse_penalty: float = 0.0,
) -> float:
    """Time [s] of the simplest way into the goal region for a rover that turns on the
    spot: turn to face the goal position (or away from it, ``reverse``), drive the
    straight line to its tolerance disc at ``cruise`` [m/s] (reverse metres weighted by
    1 + ``reverse_penalty``), turn to the goal heading's tolerance; the turns at
    ``pivot_rate`` [rad/s], with no ramps. A turn inside the disc needs no drive, and a
    heading inside the tolerance no turn. It is the nominal time of a real motion, not a
    lower bound; ``Guide.h`` takes the smaller of it and ``nonholonomic``."""
    gx, gy, gth = goal_pose
    tol, tol_h = goal_tolerance
    dx, dy = gx - pose[0], gy - pose[1]
    d = math.hypot(dx, dy)
    th = float(pose[2])

    def turn(a: float) -> float:
        return abs(_wrap(a))

    def final(heading: float) -> float:
        return max(turn(gth - heading) - tol_h, 0.0) / pivot_rate

    if d <= tol:
        return final(th)
    bearing = math.atan2(dy, dx)
    drive = (d - tol) / cruise
    best = turn(bearing - th) / pivot_rate + drive + final(bearing)
    if reverse:
        back = turn(bearing + math.pi - th) / pivot_rate
        best = min(best, back + drive * (1.0 + reverse_penalty) + final(bearing + math.pi))
    return best
