"""Falcon's privileged A* baseline: follow the shortest path, blind to people (``astar_policy.py``).

Stop when the goal is within 0.2 m; go forward when the heading error to the next path point is
below 15°, otherwise turn towards it; after three alternating turns force a forward step (this
breaks the left-right dithering of a discrete follower). The next path point comes from the
goal's fast-marching field (``geodesic.next_waypoint``), our stand-in for Falcon's
``oracle_shortest_path_sensor``.
"""

from __future__ import annotations

import math

import numpy as np

from huma.actions import Action
from huma.policies.base import PolicyBase
from huma.sim import geodesic
from huma.sim.episodes import wrap_angle

LOOKAHEAD_M = 3.0
"""How far (m) down the goal field ``next_path_point`` looks for the next path point: 60 cells of
the built-in 5 cm maps, and the same distance on finer or coarser grids (docs/benchmark.md, issue 32)."""


def lookahead_cells(resolution: float) -> int:
    """``LOOKAHEAD_M`` as a number of descent steps on a grid of ``resolution`` m cells."""
    return max(1, round(LOOKAHEAD_M / resolution))


def next_path_point(state, field: geodesic.GeodesicField | None = None) -> np.ndarray:
    """The next point of the robot's shortest path to the goal (world frame).

    ``field`` replaces the goal's geodesic field (the teacher's detours around people).
    """
    s = state.scene
    field = goal_field(state) if field is None else field
    x, y, ok = geodesic.next_waypoint(
        field.values, field.row0, field.col0, s.navigable, s.resolution, s.origin[0], s.origin[1],
        float(state.robot_position[0]), float(state.robot_position[1]), lookahead_cells(s.resolution),
    )
    near_goal = np.hypot(*(state.goal_position - state.robot_position)) < 1.0
    if near_goal or not ok:
        return state.goal_position
    return np.array([x, y])


def goal_field(state) -> geodesic.GeodesicField:
    """The world's geodesic field to the goal, else the scene's (a state built outside a world)."""
    if state.goal_field is not None:
        return state.goal_field
    return state.scene.geodesic_field(state.goal_position)


def heading_error(state, target: np.ndarray) -> float:
    d = target - state.robot_position
    return wrap_angle(math.atan2(d[1], d[0]) - state.robot_yaw)


class AStarPolicy(PolicyBase):
    """The ``astar`` baseline."""

    name = "astar"

    def __init__(self, stop_distance: float = 0.2, turn_threshold_deg: float = 15.0):
        self.stop_distance = stop_distance
        self.turn_threshold = math.radians(turn_threshold_deg)
        self.history: list[Action] = []

    def reset(self, env_info: dict) -> None:
        self.history = []

    def _remember(self, action: Action) -> Action:
        self.history = (self.history + [action])[-3:]
        return action

    def steer(self, state, target: np.ndarray) -> Action:
        """Steer towards a world point (:meth:`turn_towards` its heading error)."""
        return self.turn_towards(heading_error(state, target))

    def turn_towards(self, err: float) -> Action:
        """Forward within the turn threshold, else turn; three alternating turns force forward."""
        if abs(err) < self.turn_threshold:
            return self._remember(Action.FORWARD)
        h = self.history
        if len(h) == 3 and h[0] == h[2] != h[1] and set(h) == {Action.LEFT, Action.RIGHT}:
            return self._remember(Action.FORWARD)
        return self._remember(Action.LEFT if err > 0 else Action.RIGHT)

    def act(self, obs: dict, info: dict) -> Action:
        state = info["world"]
        if info["geodesic_to_goal"] <= self.stop_distance:
            return self._remember(Action.STOP)
        return self.steer(state, next_path_point(state))
