"""The online map: an occupancy grid built from depth images and odometry, and the route on it.

The ``"online"`` source of the route sensor (``WorldConfig.route``, docs/rl.md "The route
policy") plans on what the robot has seen this episode rather than on the scene's floor plan.
The map reads only what a real robot has: the depth image in metres and the robot's pose, so the
ROS bridge can feed it camera frames and odometry unchanged.

Each depth pixel is back-projected with the camera's pinhole model (``DepthCamera``: z-depth
along the optical axis, zero pitch, the camera ``height_m`` above the floor). A point between
``floor_margin_m`` and ``obstacle_top_m`` above the floor marks its cell as an obstacle; floor
points and points above the cap (the ceiling, the top of tall walls) mark nothing. Then each
image column's horizontal ray clears the cells in front of its nearest obstacle point
(free-space carving, as occupancy mapping does with every range beam), so a person marked when
seen is erased once the same cells have been seen free in ``misses_to_clear`` frames. A pixel
at ``max_depth`` saw nothing within range: its column is cleared up to the range and marks
nothing. Unseen cells count as free, the free-space assumption of planning in unknown terrain
(Koenig & Likhachev, D* Lite), as the ``explorer`` policy does on its belief map.

``OnlineRoute`` keeps the geodesic field to the goal over the map's free space (obstacles grown by
a little more than the robot radius where there is room, by the radius in narrow passages) and
replans only when a newly marked obstacle touches the steepest-descent route ahead
(``route.path_touches``, the explorer's rule) or the robot stands on no finite cell of the
field. Measured costs are in docs/simulator.md, "The online map".
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from huma.errors import HumaError
from huma.sim import geodesic
from huma.sim.render import DepthCamera
from huma.sim.route import PATH_CHECK_CELLS, path_touches, route_from_field, straight_route


@dataclass(frozen=True)
class OnlineMapConfig:
    """Settings of the online map (lengths in metres)."""

    resolution: float = 0.1
    """Side of a map cell; independent of the scene's cells."""
    margin_m: float = 10.0
    """The map is a fixed window around the start and the goal, this much wider on every side;
    points outside it are ignored."""
    floor_margin_m: float = 0.1
    """Points lower than this above the floor are floor."""
    obstacle_top_m: float = 1.8
    """Points higher than this above the floor mark nothing (the ceiling, the top of walls)."""
    carve_margin_m: float = 0.15
    """Each column's ray clears cells up to this short of its nearest obstacle point, so a wall
    met at a grazing angle keeps its cells."""
    pixel_stride: int = 1
    """Every k-th image row and column is read."""
    misses_to_clear: int = 3
    """A marked cell is cleared once this many frames have seen through it with no hit in between
    (the clamped evidence of occupancy mapping): a ray that grazes a wall corner in a partly
    occupied cell, while the corner itself is out of view, does not erase it at once."""
    clearance_margin_m: float = 0.1
    """Routes keep this much more than the robot radius from obstacle cell centres where they
    can, and only the robot radius where that is the only way (a narrow passage): a surface may
    lie half a cell in front of the centre of the cell it marks, and a route that hugs it leads
    a follower into corners it cannot pass."""
    plan_margin_m: float = 3.0
    """A replan first plans over the box around the robot and the goal, this much wider on every
    side, and over the whole window only when that box holds no route to the robot (a smaller
    fast-marching pass: most replans stay inside the box)."""

    def __post_init__(self) -> None:
        if not self.resolution > 0:
            raise HumaError(f"OnlineMapConfig.resolution must be positive, got {self.resolution}")
        if not self.margin_m >= 0:
            raise HumaError(f"OnlineMapConfig.margin_m must be >= 0, got {self.margin_m}")
        if not 0 <= self.floor_margin_m < self.obstacle_top_m:
            raise HumaError(f"OnlineMapConfig: expected 0 <= floor_margin_m < obstacle_top_m, got "
                            f"{self.floor_margin_m} and {self.obstacle_top_m}")
        if not self.clearance_margin_m >= 0:
            raise HumaError(f"OnlineMapConfig.clearance_margin_m must be >= 0, got {self.clearance_margin_m}")
        if not self.plan_margin_m >= 0:
            raise HumaError(f"OnlineMapConfig.plan_margin_m must be >= 0, got {self.plan_margin_m}")
        if self.misses_to_clear < 1:
            raise HumaError(f"OnlineMapConfig.misses_to_clear must be >= 1, got {self.misses_to_clear}")
        if self.pixel_stride < 1:
            raise HumaError(f"OnlineMapConfig.pixel_stride must be >= 1, got {self.pixel_stride}")


@njit(cache=True)
def set_cell(obstacle, fresh, cover, disc, i, j, occupied):
    """Mark or clear cell (i, j), keeping ``cover`` up to date: ``cover[level, i, j]`` counts the
    obstacle cells within clearance ``level`` of cell (i, j); ``disc`` lists the offsets within
    the widest clearance and, per offset, the narrowest level it lies within."""
    rows, cols = obstacle.shape
    obstacle[i, j] = occupied
    fresh[i, j] = occupied
    change = 1 if occupied else -1
    for k in range(disc.shape[0]):
        ni, nj = i + disc[k, 0], j + disc[k, 1]
        if 0 <= ni < rows and 0 <= nj < cols:
            for level in range(disc[k, 2] + 1):
                cover[level, ni, nj] += change


@njit(cache=True)
def integrate_depth(depth, cols_right, rows_up, cam_h, max_depth, x, y, yaw, floor_z, top_z, carve_margin,
                    stride, keep_out, misses, res, ox, oy, obstacle, fresh, seen, evidence, cover, disc, stamp,
                    frame):
    """Mark the obstacle points of one depth frame, then carve each column's free space.

    A hit sets a cell's ``evidence`` to ``misses``; each frame whose rays carve it without a hit
    takes one off, and the cell is cleared at zero (``stamp`` is ``2 * frame`` for a cell hit in
    this frame, ``2 * frame + 1`` for one carved). Newly marked cells are also set in ``fresh``,
    cleared ones cleared there (see :func:`set_cell` for ``cover``). Nothing is marked within
    ``keep_out`` of the robot, and what was marked there is cleared. Every marked or carved cell
    is set in ``seen``. Returns (new cells, cleared cells).
    """
    n_rows, n_cols = depth.shape
    rows, cols = obstacle.shape
    fx, fy = math.cos(yaw), math.sin(yaw)
    rx, ry = math.sin(yaw), -math.cos(yaw)  # the camera's right
    no_hit = max_depth * (1.0 - 1e-6)
    n_new = 0
    n_cleared = 0
    reach = np.zeros(n_cols)
    for c in range(0, n_cols, stride):
        s = cols_right[c]
        nearest = np.inf
        farthest = 0.0
        for r in range(0, n_rows, stride):
            d = depth[r, c]
            if d >= no_hit:
                farthest = max_depth
                continue
            z = cam_h + d * rows_up[r]
            if z < floor_z:
                farthest = max(farthest, d)
                continue
            if z > top_z:
                continue
            nearest = min(nearest, d)
            px = x + d * (fx + s * rx)
            py = y + d * (fy + s * ry)
            if (px - x) ** 2 + (py - y) ** 2 < keep_out * keep_out:
                continue
            j = int(math.floor((px - ox) / res))
            i = int(math.floor((py - oy) / res))
            if i < 0 or j < 0 or i >= rows or j >= cols:
                continue
            stamp[i, j] = 2 * frame
            seen[i, j] = True
            evidence[i, j] = misses
            if not obstacle[i, j]:
                set_cell(obstacle, fresh, cover, disc, i, j, True)
                n_new += 1
        if np.isfinite(nearest):
            reach[c] = nearest - carve_margin / math.sqrt(1.0 + s * s)
        else:
            reach[c] = farthest
    for c in range(0, n_cols, stride):
        s = cols_right[c]
        dx, dy = fx + s * rx, fy + s * ry  # per unit of forward distance
        n = int(math.ceil(reach[c] * math.sqrt(1.0 + s * s) / (0.5 * res)))
        for k in range(1, n + 1):
            t = reach[c] * k / n
            j = int(math.floor((x + t * dx - ox) / res))
            i = int(math.floor((y + t * dy - oy) / res))
            if i < 0 or j < 0 or i >= rows or j >= cols:
                break  # the window is convex: the ray does not come back
            seen[i, j] = True
            if obstacle[i, j] and stamp[i, j] < 2 * frame:
                stamp[i, j] = 2 * frame + 1
                evidence[i, j] -= 1
                if evidence[i, j] == 0:
                    set_cell(obstacle, fresh, cover, disc, i, j, False)
                    n_cleared += 1
    ci = int(math.floor((y - oy) / res))
    cj = int(math.floor((x - ox) / res))
    k = int(math.ceil(keep_out / res)) + 1
    for i in range(max(0, ci - k), min(rows, ci + k + 1)):
        for j in range(max(0, cj - k), min(cols, cj + k + 1)):
            cx, cy = ox + (j + 0.5) * res, oy + (i + 0.5) * res
            if obstacle[i, j] and (cx - x) ** 2 + (cy - y) ** 2 < keep_out * keep_out:
                evidence[i, j] = 0
                set_cell(obstacle, fresh, cover, disc, i, j, False)
                n_cleared += 1
    return n_new, n_cleared


class OnlineMap:
    """An occupancy grid over a fixed window, built from depth frames and robot poses alone.

    ``obstacle`` holds the cells currently believed occupied; ``fresh`` those marked since the
    owner last called :meth:`forget_fresh`; ``seen`` those any depth pixel has marked or carved
    (an ``OccupancyGrid``'s known cells; the others are unknown, and planning takes them free).
    ``clearances`` are the obstacle growths of the planning levels (:meth:`free_space`): the
    preferred one, then the tight one, the robot radius.
    """

    def __init__(self, camera: DepthCamera, corners, robot_radius: float,
                 config: OnlineMapConfig = OnlineMapConfig()):
        self.camera = camera
        self.config = config
        self.robot_radius = float(robot_radius)
        self.clearances = (self.robot_radius + config.clearance_margin_m, self.robot_radius)
        self.resolution = config.resolution
        points = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
        low = points.min(axis=0) - config.margin_m
        size = points.max(axis=0) + config.margin_m - low
        cols, rows = (np.ceil(size / config.resolution).astype(int) + 1).tolist()
        self.origin = (float(low[0]), float(low[1]))
        self.obstacle = np.zeros((rows, cols), dtype=bool)
        self.fresh = np.zeros((rows, cols), dtype=bool)
        self.seen = np.zeros((rows, cols), dtype=bool)
        self._evidence = np.zeros((rows, cols), dtype=np.int32)
        self._cover = np.zeros((len(self.clearances), rows, cols), dtype=np.int32)
        k = int(math.ceil(self.clearances[0] / config.resolution))
        di, dj = np.mgrid[-k:k + 1, -k:k + 1]
        distance = np.hypot(di, dj) * config.resolution
        level = sum((distance <= c).astype(int) for c in self.clearances) - 1
        within = level >= 0
        self._disc = np.stack([di[within], dj[within], level[within]], axis=1).astype(np.int64)
        self._stamp = np.zeros((rows, cols), dtype=np.int64)
        self._frame = 0

    @property
    def shape(self) -> tuple[int, int]:
        return self.obstacle.shape

    def cell(self, xy) -> tuple[int, int] | None:
        """The (row, column) of ``xy``, or None outside the window."""
        i = int(math.floor((xy[1] - self.origin[1]) / self.resolution))
        j = int(math.floor((xy[0] - self.origin[0]) / self.resolution))
        rows, cols = self.shape
        return (i, j) if 0 <= i < rows and 0 <= j < cols else None

    def integrate(self, depth_m: np.ndarray, position, yaw: float) -> tuple[int, int]:
        """Add one depth frame (metres, (H, W)) seen from ``position``, ``yaw``; returns
        (newly marked cells, cleared cells)."""
        cam, cfg = self.camera, self.config
        depth = np.asarray(depth_m, dtype=np.float32)
        if depth.shape != (cam.height, cam.width):
            raise HumaError(f"online map: depth image has shape {depth.shape}, expected "
                            f"({cam.height}, {cam.width}) from the camera settings")
        self._frame += 1
        return integrate_depth(
            depth, cam.column_slopes, cam.row_slopes, cam.height_m, cam.max_depth,
            float(position[0]), float(position[1]), float(yaw), cfg.floor_margin_m, cfg.obstacle_top_m,
            cfg.carve_margin_m, cfg.pixel_stride, self.robot_radius, cfg.misses_to_clear, self.resolution,
            self.origin[0], self.origin[1], self.obstacle, self.fresh, self.seen, self._evidence, self._cover,
            self._disc, self._stamp, self._frame,
        )

    def forget_fresh(self) -> None:
        """Count every marked cell as known (after a replan has used them)."""
        self.fresh[:] = False

    def free_space(self, level: int = 0) -> np.ndarray:
        """Cells whose centre is farther than ``clearances[level]`` from every obstacle cell's
        centre, kept up to date as cells change."""
        return self._cover[level] == 0


class OnlineRoute:
    """The ``route`` observation planned on an :class:`OnlineMap` (``WorldConfig.route = "online"``).

    ``status`` says how the last route came about: ``"ok"`` (the kept field), ``"replanned"``, or
    ``"no route: ..."`` when it fell back to the straight route to the goal. ``field`` is the
    geodesic field to the goal, planned with clearance ``map.clearances[level]``; ``replans``
    counts the plans made.
    """

    def __init__(self, camera: DepthCamera, goal, start, robot_radius: float,
                 config: OnlineMapConfig = OnlineMapConfig()):
        self.goal = np.asarray(goal, dtype=np.float64)
        self.map = OnlineMap(camera, [start, goal], robot_radius, config)
        self.field: geodesic.GeodesicField | None = None
        self.level = 0
        self.status = "not observed yet"
        self.replans = 0
        self._changed_since_plan = True
        self._planned_from: tuple[int, int] | None = None

    def observe(self, depth_m: np.ndarray, position, yaw: float) -> np.ndarray:
        """Add a depth frame (metres) seen from the robot's pose; the route vector from there."""
        m = self.map
        n_new, n_cleared = m.integrate(depth_m, position, yaw)
        self._changed_since_plan |= bool(n_new or n_cleared)
        cell = m.cell(position)
        if cell is None:
            self.status = "no route: the robot is outside the online map's window"
            return straight_route(self.goal, position, yaw)
        res, (ox, oy) = m.resolution, m.origin
        x, y = float(position[0]), float(position[1])
        stranded = self.field is not None and not np.isfinite(self.field.at(*cell))
        replan = (
            self.field is None
            or (stranded and (self._changed_since_plan or cell != self._planned_from))
            or (n_new > 0 and not stranded and path_touches(
                self.field.values, self.field.row0, self.field.col0, m.fresh, res, ox, oy, x, y,
                m.clearances[self.level], PATH_CHECK_CELLS))
        )
        if replan:
            self._plan(cell)
        vector, ok = route_from_field(self.field, self.goal, position, yaw)
        if not ok:
            self.status = "no route: the goal is unreachable on the online map"
        else:
            self.status = "replanned" if replan else "ok"
        return vector

    def _plan(self, robot_cell: tuple[int, int]) -> None:
        """The field over the box around the robot and the goal, then over the whole window,
        each with the preferred clearance first and the tight one if that gives no route."""
        m, res = self.map, self.map.resolution
        goal_cell = m.cell(self.goal)  # the window is built around the goal
        k = int(math.ceil(m.config.plan_margin_m / res))
        (i0, j0) = np.maximum(np.minimum(robot_cell, goal_cell) - k, 0)
        (i1, j1) = np.minimum(np.maximum(robot_cell, goal_cell) + k + 1, m.shape)
        boxes = [(int(i0), int(j0), int(i1), int(j1))]
        if boxes[0] != (0, 0, *m.shape):
            boxes.append((0, 0, *m.shape))
        for (i0, j0, i1, j1), level in itertools.product(boxes, range(len(m.clearances))):
            free = m.free_space(level)
            free[robot_cell] = free[goal_cell] = True  # grid rounding must strand neither end
            origin = (m.origin[0] + j0 * res, m.origin[1] + i0 * res)
            box = geodesic.distance_field(free[i0:i1, j0:j1], res, origin, self.goal).dense()
            self.field = geodesic.GeodesicField(box, i0, j0, m.shape, res, m.origin)
            self.level = level
            if np.isfinite(self.field.at(*robot_cell)):
                break
        m.forget_fresh()
        self.replans += 1
        self._changed_since_plan = False
        self._planned_from = robot_cell
