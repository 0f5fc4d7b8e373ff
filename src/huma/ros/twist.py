"""Discrete huma actions as ROS velocity commands, and back (REP 103).

REP 103: SI units, body frame x forward, y left, z up, so ``linear.x > 0`` drives forward and
``angular.z > 0`` turns LEFT (counter-clockwise seen from above), in rad/s. A discrete action is
a velocity held for ``step / speed`` seconds (docs/ros.md, "Actions → velocities"). The defaults come
from the simulator's ``StepConfig`` (0.25 m, 10°, period 0.25 s), so one held command moves the
robot exactly one simulator step; a real robot usually sets slower speeds and holds longer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from huma.actions import Action
from huma.sim.config import StepConfig
from huma.errors import HumaError


@dataclass(frozen=True)
class ActionMap:
    """Step sizes and speeds; every action's command and hold duration follow from them."""

    forward_m: float = 0.25
    backward_m: float = 0.25
    turn_rad: float = math.radians(10.0)
    forward_mps: float = 1.0
    """``linear.x`` while FORWARD (m/s); with 0.25 m a FORWARD is held 0.25 s."""
    backward_mps: float = 1.0
    turn_radps: float = math.radians(40.0)
    """``|angular.z|`` while turning (rad/s)."""
    pause_s: float = 0.25
    """How long PAUSE holds zero before the next decision (one control period)."""

    def __post_init__(self) -> None:
        for name in ("forward_m", "backward_m", "turn_rad", "forward_mps", "backward_mps", "turn_radps", "pause_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise HumaError(f"ActionMap.{name} must be a positive number, got {value!r}")

    @classmethod
    def from_step(cls, step: StepConfig) -> "ActionMap":
        """Speeds that cover one simulator step per control period ``step.dt``."""
        return cls(forward_m=step.forward_m, backward_m=step.backward_m, turn_rad=step.turn_rad,
                   forward_mps=step.forward_m / step.dt, backward_mps=step.backward_m / step.dt,
                   turn_radps=step.turn_rad / step.dt, pause_s=step.dt)

    def velocity(self, action: Action) -> tuple[float, float]:
        """``(linear.x m/s, angular.z rad/s)`` for ``action``; LEFT is +z (REP 103)."""
        return {
            Action.FORWARD: (self.forward_mps, 0.0),
            Action.BACKWARD: (-self.backward_mps, 0.0),
            Action.LEFT: (0.0, self.turn_radps),
            Action.RIGHT: (0.0, -self.turn_radps),
            Action.PAUSE: (0.0, 0.0),
            Action.STOP: (0.0, 0.0),
        }[Action(action)]

    def duration_s(self, action: Action) -> float:
        """How long ``action`` is held; STOP is latched and has no end."""
        return {
            Action.FORWARD: self.forward_m / self.forward_mps,
            Action.BACKWARD: self.backward_m / self.backward_mps,
            Action.LEFT: self.turn_rad / self.turn_radps,
            Action.RIGHT: self.turn_rad / self.turn_radps,
            Action.PAUSE: self.pause_s,
            Action.STOP: math.inf,
        }[Action(action)]


def motion_action(linear_x: float, angular_z: float, deadband: float = 1e-6) -> Action | None:
    """The motion a velocity command performs, or None for a zero command (STOP or PAUSE).

    The simulated robot uses it to turn ``cmd_vel`` back into a discrete step; rotation wins
    over translation only when there is no translation, as the node never mixes the two.
    """
    if not (math.isfinite(linear_x) and math.isfinite(angular_z)):
        return None
    if linear_x > deadband:
        return Action.FORWARD
    if linear_x < -deadband:
        return Action.BACKWARD
    if angular_z > deadband:
        return Action.LEFT
    if angular_z < -deadband:
        return Action.RIGHT
    return None
