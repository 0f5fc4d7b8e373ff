"""Falcon's ORCA baseline: the A* follower plus a velocity-obstacle step near people (``orca_policy.py``).

Whenever a human is closer than 2 m, the robot solves one ORCA step (``orca_solver``) with
privileged human positions and velocities: combined radius 0.6 m, the robot's speed limit of one
forward step per control period, time horizon 4 s, current velocity = heading · speed if the last
action was FORWARD else 0, and the humans as non-reactive agents it alone must avoid. The target
heading blends the ORCA velocity direction (0.8) with the path direction (0.2); then it steers
like A*. Falcon's "stop if |v| < 0.1" branch is dead code there (overwritten by the turn logic),
so it is not reproduced.
"""

from __future__ import annotations

import math

import numpy as np

from huma.actions import Action
from huma.policies.astar import AStarPolicy, next_path_point
from huma.sim.crowd.orca_solver import orca_step
from huma.sim.episodes import wrap_angle


class OrcaPolicy(AStarPolicy):
    name = "orca"

    def __init__(self, trigger_distance: float = 2.0, time_horizon: float = 4.0, blend: float = 0.8):
        super().__init__()
        self.trigger_distance = trigger_distance
        self.time_horizon = time_horizon
        self.blend = blend

    def act(self, obs: dict, info: dict) -> Action:
        state = info["world"]
        if info["geodesic_to_goal"] <= self.stop_distance:
            return self._remember(Action.STOP)
        target = next_path_point(state)
        humans = state.human_positions
        if len(humans) == 0 or np.linalg.norm(humans - state.robot_position, axis=1).min() >= self.trigger_distance:
            return self.steer(state, target)
        cfg = state.config
        speed = cfg.step.forward_m / cfg.step.dt
        heading = np.array([math.cos(state.robot_yaw), math.sin(state.robot_yaw)])
        path_dir = target - state.robot_position
        path_dir = path_dir / max(np.hypot(*path_dir), 1e-9)
        current = heading * speed if self.history and self.history[-1] == Action.FORWARD else np.zeros(2)
        k = len(humans)
        positions = np.vstack([state.robot_position[None], humans])
        velocities = np.vstack([current[None], state.human_velocities])
        prefs = np.vstack([(path_dir * speed)[None], state.human_velocities])
        # combined radius 0.6 m as in Falcon: split it between robot (0.3) and humans (0.3)
        radii = np.full(k + 1, 0.3)
        speeds = np.append(speed, np.linalg.norm(state.human_velocities, axis=1) + 1e-6)
        reactive = np.array([True] + [False] * k)
        v = orca_step(positions, velocities, radii, prefs, speeds, np.zeros((0, 4)),
                      time_horizon=self.time_horizon, dt=cfg.step.dt, reactive=reactive)[0]
        if np.hypot(*v) < 1e-6:
            return self.steer(state, target)
        a_orca = math.atan2(v[1], v[0])
        a_path = math.atan2(path_dir[1], path_dir[0])
        blended = a_path + self.blend * wrap_angle(a_orca - a_path)
        aim = state.robot_position + np.array([math.cos(blended), math.sin(blended)])
        return self.steer(state, aim)
