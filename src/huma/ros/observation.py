"""The simulator's observation, rebuilt from ROS messages (architecture.md, "Observation").

- ``depth``: float32 (H, W, 1) in [0, 1] over 0-``max_depth`` m, Habitat's normalisation
  (docs/ros.md). ``32FC1`` is metres, ``16UC1`` millimetres. NaN, ±inf and 0
  mean "no reading" and become ``invalid_depth_m`` (default 0, Habitat's value for no return
  inside the near plane); the count is reported. A different size is resized (area averaging).
- ``pointgoal``: [distance m, angle rad], the goal in the robot frame, angle positive to the left
  (Falcon/Habitat ``pointgoal_with_gps_compass``): ``angle = wrap(atan2(dy, dx) - yaw)``.
- ``closest_human``: Euclidean centre distance to the nearest person, 100 when nobody is tracked.

A known map (``OccupancyGrid`` in the odometry frame) becomes a ``Scene``: a cell is free floor
when its value is 0-25 (map_server's default free threshold), anything else (occupied, unknown)
is a wall. Navigability depends only on free versus not free, so the simulator's own floor plan
comes back with the same navigable cells and geodesic distances.

A planned path (``nav_msgs/Path``, Nav2's planner output) becomes its (x, y) points in the
odometry frame; an empty path is (0, 2), for the caller to report.

Every check raises ``InputError`` naming the topic and field, so the node can report and drop
the message instead of crashing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from huma.errors import InputError
from huma.ros.msgs import Image, OccupancyGrid, Odometry, Path, PoseArray, PoseStamped
from huma.sim.render import DepthCamera
from huma.sim.world import NO_HUMAN_DISTANCE


@dataclass(frozen=True)
class Pose2D:
    x: float
    y: float
    yaw: float


def decode_depth(msg: Image, size: tuple[int, int], max_depth_m: float = DepthCamera.max_depth,
                 invalid_depth_m: float = 0.0, topic: str = "depth") -> tuple[np.ndarray, int]:
    """``Image`` → (normalised depth (H, W, 1) float32, number of invalid pixels)."""
    bytes_per_pixel = {"32FC1": 4, "16UC1": 2}.get(msg.encoding)
    if bytes_per_pixel is None:
        raise InputError(topic, "encoding", "32FC1 (metres) or 16UC1 (millimetres)", msg.encoding)
    if msg.height == 0 or msg.width == 0:
        raise InputError(topic, "height/width", "positive", f"{msg.height}x{msg.width}")
    if msg.step < msg.width * bytes_per_pixel:
        raise InputError(topic, "step", f">= width * {bytes_per_pixel} = {msg.width * bytes_per_pixel}", msg.step)
    raw = np.asarray(msg.data, dtype=np.uint8)
    if raw.size < msg.height * msg.step:
        raise InputError(topic, "data", f"{msg.height} rows of {msg.step} bytes", f"{raw.size} bytes")
    order = ">" if msg.is_bigendian else "<"
    rows = raw[:msg.height * msg.step].reshape(msg.height, msg.step)[:, :msg.width * bytes_per_pixel]
    if bytes_per_pixel == 4:
        metres = np.ascontiguousarray(rows).view(order + "f4").astype(np.float32)
    else:
        metres = np.ascontiguousarray(rows).view(order + "u2").astype(np.float32) / 1000.0
    invalid = ~np.isfinite(metres) | (metres <= 0.0)
    n_invalid = int(invalid.sum())
    if n_invalid:
        metres[invalid] = invalid_depth_m
    depth = np.clip(metres, 0.0, max_depth_m) / np.float32(max_depth_m)
    height, width = size
    if depth.shape != (height, width):
        depth = cv2.resize(depth, (width, height), interpolation=cv2.INTER_AREA)
    return depth.astype(np.float32)[..., None], n_invalid


def _finite(values, topic: str, field: str) -> None:
    if not all(math.isfinite(v) for v in values):
        raise InputError(topic, field, "finite numbers", list(values))


def _check_frame(frame_id: str, expected: str, topic: str) -> None:
    if frame_id != expected:
        raise InputError(topic, "header.frame_id", repr(expected), frame_id)


def robot_pose(msg: Odometry, odom_frame: str, topic: str = "odom") -> Pose2D:
    """Robot (x, y, yaw) in ``odom_frame`` from odometry."""
    _check_frame(msg.header.frame_id, odom_frame, topic)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    _finite((p.x, p.y, q.x, q.y, q.z, q.w), topic, "pose.pose")
    if abs(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0) > 1e-3:
        raise InputError(topic, "pose.pose.orientation", "a unit quaternion", (q.x, q.y, q.z, q.w))
    return Pose2D(p.x, p.y, q.yaw())


def goal_position(msg: PoseStamped, odom_frame: str, topic: str = "goal") -> np.ndarray:
    """Goal (x, y) in ``odom_frame`` (the goal must be given in the odometry frame)."""
    _check_frame(msg.header.frame_id, odom_frame, topic)
    p = msg.pose.position
    _finite((p.x, p.y), topic, "pose.position")
    return np.array([p.x, p.y], dtype=np.float64)


def human_positions(msg: PoseArray, odom_frame: str, base_frame: str, pose: Pose2D | None,
                    topic: str = "humans") -> np.ndarray:
    """People (K, 2) in ``odom_frame``; a ``base_frame`` array is rotated by the robot pose."""
    if msg.header.frame_id not in (odom_frame, base_frame):
        raise InputError(topic, "header.frame_id", f"{odom_frame!r} or {base_frame!r}", msg.header.frame_id)
    xy = np.array([[p.position.x, p.position.y] for p in msg.poses], dtype=np.float64).reshape(-1, 2)
    _finite(xy.ravel().tolist(), topic, "poses[].position")
    if msg.header.frame_id == base_frame:
        if pose is None:
            raise InputError(topic, "header.frame_id", f"{odom_frame!r} until odometry has arrived", base_frame)
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        xy = xy @ np.array([[c, s], [-s, c]]) + np.array([pose.x, pose.y])
    return xy


def path_points(msg: Path, odom_frame: str, topic: str = "path") -> np.ndarray:
    """A path's points (N, 2) in ``odom_frame``, start first; its poses' own frames must agree."""
    _check_frame(msg.header.frame_id, odom_frame, topic)
    for pose_msg in msg.poses:
        if pose_msg.header.frame_id not in ("", odom_frame):
            raise InputError(topic, "poses[].header.frame_id", f"{odom_frame!r} (or empty)", pose_msg.header.frame_id)
    xy = np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses], dtype=np.float64).reshape(-1, 2)
    _finite(xy.ravel().tolist(), topic, "poses[].pose.position")
    return xy


def pointgoal(pose: Pose2D, goal_xy: np.ndarray) -> np.ndarray:
    """[distance, angle] of the goal seen from the robot; angle > 0 when the goal is to the left."""
    dx, dy = float(goal_xy[0]) - pose.x, float(goal_xy[1]) - pose.y
    angle = math.atan2(dy, dx) - pose.yaw
    angle = math.atan2(math.sin(angle), math.cos(angle))
    return np.array([math.hypot(dx, dy), angle], dtype=np.float32)


def closest_human(pose: Pose2D, humans_xy: np.ndarray) -> np.ndarray:
    """Distance to the nearest person's centre, ``NO_HUMAN_DISTANCE`` when nobody is tracked."""
    if len(humans_xy) == 0:
        return np.array([NO_HUMAN_DISTANCE], dtype=np.float32)
    return np.array([np.hypot(*(humans_xy - [pose.x, pose.y]).T).min()], dtype=np.float32)


FREE_MAX = 25
"""Highest occupancy value that is free floor (map_server ``free_thresh`` 0.25)."""


def scene_from_map(msg: OccupancyGrid, odom_frame: str, topic: str = "map"):
    """``OccupancyGrid`` → ``huma.sim.scene.Scene`` for planners that need the floor plan."""
    from huma.sim.scene import WALL_HEIGHT, Scene

    _check_frame(msg.header.frame_id, odom_frame, topic)
    info = msg.info
    if not (math.isfinite(info.resolution) and info.resolution > 0):
        raise InputError(topic, "info.resolution", "a positive number of metres per cell", info.resolution)
    if abs(info.origin.orientation.yaw()) > 1e-6:
        raise InputError(topic, "info.origin.orientation", "no rotation (yaw 0)", info.origin.orientation.yaw())
    cells = np.asarray(msg.data, dtype=np.int8)
    if cells.size != info.width * info.height or cells.size == 0:
        raise InputError(topic, "data", f"width x height = {info.width * info.height} cells", cells.size)
    free = (cells >= 0) & (cells <= FREE_MAX)
    height = np.where(free, 0.0, WALL_HEIGHT).astype(np.float32).reshape(info.height, info.width)
    # float32 on the wire: 0.05 arrives as 0.0500000007; round back to the micrometre
    resolution = round(float(info.resolution), 6)
    origin = (float(info.origin.position.x), float(info.origin.position.y))
    return Scene(height=height, resolution=resolution, origin=origin, name=f"{topic}@{msg.header.stamp.to_ns()}")
