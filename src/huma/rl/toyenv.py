"""A trivial point-goal vector env with the ``BatchedEnv`` interface, for smoke tests of training.

The robot stands in an empty plane facing a random direction, with the goal 1–2.5 m away. The
actions and the reward follow the social-nav contract in miniature: FORWARD moves 0.25 m, LEFT /
RIGHT turn 10°, STOP ends the episode (success within 0.3 m); reward = 1.5·progress − 0.002 +
10·success. The depth image is constant (nothing to see), so only the point goal matters. It
also emits the privileged ``human_num`` / ``human_future`` keys (with no humans), so the
auxiliary heads run. It exists so the learner can be tested without the simulator.
"""

from __future__ import annotations

import math

import numpy as np

from huma.actions import Action
from huma.rl.net import FUTURE_CORNERS, MAX_HUMANS, PAD_VALUE


class ToyGoalEnv:
    def __init__(self, num_envs: int, depth_size: int = 32, max_steps: int = 40, seed: int = 0,
                 goal_bearing: float = math.pi):
        """``goal_bearing``: the goal lies within ±this angle of the robot's initial heading."""
        self.num_envs, self.depth_size, self.max_steps = num_envs, depth_size, max_steps
        self.goal_bearing = goal_bearing
        self.rng = np.random.default_rng(seed)
        self.pos = np.zeros((num_envs, 2))
        self.yaw = np.zeros(num_envs)
        self.goal = np.zeros((num_envs, 2))
        self.t = np.zeros(num_envs, dtype=int)

    def _reset_env(self, i: int) -> None:
        self.pos[i] = 0.0
        self.yaw[i] = self.rng.uniform(-math.pi, math.pi)
        r = self.rng.uniform(1.0, 2.5)
        a = self.yaw[i] + self.rng.uniform(-self.goal_bearing, self.goal_bearing)
        self.goal[i] = [r * math.cos(a), r * math.sin(a)]
        self.t[i] = 0

    def _distance(self) -> np.ndarray:
        return np.linalg.norm(self.goal - self.pos, axis=1)

    def _obs(self) -> dict[str, np.ndarray]:
        d = self.goal - self.pos
        angle = np.arctan2(d[:, 1], d[:, 0]) - self.yaw
        angle = (angle + math.pi) % (2 * math.pi) - math.pi
        depth = np.full((self.num_envs, self.depth_size, self.depth_size, 1), 0.5, np.float32)
        goal = np.stack([np.linalg.norm(d, axis=1), angle], 1).astype(np.float32)
        return {"depth": depth, "pointgoal": goal, "closest_human": np.full((self.num_envs, 1), 100.0, np.float32)}

    def _infos(self) -> list[dict]:
        future = np.full((MAX_HUMANS, FUTURE_CORNERS, 2), PAD_VALUE, np.float32)
        return [{"human_num": 0, "human_future": future} for _ in range(self.num_envs)]

    def reset(self, seed: int | None = None) -> tuple[dict, list[dict]]:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        for i in range(self.num_envs):
            self._reset_env(i)
        return self._obs(), self._infos()

    def step(self, actions: np.ndarray) -> tuple[dict, np.ndarray, np.ndarray, list[dict]]:
        actions = np.asarray(actions)
        before = self._distance()
        fwd = actions == Action.FORWARD
        self.pos[fwd] += 0.25 * np.stack([np.cos(self.yaw[fwd]), np.sin(self.yaw[fwd])], 1)
        self.yaw += math.radians(10.0) * ((actions == Action.LEFT).astype(float) - (actions == Action.RIGHT))
        self.t += 1
        after = self._distance()
        stop = actions == Action.STOP
        success = stop & (after < 0.3)
        rewards = (1.5 * (before - after) - 0.002 + 10.0 * success).astype(np.float32)
        dones = stop | (self.t >= self.max_steps)
        infos = self._infos()
        for i in np.flatnonzero(dones):
            infos[i].update(episode={"success": float(success[i]), "spl": float(success[i]),
                                     "psc": 1.0, "human_collision": 0.0})
            self._reset_env(i)
        return self._obs(), rewards, dones, infos


def toy_expert(obs: dict, infos: list[dict]) -> np.ndarray:
    """The optimal toy policy: turn toward the goal, walk, stop within 0.3 m."""
    dist, angle = obs["pointgoal"][:, 0], obs["pointgoal"][:, 1]
    actions = np.full(len(dist), int(Action.FORWARD))
    actions[angle > math.radians(10)] = Action.LEFT
    actions[angle < -math.radians(10)] = Action.RIGHT
    actions[dist < 0.3] = Action.STOP
    return actions
