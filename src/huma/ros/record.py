"""``huma ros record``: one simulator episode written as a ROS 2 MCAP bag (open it in Foxglove).

The bag holds what a robot running huma would have logged, with the same topics, types and
frames as ``huma ros sim``: the map, the goal, people, odometry and depth per step (simulated time,
``k · dt``), and the command the policy chose (``cmd_vel`` plus a JSON status). Replaying it with
``huma ros replay`` runs the node on exactly these inputs.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from huma.policies.base import as_policy
from huma.ros.bag import McapBagWriter
from huma.ros.compose import header, occupancy_grid
from huma.ros.msgs import String, Twist, TwistStamped, Vector3
from huma.ros.sim_robot import START_NS, SimRobotConfig, goal_message, sensor_messages
from huma.ros.twist import ActionMap


def record_episode(env: Any, policy: Any, index: int, out_path: str | Path, stamped: bool = False,
                   config: SimRobotConfig = SimRobotConfig()) -> dict:
    """Run episode ``index`` in-process with ``policy`` (any object with ``reset`` and ``act``) and
    write it to ``out_path`` (.mcap)."""
    policy = as_policy(policy)
    topics, frames = config.topics, config.frames
    actions = ActionMap.from_step(env.config.step)
    dt_ns = int(round(env.config.step.dt * 1e9))
    obs, info = env.reset(options={"episode_index": index})
    policy.reset({"episode": env.world.episode, "config": env.config})
    stamp = START_NS
    with McapBagWriter(out_path) as bag:
        scene = env.world.scene
        bag.write(topics.map, occupancy_grid(scene.height, scene.resolution, scene.origin, stamp, frames.odom), stamp)
        bag.write(topics.goal, goal_message(env.world, stamp, frames), stamp)
        done = False
        while not done:
            for key, msg in sensor_messages(env.world, stamp, frames).items():
                bag.write(getattr(topics, key), msg, stamp)
            action = policy.act(obs, env.policy_info(info))
            vx, wz = actions.velocity(action)
            twist = Twist(linear=Vector3(x=vx), angular=Vector3(z=wz))
            command = TwistStamped(header=header(stamp, frames.base), twist=twist) if stamped else twist
            bag.write(topics.cmd_vel, command, stamp)
            status = {"stamp": stamp / 1e9, "action": action.name, "policy": policy.name}
            bag.write(topics.status, String(data=json.dumps(status)), stamp)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            stamp += dt_ns
    return env.episode_summary()
