"""The route sensor: the next points of the robot's route to the goal, in the robot frame.

A deployed robot has a map and a global planner (Nav2's planner server, move_base); the learned
part is the local controller that handles people. The ``route`` observation gives the RL policy
what such a robot has (docs/rl.md, "The route policy"):

    route = [x₁, y₁, x₂, y₂, x₃, y₃, x₄, y₄, L]

where (xₖ, yₖ) is the point ``ROUTE_LOOKAHEADS[k]`` = 0.5, 1, 2 and 4 m along the route, in the
robot frame (x forward, y to the left, metres), and L is the remaining route length (m). Points
past the goal are the goal.

Where the route comes from is the caller's business; this module turns each source into the
same vector:

* a geodesic distance field to the goal (the scene's known map in the simulator, an
  ``OccupancyGrid`` on a robot, or the map built online from depth): :func:`route_from_field`.
  "k m along the route" is where the field has fallen by k m on the field's steepest descent,
  so no path is stored and a step costs a walk of 4 m of cells;
* a path (``nav_msgs/Path``, Nav2's planner output): :func:`route_from_path`, by arc length from
  the path point nearest the robot.

A field planned on a map that grows (the explorer's belief, the online map) is replanned only
when a new obstacle touches the route ahead: :func:`path_touches`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from huma.sim import geodesic

ROUTE_LOOKAHEADS = (0.5, 1.0, 2.0, 4.0)
"""Distances (m) along the route of the sensor's points."""
ROUTE_SIZE = 2 * len(ROUTE_LOOKAHEADS) + 1
"""Length of the ``route`` observation: the points, then the remaining route length."""
MAX_ROUTE_LENGTH = 1000.0
"""The remaining length reported when no route is known (the observation space's bound)."""
_LOOKAHEADS = np.array(ROUTE_LOOKAHEADS)
PATH_CHECK_CELLS = 2000
"""The descent path is followed at most this far (cells) when checking it for new obstacles."""


@njit(cache=True)
def field_route_points(values, row0, col0, rows, cols, resolution, ox, oy, x, y, remaining, lookaheads, gx, gy):
    """World points at ``lookaheads`` metres along a windowed field's steepest descent from (x, y)
    (``geodesic.GeodesicField``'s arrays; ``rows`` x ``cols`` is the whole grid).

    ``remaining`` is the field's value at (x, y). A point whose lookahead reaches the goal, or
    lies past where the descent ends, is the goal (gx, gy). Returns (points (K, 2), ok); ``ok``
    is False when (x, y) is off the field or on no finite cell of it.
    """
    k_count = lookaheads.shape[0]
    out = np.empty((k_count, 2))
    for k in range(k_count):
        out[k, 0] = gx
        out[k, 1] = gy
    j = int(np.floor((x - ox) / resolution))
    i = int(np.floor((y - oy) / resolution))
    if i < 0 or j < 0 or i >= rows or j >= cols or not np.isfinite(remaining):
        return out, False
    if not np.isfinite(geodesic.field_value(values, row0, col0, i, j)):
        i, j = geodesic.lowest_neighbour(values, row0, col0, i, j, np.inf)
        if not np.isfinite(geodesic.field_value(values, row0, col0, i, j)):
            return out, False
    k_last = k_count  # lookaheads are increasing: points k_last.. lie past the goal
    while k_last > 0 and remaining - lookaheads[k_last - 1] <= 0.0:
        k_last -= 1
    k = 0  # walk down the field until each point before the goal is reached
    ci, cj = i, j
    while k < k_last:
        target = remaining - lookaheads[k]
        here = geodesic.field_value(values, row0, col0, ci, cj)
        if here <= target:
            out[k, 0] = ox + (cj + 0.5) * resolution
            out[k, 1] = oy + (ci + 0.5) * resolution
            k += 1
            continue
        ni, nj = geodesic.lowest_neighbour(values, row0, col0, ci, cj, here)
        if ni == ci and nj == cj:
            break  # the descent ends (the goal's cell): the rest stay the goal
        ci, cj = ni, nj
    return out, True


@njit(cache=True)
def path_touches(values, row0, col0, fresh, res, ox, oy, x, y, radius, max_cells):
    """Whether the steepest-descent path of a windowed field (``geodesic.GeodesicField``'s arrays)
    from (x, y) passes within ``radius`` of a ``fresh`` cell (or cannot be followed at all, so a
    re-plan is due anyway)."""
    rows, cols = fresh.shape
    ci = int(math.floor((y - oy) / res))
    cj = int(math.floor((x - ox) / res))
    if ci < 0 or cj < 0 or ci >= rows or cj >= cols:
        return True
    k = int(math.ceil(radius / res))
    for _ in range(max_cells):
        for di in range(-k, k + 1):
            for dj in range(-k, k + 1):
                ni, nj = ci + di, cj + dj
                near = (di * di + dj * dj) * res * res <= radius * radius
                if near and 0 <= ni < rows and 0 <= nj < cols and fresh[ni, nj]:
                    return True
        here = geodesic.field_value(values, row0, col0, ci, cj)
        if not math.isfinite(here):
            return True
        bi, bj = geodesic.lowest_neighbour(values, row0, col0, ci, cj, here)
        if bi == ci and bj == cj:
            return False  # reached the goal's basin
        ci, cj = bi, bj
    return False


def to_robot_frame(points: np.ndarray, position, yaw: float) -> np.ndarray:
    """World points (K, 2) in the robot frame: x forward, y to the left."""
    rel = np.asarray(points, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]], axis=1)


def route_vector(points_world: np.ndarray, remaining: float, position, yaw: float) -> np.ndarray:
    """The ``route`` observation from the route's world points and its remaining length."""
    rel = to_robot_frame(points_world, position, yaw)
    remaining = min(float(remaining), MAX_ROUTE_LENGTH) if np.isfinite(remaining) else MAX_ROUTE_LENGTH
    return np.concatenate([rel.reshape(-1), [remaining]]).astype(np.float32)


def straight_route(goal, position, yaw: float) -> np.ndarray:
    """The route when none is known: every point is the goal, L the straight-line distance."""
    goal = np.asarray(goal, dtype=np.float64)
    points = np.repeat(goal[None], len(ROUTE_LOOKAHEADS), axis=0)
    return route_vector(points, float(np.hypot(*(goal - np.asarray(position, dtype=np.float64)))), position, yaw)


def route_from_field(field: geodesic.GeodesicField, goal, position, yaw: float,
                     remaining: float | None = None) -> tuple[np.ndarray, bool]:
    """The ``route`` observation on a geodesic distance field to ``goal`` (``distance_field``).

    ``remaining`` is the field at the robot when the caller has it already. Returns (route, ok);
    where the robot is on no finite cell of the field, the route is :func:`straight_route` and
    ok is False, so the caller can say so and replan.
    """
    x, y = float(position[0]), float(position[1])
    if remaining is None:
        remaining = field.sample(x, y)
    points, ok = field_route_points(field.values, field.row0, field.col0, field.shape[0], field.shape[1],
                                    float(field.resolution),
                                    float(field.origin[0]), float(field.origin[1]), x, y, float(remaining),
                                    _LOOKAHEADS, float(goal[0]), float(goal[1]))
    if not ok:
        return straight_route(goal, position, yaw), False
    return route_vector(points, remaining, position, yaw), True


def route_from_path(path: np.ndarray, position, yaw: float) -> np.ndarray:
    """The ``route`` observation along a polyline path (N, 2) whose last point is the goal.

    Arc length counts from the point of the path nearest the robot, so a path planned a few
    steps ago still gives the route ahead. A path of one point is a straight route to it.
    """
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    p = np.asarray(position, dtype=np.float64)
    if len(path) < 2:
        return straight_route(path[-1], p, yaw)
    a, b = path[:-1], path[1:]
    seg = b - a
    seg_len = np.linalg.norm(seg, axis=1)
    t = np.clip(np.einsum("ij,ij->i", p - a, seg) / np.maximum(seg_len**2, 1e-12), 0.0, 1.0)
    nearest = a + t[:, None] * seg
    k = int(np.argmin(np.linalg.norm(nearest - p, axis=1)))
    # the remaining polyline: nearest point, then the rest of the corners
    rest = np.vstack([nearest[k], path[k + 1:]])
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(rest, axis=0), axis=1))])
    total = float(cum[-1])
    points = np.empty((len(ROUTE_LOOKAHEADS), 2))
    for i, d in enumerate(ROUTE_LOOKAHEADS):
        if d >= total:
            points[i] = rest[-1]
            continue
        s = int(np.searchsorted(cum, d, side="right")) - 1
        frac = (d - cum[s]) / max(cum[s + 1] - cum[s], 1e-12)
        points[i] = rest[s] + frac * (rest[s + 1] - rest[s])
    remaining = total + float(np.linalg.norm(nearest[k] - p))
    return route_vector(points, remaining, p, yaw)
