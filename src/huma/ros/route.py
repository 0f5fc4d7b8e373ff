"""The node's ``route`` observation from its configured source (docs/ros.md, "The route for a
route-following policy").

The vector is the simulator's (``huma.sim.route``); ``NodeConfig.route_source`` says where it
comes from:

- ``path``: the newest ``nav_msgs/Path`` (Nav2's planner server output) in the odometry frame,
  read by arc length from the point nearest the robot (``route_from_path``);
- ``map``: the geodesic field to the goal on the ``use_map`` map (``route_from_field``), as the
  simulator's ``WorldConfig.route = "known"``;
- ``online``: an ``OnlineRoute`` started at each new goal from the robot's pose and fed every
  depth frame in metres, as ``WorldConfig.route = "online"``.

A reading whose route cannot be trusted (no path yet, an empty, stale or rejected path, one
planned for another goal, a goal off the map or unreachable on it, the online map's "no route")
has no vector and says why in ``state``; the node then holds the robot still and tries again on
the next depth frame (the online map replans as it grows).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from huma.errors import InputError
from huma.ros.msgs import Path
from huma.ros.observation import Pose2D, path_points
from huma.ros.settings import NodeConfig
from huma.sim.render import DepthCamera
from huma.sim.route import route_from_field, route_from_path

PATH_GOAL_TOLERANCE_M = 0.5
"""A path ending farther than this from the goal was planned for another goal (Nav2 plans to the
goal pose itself, within its planner's tolerance)."""


@dataclass(frozen=True)
class RouteReading:
    """One ``route`` observation and the state of its source."""

    vector: Optional[np.ndarray]
    """The ``route`` observation (``ROUTE_SIZE`` float32), or None when there is no route to trust."""
    state: str
    """``ok`` (online: also ``replanned``), or why there is no route."""


class NodeRoute:
    """The route source of a ``NavigationNode``: keeps the newest path and the online map."""

    def __init__(self, config: NodeConfig):
        self.config = config
        self.state = "no decision yet"
        """The last reading's state, for the status message."""
        self._path: Optional[np.ndarray] = None
        self._path_arrival = 0
        self._path_problem = "no path received yet"
        self._online: Any = None

    def restart(self) -> None:
        """A new goal: the online map starts again from the next pose (a path is kept: it may have
        arrived just before its goal)."""
        self._online = None

    def on_path(self, msg: Path, arrival_ns: int) -> None:
        """Keep a path (``InputError`` for a wrong frame or non-finite points, after dropping the old one)."""
        topic = self.config.topics.path
        try:
            self._path = path_points(msg, self.config.frames.odom, topic)
        except InputError as error:
            self._path, self._path_problem = None, f"the last path was rejected ({error})"
            raise
        self._path_arrival = arrival_ns

    def read(self, pose: Pose2D, goal: np.ndarray, depth: np.ndarray, scene: Any, arrival_now_ns: int) -> RouteReading:
        """The route from ``pose`` to ``goal``; ``depth`` is the node's normalised (H, W, 1) frame."""
        source = self.config.route_source
        if source == "path":
            reading = self._from_path(pose, goal, arrival_now_ns)
        elif source == "map":
            reading = self._from_map(pose, goal, scene)
        else:
            reading = self._from_online(pose, goal, depth)
        self.state = reading.state
        return reading

    def _from_path(self, pose: Pose2D, goal: np.ndarray, arrival_now_ns: int) -> RouteReading:
        path, timeout = self._path, self.config.path_timeout_s
        if path is None:
            return RouteReading(None, f"no route: {self._path_problem}")
        if len(path) == 0:
            return RouteReading(None, "no route: the last path is empty (the planner found none?)")
        age_s = (arrival_now_ns - self._path_arrival) / 1e9
        if timeout > 0 and age_s > timeout:
            return RouteReading(None, f"no route: the path is stale (arrived {age_s:.1f} s ago, limit {timeout:g} s)")
        miss = float(np.hypot(*(path[-1] - goal)))
        if miss > PATH_GOAL_TOLERANCE_M:
            return RouteReading(None, f"no route: the path ends {miss:.2f} m from the goal (planned for another goal?)")
        return RouteReading(route_from_path(path, (pose.x, pose.y), pose.yaw), "ok")

    def _from_map(self, pose: Pose2D, goal: np.ndarray, scene: Any) -> RouteReading:
        if scene is None:
            return RouteReading(None, "no route: no map received yet")
        if not scene.contains(goal):
            xmin, xmax, ymin, ymax = scene.extent
            return RouteReading(None, f"no route: the goal ({goal[0]:.2f}, {goal[1]:.2f}) is off the map "
                                      f"(x {xmin:.2f}..{xmax:.2f}, y {ymin:.2f}..{ymax:.2f})")
        vector, ok = route_from_field(scene.geodesic_field(goal), goal, (pose.x, pose.y), pose.yaw)
        if not ok:
            return RouteReading(None, "no route: the goal is unreachable from the robot on the map")
        return RouteReading(vector, "ok")

    def _from_online(self, pose: Pose2D, goal: np.ndarray, depth: np.ndarray) -> RouteReading:
        from huma.sim.online_map import OnlineRoute

        cfg = self.config
        if self._online is None:
            height, width = depth.shape[:2]
            camera = DepthCamera(width=width, height=height, hfov_deg=cfg.camera_hfov_deg,
                                 height_m=cfg.camera_height_m, max_depth=cfg.max_depth_m)
            self._online = OnlineRoute(camera, goal, (pose.x, pose.y), cfg.robot_radius_m)
        depth_m = depth[..., 0] * np.float32(cfg.max_depth_m)
        vector = self._online.observe(depth_m, (pose.x, pose.y), pose.yaw)
        status = self._online.status
        return RouteReading(None if status.startswith("no route") else vector, status)
