"""The navigation node's settings: topics, frames, speeds, rates, clock (importable without DDS).

Kept apart from ``huma.ros.node`` so the ``huma`` CLI can show every default even where the
``[ros]`` extra is not installed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from huma.errors import HumaError
from huma.ros.twist import ActionMap
from huma.sim.config import WorldConfig
from huma.sim.render import DepthCamera

ROUTE_SOURCES = ("path", "map", "online")
"""Where the node's ``route`` observation comes from (``NodeConfig.route_source``, docs/ros.md,
"The route for a route-following policy")."""

SIM_TIMINGS = ("lockstep", "realtime")
"""How ``huma ros sim`` paces its steps (``huma.ros.sim_robot.SimRobotConfig.timing``)."""


@dataclass(frozen=True)
class TopicNames:
    depth: str = "/camera/depth/image_raw"
    odom: str = "/odom"
    goal: str = "/goal_pose"
    humans: str = "/humans"
    cmd_vel: str = "/cmd_vel"
    status: str = "/huma/status"
    map: str = "/map"
    path: str = "/plan"
    """The global plan (``nav_msgs/Path``, Nav2's planner server topic) with ``route_source="path"``."""
    episode: str = "/huma/episode"
    """Simulator only (``huma ros sim``): the episode being run, as ``std_msgs/String`` JSON
    (docs/ros.md, "Simulated time"). A robot never publishes it, and without it nothing changes."""
    people_state: str = "/huma/people_state"
    """Simulator only (``huma ros sim``): each step's true people velocities, speeds and remaining
    paths, as ``std_msgs/String`` JSON (``huma.ros.people_state``), for the privileged planners.
    A robot never publishes it, and without it nothing changes."""


@dataclass(frozen=True)
class FrameNames:
    odom: str = "odom"
    """Frame of odometry and of the goal; people may use it too."""
    base: str = "base_link"
    """Robot body frame (REP 105); people may be given in it; frame of the stamped command."""
    camera: str = ""
    """Required depth ``frame_id``; empty accepts any camera frame."""


@dataclass(frozen=True)
class NodeConfig:
    topics: TopicNames = field(default_factory=TopicNames)
    frames: FrameNames = field(default_factory=FrameNames)
    actions: ActionMap = field(default_factory=ActionMap)
    stamped: bool = False
    """Publish ``TwistStamped`` (ros2_control ``diff_drive_controller`` with ``use_stamped_vel``)."""
    rate_hz: float = 20.0
    """Command re-send rate; each action is held for its duration."""
    status_hz: float = 2.0
    stale_timeout_s: float = 0.5
    max_stamp_ahead_s: float = 1.0
    """With ``clock="wall"``, a message stamped further ahead of the system clock than this is
    dropped and reported (robot and node clocks must agree to about this)."""
    stamp_jump_back_s: float = 1.0
    """A stamp this much older than its topic's newest one means the sender's clock jumped back:
    the topic's order check restarts at once, and the message is used (reported)."""
    reorder_limit: int = 5
    """This many older stamps in a row on a topic also restart its order check (reported), so
    one message from a wrong clock can never silence a topic for good."""
    require_humans: bool = True
    """Treat a silent people tracker as stale input (zero velocity)."""
    clock: str = "wall"
    """``wall`` (system time) or ``depth`` (newest depth stamp; lockstep with a simulator)."""
    depth_size: tuple[int, int] = (128, 128)
    """(H, W) the policy was trained with; other sizes are resized."""
    max_depth_m: float = DepthCamera.max_depth
    """The depth range the policy was trained with (the simulator camera's)."""
    invalid_depth_m: float = 0.0
    input_qos: str = "sensor"
    """QoS for depth, odometry and people: ``sensor`` (best effort) or ``reliable``."""
    use_map: bool = False
    """Read a known map (``OccupancyGrid`` in the odometry frame, latched) and give the policy the
    state a robot with a map and a people tracker has: ``info["world"]`` and
    ``info["geodesic_to_goal"]``, so the planners (astar, orca, teacher) run too."""
    route_source: str = "online"
    """Where ``obs["route"]`` comes from for a policy that reads it (``needs_route``): ``path``
    (a ``nav_msgs/Path`` on ``topics.path``, e.g. Nav2's planner), ``map`` (planned here on the
    ``use_map`` map) or ``online`` (a map built from depth and odometry, no extra input)."""
    path_timeout_s: float = 5.0
    """With ``route_source="path"``, a path that arrived longer ago than this is stale (the robot
    holds); 0 keeps a path until the next one (a planner that plans once per goal)."""
    robot_radius_m: float = WorldConfig.robot_radius
    """Robot radius for the online route's clearance (the simulator's)."""
    camera_hfov_deg: float = DepthCamera.hfov_deg
    """Depth camera's horizontal field of view, for the online route's map (the simulator's)."""
    camera_height_m: float = DepthCamera.height_m
    """Depth camera's height above the floor, for the online route's map (the simulator's)."""

    def __post_init__(self) -> None:
        if self.rate_hz < 10.0:
            raise HumaError(f"NodeConfig.rate_hz must be >= 10 (bases stop without commands), got {self.rate_hz}")
        if self.clock not in ("wall", "depth"):
            raise HumaError(f"NodeConfig.clock must be 'wall' or 'depth', got {self.clock!r}")
        if self.input_qos not in ("sensor", "reliable"):
            raise HumaError(f"NodeConfig.input_qos must be 'sensor' or 'reliable', got {self.input_qos!r}")
        if self.route_source not in ROUTE_SOURCES:
            raise HumaError(f"NodeConfig.route_source must be one of {', '.join(ROUTE_SOURCES)}, got "
                            f"{self.route_source!r}")
        if self.route_source == "map" and not self.use_map:
            raise HumaError("NodeConfig.route_source 'map' plans on the known map: set use_map (--use-map) too")
        if not (math.isfinite(self.path_timeout_s) and self.path_timeout_s >= 0):
            raise HumaError(f"NodeConfig.path_timeout_s must be >= 0 (0: never stale), got {self.path_timeout_s}")
        if not self.stale_timeout_s > 0:
            raise HumaError(f"NodeConfig.stale_timeout_s must be positive, got {self.stale_timeout_s}")
        for name in ("max_stamp_ahead_s", "stamp_jump_back_s"):
            if not getattr(self, name) > 0:
                raise HumaError(f"NodeConfig.{name} must be positive, got {getattr(self, name)}")
        if isinstance(self.reorder_limit, bool) or not isinstance(self.reorder_limit, int) or self.reorder_limit < 1:
            raise HumaError(f"NodeConfig.reorder_limit must be an integer >= 1, got {self.reorder_limit!r}")
