"""Geodesic distances and shortest paths on a boolean navigability grid.

Falcon measures success, SPL and the progress reward with navmesh geodesic distances. Here the
navmesh is a 5 cm grid, and distances come from two tools:

* ``distance_field``: a scikit-fmm fast-marching field from a goal point, sub-cell accurate
  (the zero level set is a small circle around the goal, so the field is the Euclidean distance
  near the goal and the geodesic distance elsewhere), on the window of the grid it needs
  (``GeodesicField``). One field per episode goal gives O(1) look-ups for SPL, success and the
  reward.
* ``grid_path``: an 8-connected A* with octile costs, then line-of-sight string pulling, which
  gives near-geometric polyline paths (path corners, like navmesh paths) for the A* baseline and
  the humans' waypoint walking.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
import skfmm
from numba import njit

UNREACHABLE = np.inf


ANCHOR_SLACK_CELLS = 40
"""How many cells beyond an anchored field's exact region (``distance_field``) the march still
runs, so that the fast-marching stencil near that region's rim sees the neighbours the whole map's
march sees. Measured on 21 episodes of a 2000 x 2000-cell building: 20 cells left differences of
1e-13 m, 40 none (tests/sim/test_building_scale.py checks bit equality)."""


def distance_field(
    free: np.ndarray, resolution: float, origin: tuple[float, float], goal_xy: np.ndarray,
    reach: float = np.inf, anchor_xy: np.ndarray | None = None,
) -> "GeodesicField":
    """Geodesic distance (m) from ``goal_xy`` to the centre of every cell of ``free``.

    Cells that are not free, or not connected to the goal, hold ``inf``. With a finite ``reach``
    only cells whose geodesic distance is at most ``reach`` are finite, and they hold exactly the
    values of the unbounded field: a path no longer than ``reach`` stays within ``reach`` of the
    goal in Euclidean terms, so the march runs on that square window only and stops at ``reach``
    (scikit-fmm's narrow band); the cell coordinates are those of the whole grid, so the window's
    arithmetic, and so its values, are bit for bit the whole grid's (tests/sim/test_building_scale.py).

    With an ``anchor_xy`` as well (an episode's start), only cells ``x`` with
    ``geodesic(goal, x) + |x - anchor| <= reach`` are finite: the cells of every path from the goal
    to the anchor at most ``reach`` long. Every shortest path from the goal to such a cell stays
    among such cells (for ``y`` on it, ``geodesic(goal, y) + |y - anchor|`` is at most ``x``'s), so
    the march runs inside the ellipse ``|x - goal| + |x - anchor| <= reach`` (plus
    ``ANCHOR_SLACK_CELLS``) only: on a 2000 x 2000-cell building the march took 21-23 ms instead of
    the disc's 47 (docs/benchmark.md, "Building scale").

    The result holds the window only (``GeodesicField``): a new field on a building-scale map
    neither allocates nor fills the whole grid.
    """
    rows, cols = free.shape
    empty = GeodesicField(np.full((0, 0), UNREACHABLE), 0, 0, free.shape, resolution, origin)
    slack = ANCHOR_SLACK_CELLS * resolution if anchor_xy is not None else 0.0
    window = _reach_window(free.shape, resolution, origin, goal_xy, reach, anchor_xy, slack)
    if window is None:
        return empty
    (lo_i, hi_i), (lo_j, hi_j) = window
    anchored = anchor_xy is not None and np.isfinite(reach)
    ax, ay = (float(anchor_xy[0]), float(anchor_xy[1])) if anchored else (0.0, 0.0)
    seed_radius = 0.75 * resolution
    phi, blocked, euclid, to_anchor, seeded = _march_inputs(
        free, lo_i, hi_i, lo_j, hi_j, float(origin[0]), float(origin[1]), float(resolution),
        float(goal_xy[0]), float(goal_xy[1]), anchored, ax, ay, float(reach) + slack, seed_radius)
    if not seeded:
        return empty  # the goal cell itself is blocked: no field
    narrow = {} if not np.isfinite(reach) else {"narrow": float(reach)}
    try:
        field = skfmm.distance(np.ma.MaskedArray(phi, mask=blocked), dx=resolution, order=2, **narrow)
    except ValueError:
        return empty
    values = np.ascontiguousarray(np.ma.filled(field, np.inf), dtype=np.float64)
    _march_outputs(values, blocked, euclid, to_anchor, anchored, seed_radius, float(reach))
    return GeodesicField(values, lo_i, lo_j, free.shape, resolution, origin)


@njit(cache=True)
def _march_inputs(free, lo_i, hi_i, lo_j, hi_j, ox, oy, res, gx, gy, anchored, ax, ay, limit, seed_radius):
    """``distance_field``'s level set on its window: ``phi`` (distance to the goal less the seed
    radius), the cells the march may not enter (not free, or outside the anchor's ellipse
    ``|x - goal| + |x - anchor| <= limit``), the distances to the goal and to the anchor, and
    whether any free cell lies inside the seed."""
    h, w = hi_i - lo_i, hi_j - lo_j
    phi = np.empty((h, w))
    blocked = np.empty((h, w), dtype=np.bool_)
    euclid = np.empty((h, w))
    to_anchor = np.empty((h, w) if anchored else (0, 0))
    seeded = False
    for k in range(h):
        y = oy + (lo_i + k + 0.5) * res
        for l in range(w):
            x = ox + (lo_j + l + 0.5) * res
            e = math.hypot(x - gx, y - gy)
            euclid[k, l] = e
            phi[k, l] = e - seed_radius
            out = not free[lo_i + k, lo_j + l]
            if anchored:
                a = math.hypot(x - ax, y - ay)
                to_anchor[k, l] = a
                out = out or not (e + a <= limit)
            blocked[k, l] = out
            if not out and e - seed_radius < 0:
                seeded = True
    return phi, blocked, euclid, to_anchor, seeded


@njit(cache=True)
def _march_outputs(values, blocked, euclid, to_anchor, anchored, seed_radius, reach):
    """The marched values in place: plus the seed radius, the exact distance inside the seed, and
    +inf past ``reach`` (the narrow band's rim) or past the anchor's ellipse."""
    h, w = values.shape
    for k in range(h):
        for l in range(w):
            v = values[k, l] + seed_radius
            if not blocked[k, l] and euclid[k, l] < seed_radius:
                v = euclid[k, l]
            if v > reach or (anchored and v + to_anchor[k, l] > reach):
                v = np.inf
            values[k, l] = v


def _reach_window(shape, resolution, origin, goal_xy, reach, anchor_xy=None, slack=0.0):
    """Row and column ranges of the cells within ``reach`` (m, plus the stencil's cells) of the goal,
    or, with an anchor, of the ellipse ``|x - goal| + |x - anchor| <= reach + slack``: the whole grid
    for an infinite reach, None when no cell is that close."""
    rows, cols = shape
    if not np.isfinite(reach):
        return (0, rows), (0, cols)
    centre = np.asarray(goal_xy, dtype=float)
    half_x = half_y = reach
    if anchor_xy is not None:
        a = np.asarray(anchor_xy, dtype=float)
        major = (reach + slack) / 2  # semi-axes of the ellipse with foci goal and anchor
        focal = float(np.hypot(*(a - centre))) / 2
        if major <= focal:
            return None  # the anchor is farther than reach from the goal in a straight line
        minor = np.sqrt(major**2 - focal**2)
        u = (a - centre) / (2 * focal) if focal > 0 else np.array([1.0, 0.0])
        half_x = float(np.hypot(major * u[0], minor * u[1]))
        half_y = float(np.hypot(major * u[1], minor * u[0]))
        centre = (centre + a) / 2
    fi = (centre[1] - origin[1]) / resolution
    fj = (centre[0] - origin[0]) / resolution
    hi_, hj = half_y / resolution + 3, half_x / resolution + 3
    lo_i, hi_i = max(int(np.floor(fi - hi_)), 0), min(int(np.ceil(fi + hi_)) + 1, rows)
    lo_j, hi_j = max(int(np.floor(fj - hj)), 0), min(int(np.ceil(fj + hj)) + 1, cols)
    if lo_i >= hi_i or lo_j >= hi_j:
        return None
    return (lo_i, hi_i), (lo_j, hi_j)


@dataclass(frozen=True, eq=False)
class GeodesicField:
    """Geodesic distances (m) to one goal on a window of a grid: +inf outside the window.

    ``values[k, l]`` is the distance at grid cell ``(row0 + k, col0 + l)``. Positions map to
    cells with the whole grid's ``origin`` and ``resolution``, so every read gives what the whole
    grid's field gives, bit for bit (``distance_field``).
    """

    values: np.ndarray
    row0: int
    col0: int
    shape: tuple[int, int]
    """The whole grid's (rows, cols)."""
    resolution: float
    origin: tuple[float, float]

    @classmethod
    def whole(cls, values: np.ndarray, resolution: float, origin) -> "GeodesicField":
        """A field given on every cell of its grid."""
        return cls(values, 0, 0, values.shape, resolution, (float(origin[0]), float(origin[1])))

    @property
    def window(self) -> tuple[slice, slice]:
        """The grid rows and columns ``values`` covers."""
        return (slice(self.row0, self.row0 + self.values.shape[0]),
                slice(self.col0, self.col0 + self.values.shape[1]))

    @property
    def nbytes(self) -> int:
        return self.values.nbytes

    def sample(self, x: float, y: float) -> float:
        """The distance at a world point (bilinear over finite cells; +inf off the field)."""
        return sample_field(self.values, self.row0, self.col0, self.resolution, self.origin[0], self.origin[1],
                            float(x), float(y))

    def sample_many(self, points: np.ndarray) -> np.ndarray:
        """``sample`` at each of ``points`` (N, 2)."""
        return sample_field_many(self.values, self.row0, self.col0, self.resolution, self.origin[0],
                                 self.origin[1], np.ascontiguousarray(points, dtype=np.float64))

    def at(self, i: int, j: int) -> float:
        """The value of grid cell (i, j)."""
        return float(field_value(self.values, self.row0, self.col0, int(i), int(j)))

    def dense(self) -> np.ndarray:
        """The field on the whole grid (tests and pictures; a building-scale grid is large)."""
        out = np.full(self.shape, UNREACHABLE)
        out[self.window] = self.values
        return out


@njit(cache=True)
def field_value(values: np.ndarray, row0: int, col0: int, i: int, j: int) -> float:
    """A windowed field's value at grid cell (i, j): +inf outside the window."""
    k, l = i - row0, j - col0
    if k < 0 or l < 0 or k >= values.shape[0] or l >= values.shape[1]:
        return np.inf
    return values[k, l]


@njit(cache=True)
def sample_field(values: np.ndarray, row0: int, col0: int, resolution: float, ox: float, oy: float,
                 x: float, y: float) -> float:
    """Bilinear interpolation of a cell-centred windowed field, ignoring non-finite neighbours."""
    fx = (x - ox) / resolution - 0.5
    fy = (y - oy) / resolution - 0.5
    j0 = int(np.floor(fx))
    i0 = int(np.floor(fy))
    tx = fx - j0
    ty = fy - i0
    acc = 0.0
    wsum = 0.0
    for di in range(2):
        for dj in range(2):
            v = field_value(values, row0, col0, i0 + di, j0 + dj)
            if not np.isfinite(v):
                continue
            w = (tx if dj == 1 else 1.0 - tx) * (ty if di == 1 else 1.0 - ty)
            acc += w * v
            wsum += w
    if wsum <= 1e-9:
        return np.inf
    return acc / wsum


@njit(cache=True)
def line_of_sight(free: np.ndarray, i0: int, j0: int, i1: int, j1: int) -> bool:
    """True when the straight segment between two cell centres crosses only free cells."""
    n = max(abs(i1 - i0), abs(j1 - j0)) * 2 + 1
    for k in range(n + 1):
        t = k / n
        i = int(round(i0 + (i1 - i0) * t))
        j = int(round(j0 + (j1 - j0) * t))
        if not free[i, j]:
            return False
    return True


class AStarScratch:
    """The per-cell arrays of :func:`grid_path`'s search on one grid shape, allocated once.

    A search leaves them as it found them (it resets only the cells it touched), so a path on a
    building-scale map costs the cells searched, not a fresh 4-million-cell allocation.
    """

    def __init__(self, shape: tuple[int, int]):
        n = int(shape[0]) * int(shape[1])
        self.shape = tuple(shape)
        self.cost = np.full(n, np.inf)
        self.parent = np.full(n, -1, dtype=np.int64)
        self.closed = np.zeros(n, dtype=np.bool_)


@njit(cache=True)
def _astar_cells(free, si, sj, gi, gj, g, parent, closed):
    rows, cols = free.shape
    start = si * cols + sj
    goal = gi * cols + gj
    g[start] = 0.0
    touched = [start]
    heap = [(0.0, start)]
    sqrt2 = np.sqrt(2.0)
    di_list = (-1, -1, -1, 0, 0, 1, 1, 1)
    dj_list = (-1, 0, 1, -1, 1, -1, 0, 1)
    while len(heap) > 0:
        _, cur = heapq.heappop(heap)
        if closed[cur]:
            continue
        closed[cur] = True
        if cur == goal:
            break
        ci = cur // cols
        cj = cur % cols
        for k in range(8):
            ni = ci + di_list[k]
            nj = cj + dj_list[k]
            if ni < 0 or nj < 0 or ni >= rows or nj >= cols or not free[ni, nj]:
                continue
            diagonal = di_list[k] != 0 and dj_list[k] != 0
            if diagonal and (not free[ci, nj] or not free[ni, cj]):
                continue  # no corner cutting
            nxt = ni * cols + nj
            if closed[nxt]:
                continue
            cost = g[cur] + (sqrt2 if diagonal else 1.0)
            if cost < g[nxt]:
                if g[nxt] == np.inf:
                    touched.append(nxt)
                g[nxt] = cost
                parent[nxt] = cur
                dx = abs(nj - gj)
                dy = abs(ni - gi)
                h = (dx + dy) + (sqrt2 - 2.0) * min(dx, dy)
                heapq.heappush(heap, (cost + h, nxt))
    count = 0
    if closed[goal]:
        cur = goal
        while cur != -1:
            count += 1
            cur = parent[cur]
    out = np.empty((count, 2), dtype=np.int64)
    cur = goal
    k = count - 1
    while k >= 0:
        out[k, 0] = cur // cols
        out[k, 1] = cur % cols
        k -= 1
        cur = parent[cur]
    for t in touched:  # leave the scratch arrays as the search found them
        g[t] = np.inf
        parent[t] = -1
        closed[t] = False
    return out


@njit(cache=True)
def _string_pull(free: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Keep only the corners of a cell path: the farthest visible cell, repeatedly."""
    n = cells.shape[0]
    keep = np.zeros(n, dtype=np.bool_)
    keep[0] = True
    keep[n - 1] = True
    anchor = 0
    while anchor < n - 1:
        best = anchor + 1
        for k in range(n - 1, anchor, -1):
            if line_of_sight(free, cells[anchor, 0], cells[anchor, 1], cells[k, 0], cells[k, 1]):
                best = k
                break
        keep[best] = True
        anchor = best
    return cells[keep]


def grid_path(
    free: np.ndarray, resolution: float, origin: tuple[float, float], start_xy, goal_xy,
    scratch: AStarScratch | None = None,
) -> np.ndarray:
    """Shortest any-angle path corners (m) from ``start_xy`` to ``goal_xy``, both included.

    Returns an empty (0, 2) array when no path exists or an end point is blocked. ``scratch``
    (for ``free``'s shape) saves allocating the search's arrays.
    """
    rows, cols = free.shape
    si, sj = int((start_xy[1] - origin[1]) / resolution), int((start_xy[0] - origin[0]) / resolution)
    gi, gj = int((goal_xy[1] - origin[1]) / resolution), int((goal_xy[0] - origin[0]) / resolution)
    for i, j in ((si, sj), (gi, gj)):
        if not (0 <= i < rows and 0 <= j < cols) or not free[i, j]:
            return np.empty((0, 2))
    scratch = AStarScratch(free.shape) if scratch is None else scratch
    cells = _astar_cells(free, si, sj, gi, gj, scratch.cost, scratch.parent, scratch.closed)
    if len(cells) == 0:
        return np.empty((0, 2))
    corners = _string_pull(free, cells)
    pts = np.empty((len(corners), 2))
    pts[:, 0] = origin[0] + (corners[:, 1] + 0.5) * resolution
    pts[:, 1] = origin[1] + (corners[:, 0] + 0.5) * resolution
    pts[0] = start_xy
    pts[-1] = goal_xy
    return pts


def path_length(points: np.ndarray) -> float:
    """Length of a polyline (m)."""
    if len(points) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


@njit(cache=True)
def lowest_neighbour(values, row0, col0, i, j, limit):
    """The 8-neighbour of grid cell (i, j) with the lowest windowed-field value below ``limit``,
    else (i, j)."""
    bi, bj, v = i, j, limit
    for di in range(-1, 2):
        for dj in range(-1, 2):
            ni, nj = i + di, j + dj
            here = field_value(values, row0, col0, ni, nj)
            if here < v:
                v = here
                bi, bj = ni, nj
    return bi, bj


@njit(cache=True)
def next_waypoint(values, row0, col0, free, resolution, ox, oy, x, y, lookahead_cells):
    """The farthest point, visible from (x, y), on the steepest-descent path of a windowed field.

    This plays the role of Falcon's ``oracle_shortest_path_sensor`` (the next navmesh path
    point): descend the fast-marching field greedily over 8 neighbours for up to
    ``lookahead_cells`` cells, then keep the last descent cell with line of sight.
    Returns (wx, wy, ok).
    """
    rows, cols = free.shape
    j = int(np.floor((x - ox) / resolution))
    i = int(np.floor((y - oy) / resolution))
    if i < 0 or j < 0 or i >= rows or j >= cols:
        return x, y, False
    if not np.isfinite(field_value(values, row0, col0, i, j)):
        # standing on a blocked cell (grid rounding at a wall): start from the best neighbour
        i, j = lowest_neighbour(values, row0, col0, i, j, np.inf)
        if not np.isfinite(field_value(values, row0, col0, i, j)):
            return x, y, False
    ci, cj = i, j
    best_i, best_j = i, j
    for _ in range(lookahead_cells):
        ni, nj = lowest_neighbour(values, row0, col0, ci, cj, field_value(values, row0, col0, ci, cj))
        if ni == ci and nj == cj:
            break
        ci, cj = ni, nj
        if not line_of_sight(free, i, j, ci, cj):
            break
        best_i, best_j = ci, cj
    return ox + (best_j + 0.5) * resolution, oy + (best_i + 0.5) * resolution, True


@njit(cache=True)
def sample_field_many(values: np.ndarray, row0: int, col0: int, resolution: float, ox: float, oy: float,
                      points: np.ndarray) -> np.ndarray:
    """``sample_field`` at each of ``points`` (N, 2)."""
    out = np.empty(points.shape[0])
    for k in range(points.shape[0]):
        out[k] = sample_field(values, row0, col0, resolution, ox, oy, points[k, 0], points[k, 1])
    return out
