"""Where the people and the robot will be in a few seconds, for ``async`` timing (docs/hybrid.md).

Both forecasts use only what a deployed robot has:

* **people** — the tracked people in the robot frame, [x forward, y left, vx, vy]
  (``huma.reasoning.reasoner.tracked_people``: the simulator's tracker fields, the ROS node's
  people topic, or ``obs["people"]``), at constant velocity:

      p_i(k) = p_i + k · dt · v_i

* **the robot** — its odometry: constant speed and turn rate over its last ``MOTION_WINDOW``
  poses (the CTRV model), integrated from its current pose, heading 0 in its own frame:

      x(k+1) = x(k) + v · dt · cos ψ(k),   y(k+1) = y(k) + v · dt · sin ψ(k),   ψ(k+1) = ψ(k) + ω · dt

``closest_approach`` is the smallest predicted person distance over the next K steps and the
first step at which a person comes within a radius, the forecast trigger's test: ask the
reasoner now when a person will be within r before an answer asked now could arrive.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from huma.sim.episodes import wrap_angle

MOTION_WINDOW = 4
"""Odometry poses (steps) the robot's speed and turn rate are averaged over."""


@dataclass(frozen=True)
class Approach:
    """The forecast over a horizon: the nearest predicted distance, its step, and the first step
    within the radius (None: nobody comes that close)."""

    distance: float
    step: int
    intrusion_step: int | None


class OdometryMotion:
    """The robot's recent speed (m/s) and turn rate (rad/s) from its odometry poses."""

    def __init__(self, dt: float, window: int = MOTION_WINDOW):
        self.dt = dt
        self.poses: deque[tuple[float, float, float]] = deque(maxlen=window + 1)

    def reset(self, dt: float) -> None:
        self.dt = dt
        self.poses.clear()

    def observe(self, position, yaw: float) -> None:
        """Record this step's pose (world or odometry frame)."""
        self.poses.append((float(position[0]), float(position[1]), float(yaw)))

    @property
    def speed(self) -> float:
        """Mean speed along the heading over the window (negative when backing up)."""
        if len(self.poses) < 2:
            return 0.0
        forward = 0.0
        for (x0, y0, yaw0), (x1, y1, _) in zip(list(self.poses)[:-1], list(self.poses)[1:]):
            forward += (x1 - x0) * math.cos(yaw0) + (y1 - y0) * math.sin(yaw0)
        return forward / ((len(self.poses) - 1) * self.dt)

    @property
    def turn_rate(self) -> float:
        if len(self.poses) < 2:
            return 0.0
        turned = sum(wrap_angle(b[2] - a[2]) for a, b in zip(list(self.poses)[:-1], list(self.poses)[1:]))
        return turned / ((len(self.poses) - 1) * self.dt)

    def track(self, steps: int) -> np.ndarray:
        """(steps + 1, 3) predicted [x, y, yaw] in the robot's current frame, row 0 the origin."""
        out = np.zeros((steps + 1, 3))
        v, w, dt = self.speed, self.turn_rate, self.dt
        for k in range(steps):
            x, y, yaw = out[k]
            out[k + 1] = (x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw), yaw + w * dt)
        return out


def people_array(people) -> np.ndarray:
    """(K, 4) [x, y, vx, vy] in the robot frame from ``TrackedPerson`` rows (None: nobody tracked)."""
    if not people:
        return np.zeros((0, 4))
    return np.array([[p.x, p.y, p.vx, p.vy] for p in people], dtype=np.float64)


def people_at(people: np.ndarray, seconds: float) -> np.ndarray:
    """(K, 2) constant-velocity positions ``seconds`` ahead, robot frame."""
    return people[:, :2] + seconds * people[:, 2:4]


def closest_approach(people: np.ndarray, track: np.ndarray, dt: float, radius: float) -> Approach:
    """Predicted person distances along the robot's ``track`` (``OdometryMotion.track``), step by step."""
    if len(people) == 0:
        return Approach(math.inf, 0, None)
    k = np.arange(len(track))[:, None, None] * dt  # (T, 1, 1) seconds ahead
    positions = people[None, :, :2] + k * people[None, :, 2:4]  # (T, K, 2)
    distances = np.linalg.norm(positions - track[:, None, :2], axis=2).min(axis=1)  # (T,)
    inside = np.flatnonzero(distances < radius)
    step = int(distances.argmin())
    return Approach(float(distances[step]), step, int(inside[0]) if inside.size else None)
