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

**Non-holonomic distance** (:func:`nonholonomic`): the Dubins length to the goal (Reeds–
Shepp when reverse is allowed: never longer, so the max stays a bound), less the goal's
position tolerance, over the cruise speed.

Admissibility (h never above the true remaining cost):

- the 2-D term is a lower bound on uniform ground (keep-out zones and the map border
  only, friction that holds): grid costs are divided by the largest excess of a
  16-connected path over a straight line (``_K16``), a pose's value is taken from its
  cell centre less the cost of the way from the pose to the centre, and the goal cells
  are seeded with their distance to the tolerance disc;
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
from ..terrain.model import TerrainModel
from ..vehicle.model import VehicleModel
from ..vehicle.placement import Placer
from .checks import placement_failures
from .dubins import dubins_shortest
from .reeds_shepp import reeds_shepp_length

__all__ = ["UNREACHABLE_S", "CostToGo", "build_cost_to_go", "nonholonomic"]

# The most cells of the 2-D grid: 128 x 128, so that a 64 m x 64 m map keeps 0.5 m cells
# and the build stays within about a second on two cores (about 9 µs of placement per
# configuration and heading).
_MAX_CELLS = 128 * 128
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

    Attributes:
        cell: cell size [m]; cell (i, j) is centred at ((i + ½) cell, (j + ½) cell).
        cost: cost-to-go of each cell centre [s], (ny, nx); inf where blocked or not
            connected to the goal.
        rate: cost of crossing each cell [s/m], (ny, nx); inf where blocked.
        blocked: no heading passes the geometric filter, (ny, nx) bool.
        hold_ratio: slope demand over friction tan α / μ at the best heading, (ny, nx);
            inf where blocked.
        multiplier: the friction prior's factor on ``rate`` [-], (ny, nx).
        base_rate: what the edge cost counts per metre of the cell [s/m] (travel time
            and tilt term: no prior, no clearance), (ny, nx); inf where blocked.
        build_s: wall time of the build [s] (placement, prior and Dijkstra).
        placements: configurations placed [-].
        predecessor: the next cell (flat index j·nx + i) on the cheapest way from each
            cell to the goal region, (ny, nx); -1 where none, ``cost.size`` where the
            cell is a goal cell.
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

    def refine(self, points, radius: float, factor: float) -> None:
        """Learn from a failed rollout: the free cells whose centres lie within ``radius``
        [m] of any of ``points`` (K, 2) [m] cost ``factor`` times more (``rate``, and so
        ``along``), and the cost-to-go and its routes are solved again (milliseconds).
        The cheapest route, and with it the guided successor, then goes around where the
        physics failed; h only grows there (not admissible: the physics may succeed
        there on another heading)."""
        t0 = time.perf_counter()
        ny, nx = self.cost.shape
        xs = (np.arange(nx) + 0.5) * self.cell
        ys = (np.arange(ny) + 0.5) * self.cell
        hit = np.zeros((ny, nx), dtype=bool)
        for px, py in np.asarray(points, dtype=np.float64).reshape(-1, 2):
            hit |= (xs[None, :] - px) ** 2 + (ys[:, None] - py) ** 2 <= radius * radius
        hit &= ~self.blocked
        if not hit.any():
            return
        self.rate = np.where(hit, self.rate * factor, self.rate)
        self.multiplier = np.where(hit, self.multiplier * factor, self.multiplier)
        self.cost, self.predecessor = _solve(
            ~self.blocked, self.rate, self.cell, self.goal_xy, self.goal_tolerance
        )
        self.refinements += 1
        self.refine_s += time.perf_counter() - t0

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        ny, nx = self.cost.shape
        i = min(max(int(math.floor(x / self.cell)), 0), nx - 1)
        j = min(max(int(math.floor(y / self.cell)), 0), ny - 1)
        return i, j

    def at(self, x: float, y: float) -> float:
        """Lower bound (see the module docstring) of the cost [s] from (x, y) [m] to the
        goal region; inf when neither the cell nor a neighbour reaches the goal.

        Each of the 3 × 3 cells around gives a bound, its cost-to-go less the most the
        straight way from its centre to (x, y) can cost (the larger of its rate and that
        of the cell of (x, y)); the largest of them is the tightest."""
        i, j = self._cell(x, y)
        ny, nx = self.cost.shape
        own = self.rate[j, i]
        best = -math.inf
        for di, dj in _RING:
            ii, jj = i + di, j + dj
            if not (0 <= ii < nx and 0 <= jj < ny):
                continue
            d = self.cost[jj, ii]
            if not math.isfinite(d):
                continue
            cx, cy = (ii + 0.5) * self.cell, (jj + 0.5) * self.cell
            rate = self.rate[jj, ii] if (di, dj) == (0, 0) else max(self.rate[jj, ii], own)
            if not math.isfinite(rate):
                # The way from that centre crosses a blocked cell (x, y)'s own: its
                # cost is unknown, so it bounds nothing; the rate of the far cell does.
                rate = self.rate[jj, ii]
            best = max(best, d / _K16 - math.hypot(x - cx, y - cy) * rate)
        return max(best, 0.0) if best > -math.inf else math.inf

    def along(self, poses: np.ndarray, *, prior: bool = True) -> float:
        """Estimated cost [s] of driving through the sampled poses (N, 3) (x [m], y [m],
        …): each step's length times the rate of the cell at its midpoint (``prior``
        False: the base rate, the travel time and tilt term the edge cost would count);
        inf when a midpoint lies in a blocked cell."""
        xy = np.asarray(poses, dtype=np.float64)[:, :2]
        if len(xy) < 2:
            return 0.0
        ds = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        mid = 0.5 * (xy[1:] + xy[:-1])
        ny, nx = self.rate.shape
        i = np.clip(np.floor(mid[:, 0] / self.cell).astype(np.int64), 0, nx - 1)
        j = np.clip(np.floor(mid[:, 1] / self.cell).astype(np.int64), 0, ny - 1)
        rate = self.rate[j, i] if prior else self.base_rate[j, i]
        # A zero-length step costs nothing, even in a blocked cell (0 * inf is NaN).
        return float(np.where(ds > 0, ds * np.where(ds > 0, rate, 0.0), 0.0).sum())

    def worst_hold(self, poses: np.ndarray) -> float:
        """The largest slope demand over friction tan α / μ (``hold_ratio``) of the cells
        the sampled poses (N, 3) (x [m], y [m], …) pass through; inf through a blocked
        cell."""
        xy = np.asarray(poses, dtype=np.float64)[:, :2]
        ny, nx = self.rate.shape
        i = np.clip(np.floor(xy[:, 0] / self.cell).astype(np.int64), 0, nx - 1)
        j = np.clip(np.floor(xy[:, 1] / self.cell).astype(np.int64), 0, ny - 1)
        return float(self.hold_ratio[j, i].max()) if len(xy) else 0.0

    def route(self, x: float, y: float) -> np.ndarray | None:
        """The cell centres (K, 2) [m] of the cheapest grid way from the cell of (x, y)
        to the goal region, that cell first; None when it has none."""
        if self.predecessor is None:
            return None
        nx = self.cost.shape[1]
        i, j = self._cell(x, y)
        k = j * nx + i
        if not math.isfinite(self.cost[j, i]):
            return None
        pred = self.predecessor.ravel()
        out = []
        for _ in range(self.cost.size):
            out.append(k)
            nxt = pred[k]
            if nxt < 0 or nxt >= self.cost.size:
                break
            k = int(nxt)
        idx = np.asarray(out)
        return np.stack([(idx % nx + 0.5) * self.cell, (idx // nx + 0.5) * self.cell], axis=-1)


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


def build_cost_to_go(
    terrain: TerrainModel,
    vehicle: VehicleModel,
    placer: Placer,
    params: PlannerParams,
    goal_xy: tuple[float, float],
    goal_tolerance: float,
    cruise: float,
    *,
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
        friction_prior: apply the friction multiplier (off: geometry only, as a Hybrid
            A* heuristic knows it).
        clearance: cells next to blocked ones cost ``_CLEARANCE_FACTOR`` times more.
        discs: extra blocked regions (M, 3) of (x, y, radius) [m] for the chassis centre.
        threads: host threads for the placements.
    """
    t0 = time.perf_counter()
    p = params
    width, height = terrain.heightfield.size
    cell = _grid_cell(width, height, p.heuristic_cell)
    nx, ny = max(1, int(math.ceil(width / cell))), max(1, int(math.ceil(height / cell)))
    xs = np.minimum((np.arange(nx) + 0.5) * cell, width)
    ys = np.minimum((np.arange(ny) + 0.5) * cell, height)
    nh = p.heuristic_headings
    heads = np.arange(nh) * (math.pi / nh)
    yy, xx, hh = np.meshgrid(ys, xs, heads, indexing="ij")  # (ny, nx, nh)
    configs = np.stack([xx.ravel(), yy.ravel(), hh.ravel()], axis=-1)
    pl = _concat(_place_parallel(placer, configs, threads))
    ok = (placement_failures(pl, p, discs) == 0).reshape(ny, nx, nh)

    # Slope demand: tan of the chassis tilt, from the body z axis's vertical component.
    q = pl.chassis_q
    nz = np.clip(1.0 - 2.0 * (q[:, 0] ** 2 + q[:, 1] ** 2), 1e-6, 1.0)
    tan_a = np.sqrt(np.maximum(1.0 - nz * nz, 0.0)) / nz
    mu = _wheel_mu(terrain, vehicle, configs)
    ratio = np.where(mu > 0, tan_a / np.maximum(mu, 1e-9), np.inf).reshape(ny, nx, nh)
    tilt = np.degrees(np.maximum(np.abs(pl.roll), np.abs(pl.pitch))).reshape(ny, nx, nh)

    free = ok.any(axis=2)
    hold = np.where(ok, ratio, np.inf).min(axis=2)
    tilt_min = np.where(ok, tilt, np.inf).min(axis=2)
    if friction_prior and p.friction_prior > 1.0:
        frac = np.clip((hold - _PRIOR_ONSET) / (1.0 - _PRIOR_ONSET), 0.0, 1.0)
        mult = 1.0 + (p.friction_prior - 1.0) * frac
    else:
        mult = np.ones_like(hold)
    per_m = 1.0 / cruise + p.w_tilt * np.where(free, tilt_min, 0.0) / p.primitive_length
    # Cells next to a blocked one cost a little more, so that the cheapest route keeps
    # half a cell off obstacles instead of grazing them: the guided successor follows
    # it with arcs, which cut the corners a grazing route takes.
    near = _next_to(~free) if clearance else np.zeros_like(free)
    rate = np.where(free, mult * np.where(near, _CLEARANCE_FACTOR, 1.0) * per_m, np.inf)

    cost, pred = _solve(free, rate, cell, goal_xy, goal_tolerance)
    return CostToGo(
        cell=cell,
        cost=cost,
        rate=rate,
        blocked=~free,
        hold_ratio=hold,
        multiplier=mult,
        build_s=time.perf_counter() - t0,
        placements=len(configs),
        predecessor=pred,
        base_rate=np.where(free, per_m, np.inf),
        goal_xy=(float(goal_xy[0]), float(goal_xy[1])),
        goal_tolerance=float(goal_tolerance),
    )


def _solve(free: np.ndarray, rate: np.ndarray, cell: float, goal_xy, goal_tolerance: float):
    """Dijkstra from a virtual source joined to the free cells near the goal, each at the
    cost of its way to the tolerance disc: (cost-to-go (ny, nx) [s], predecessor (ny, nx):
    the next cell towards the goal, -1 where none, ``cost.size`` at a goal cell)."""
    ny, nx = free.shape
    n = nx * ny
    rows, cols, w = _edges(free, rate, cell)
    gx, gy = goal_xy
    jj, ii = np.nonzero(free)
    dist = np.hypot((ii + 0.5) * cell - gx, (jj + 0.5) * cell - gy)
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
    """The smallest μ under the six wheels at each configuration (N, 3), from the
    terrain's friction grid at the node nearest each wheel centre."""
    off = vehicle.wheel_offset[:, :2]
    c, s = np.cos(configs[:, 2]), np.sin(configs[:, 2])
    wx = configs[:, None, 0] + c[:, None] * off[None, :, 0] - s[:, None] * off[None, :, 1]
    wy = configs[:, None, 1] + s[:, None] * off[None, :, 0] + c[:, None] * off[None, :, 1]
    sp = terrain.spacing
    i = np.clip(np.rint(wx / sp).astype(np.int64), 0, terrain.nx - 1)
    j = np.clip(np.rint(wy / sp).astype(np.int64), 0, terrain.ny - 1)
    return terrain.mu_grid()[j, i].min(axis=1)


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
