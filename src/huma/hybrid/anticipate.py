"""The request for the moment the answer lands: the observation advanced by the forecast.

In ``async`` timing the reasoner is asked ``k`` steps before its answer can run, so the request
describes step t + k as far as it can be predicted (``huma.hybrid.forecast``): the robot at the
end of its odometry track, the tracked people moved on at their velocities. What changes:

* ``obs["pointgoal"]`` — the goal's distance and bearing from the predicted pose;
* ``obs["closest_human"]`` and ``obs["people"]`` (when given) — from the predicted positions;
* the tracker fields of ``info`` (``robot_position``, ``robot_yaw``, ``human_positions``);
* ``info["world"]`` (the privileged state the teacher reasoner reads): the same prediction,
  each person's remaining path re-rooted at the predicted position. The predicted robot track
  stops at the first wall it would cross.

The depth and RGB images stay as they are: no robot can photograph the future.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from huma.hybrid.forecast import people_array, people_at
from huma.reasoning.reasoner import tracked_people
from huma.sim.world import NO_HUMAN_DISTANCE, segment_clear


def _rotate(points: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return points @ np.array([[c, s], [-s, c]])


def reachable_steps(world, track: np.ndarray) -> int:
    """How many steps of ``track`` (robot frame) the robot can drive before a wall (all without a world)."""
    if world is None:
        return len(track) - 1
    scene = world.scene
    points = np.asarray(world.robot_position) + _rotate(track[:, :2], world.robot_yaw)
    for k in range(1, len(track)):
        if not segment_clear(scene.navigable, scene.resolution, scene.origin[0], scene.origin[1],
                             *points[k - 1], *points[k]):
            return k - 1
    return len(track) - 1


def anticipate(obs: dict, info: dict, track: np.ndarray, dt: float) -> tuple[dict, dict]:
    """(obs, info) predicted ``len(track) - 1`` steps ahead along the robot's ``track``."""
    world = info.get("world")
    k = reachable_steps(world, track)
    seconds = (len(track) - 1) * dt
    dx, dy, dyaw = track[k]
    shift = np.array([dx, dy])

    obs = dict(obs)
    rho, phi = (float(v) for v in np.asarray(obs["pointgoal"], dtype=np.float64).reshape(-1)[:2])
    goal = _rotate(np.array([[rho * math.cos(phi), rho * math.sin(phi)]]) - shift, -dyaw)[0]
    obs["pointgoal"] = np.array([math.hypot(*goal), math.atan2(goal[1], goal[0])], dtype=np.float32)
    people = people_array(tracked_people(obs, info))
    if len(people):
        ahead = _rotate(people_at(people, seconds) - shift, -dyaw)
        velocity = _rotate(people[:, 2:4], -dyaw)
        obs["closest_human"] = np.array([np.linalg.norm(ahead, axis=1).min()], dtype=np.float32)
        if "people" in obs:
            obs["people"] = np.concatenate([ahead, velocity], axis=1).astype(np.float32)
    else:
        obs["closest_human"] = np.array([NO_HUMAN_DISTANCE], dtype=np.float32)

    info = dict(info)
    if "robot_position" in info and "robot_yaw" in info:
        yaw = float(info["robot_yaw"])
        info["robot_position"] = np.asarray(info["robot_position"], dtype=np.float64) + _rotate(shift[None], yaw)[0]
        info["robot_yaw"] = yaw + dyaw
    if "human_positions" in info and "human_velocities" in info:
        info["human_positions"] = (np.asarray(info["human_positions"], dtype=np.float64).reshape(-1, 2)
                                   + seconds * np.asarray(info["human_velocities"], dtype=np.float64).reshape(-1, 2))
    if world is not None:
        info["world"] = _advance_world(world, shift, dyaw, seconds, len(track) - 1)
    return obs, info


def _advance_world(world, shift: np.ndarray, dyaw: float, seconds: float, steps: int):
    position = np.asarray(world.robot_position) + _rotate(shift[None], world.robot_yaw)[0]
    humans = np.asarray(world.human_positions, dtype=np.float64).reshape(-1, 2)
    velocities = np.asarray(world.human_velocities, dtype=np.float64).reshape(-1, 2)
    ahead = humans + seconds * velocities
    paths = [_reroot(path, ahead[i], float(np.hypot(*velocities[i])) * seconds)
             for i, path in enumerate(world.human_paths)] if len(world.human_paths) == len(humans) else []
    return replace(world, robot_position=position, robot_yaw=float(world.robot_yaw + dyaw),
                   human_positions=ahead, human_paths=paths, time=world.time + seconds, steps=world.steps + steps)


def _reroot(path: np.ndarray, position: np.ndarray, travelled: float) -> np.ndarray:
    """A person's remaining path from ``position``: the corners more than ``travelled`` metres on."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if len(path) < 2:
        return position[None]
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    return np.concatenate([position[None], path[cum > travelled]])
