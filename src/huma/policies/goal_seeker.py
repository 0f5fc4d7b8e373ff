"""An observation-only test policy: turn toward the goal, drive, STOP within 0.2 m.

It reads nothing but ``obs["pointgoal"]``, so it runs unchanged in the simulator, over ROS and on a
replayed bag; tests and benchmarks use it to compare those paths without a privileged map.
"""

from __future__ import annotations

import math

from huma.actions import Action
from huma.policies.base import PolicyBase


class GoalSeekerPolicy(PolicyBase):
    name = "goal-seeker"

    def __init__(self, stop_distance: float = 0.2, turn_threshold_deg: float = 6.0):
        self.stop_distance = stop_distance
        self.turn_threshold = math.radians(turn_threshold_deg)

    def reset(self, env_info: dict) -> None:
        pass

    def act(self, obs: dict, info: dict) -> Action:
        distance, angle = float(obs["pointgoal"][0]), float(obs["pointgoal"][1])
        if distance < self.stop_distance:
            return Action.STOP
        if abs(angle) > self.turn_threshold:
            return Action.LEFT if angle > 0 else Action.RIGHT
        return Action.FORWARD
