"""``huma ros sim``: the simulator as a ROS 2 robot, so ``huma ros run`` can drive it over DDS.

Per episode the robot publishes its floor plan (``OccupancyGrid`` on ``/map``, latched, in the
odometry frame: the simulator's world frame), the planned path to the goal (``nav_msgs/Path``
on ``/plan``, latched, ``Scene.shortest_path`` from the robot: what Nav2's planner server gives
a local controller) and the goal once (``PoseStamped``, each goal is a
new navigation), then per step: the path replanned from the robot's pose (as Nav2's
planner replans while the controller drives), people (``PoseArray``, odometry frame), odometry and the depth image (``32FC1``
metres, the renderer's own values, so the node's observation equals the in-process one). It then
waits for the node's answer and applies it with ``SocialNavEnv.step``, so the episode ends with
the same metrics as ``huma eval`` (``env.episode_summary``).

Step k is stamped ``k · dt``; the node runs with ``--clock depth --stamped`` and answers with a
``TwistStamped`` carrying that stamp. The motion is read back from the velocity's sign
(``motion_action``); a zero command is STOP or PAUSE, told apart by the node's status.
Before the goal, the episode itself goes out on ``TopicNames.episode`` (simulator only), so the
node resets its policy with the same ``Episode`` as ``run_episode`` does. With each step's
people, the people's true velocities, speeds and remaining paths go out on
``TopicNames.people_state`` (simulator only, ``huma.ros.people_state``), so a privileged planner
in the node sees the ``WorldState`` it sees in-process.

Two timings (``SimRobotConfig.timing``):

- ``lockstep``: each step waits for the node's answer to that step's observation (the command
  stamped with it, or a status deciding STOP/PAUSE at it). The world waits while the node thinks
  (the paper's ``freeze`` setting), so the same seed gives the in-process trajectory.
- ``realtime``: the world does not wait. Each step lasts ``step_period_s`` of wall time, and the
  robot then executes the command in force at the period's end, as a base executes the newest
  ``cmd_vel``: a late answer means the robot stood still (PAUSE) for that step and the action
  lands on a newer frame; a lost sample is not sent again.
"""

from __future__ import annotations

import json
import math
import queue
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Optional

from huma.actions import Action
from huma.errors import HumaError
from huma.ros import compose
from huma.ros.dds import MAP_QOS, RELIABLE_QOS, SENSOR_QOS, DdsBus
from huma.ros.msgs import Image, OccupancyGrid, Odometry, Path, PoseArray, PoseStamped, String, TwistStamped
from huma.ros.people_state import people_state_message
from huma.ros.settings import SIM_TIMINGS, FrameNames, TopicNames
from huma.ros.twist import motion_action
from huma.sim.episodes import episode_to_json

START_NS = 1_000_000_000
"""Simulated time of the first step (ROS treats a zero stamp as "unset")."""

NODE_HINT = "is 'huma ros run --clock depth --stamped' running on the same ROS_DOMAIN_ID?"


@dataclass(frozen=True)
class SimRobotConfig:
    topics: TopicNames = field(default_factory=TopicNames)
    frames: FrameNames = field(default_factory=lambda: FrameNames(camera="camera_depth_optical_frame"))
    command_timeout_s: float = 30.0
    """How long one step waits for the node's answer before the run fails."""
    resend_s: float = 0.5
    """Silence after which a step's sensor messages are sent again (best effort may lose one)."""
    connect_timeout_s: float = 30.0
    """How long to wait for the node to appear (discovery) and to acknowledge a new goal."""
    timing: str = "lockstep"
    """``lockstep`` (each step waits for the node's answer to it) or ``realtime`` (each step lasts
    ``step_period_s`` and the robot executes the command in force at its end)."""
    step_period_s: Optional[float] = None
    """Wall time per step with ``realtime``; None means the simulator's ``dt`` (real time)."""

    def __post_init__(self) -> None:
        if self.timing not in SIM_TIMINGS:
            raise HumaError(f"SimRobotConfig.timing must be one of {', '.join(SIM_TIMINGS)}, got {self.timing!r}")
        if self.step_period_s is not None and not (math.isfinite(self.step_period_s) and self.step_period_s > 0):
            raise HumaError(f"SimRobotConfig.step_period_s must be a positive number of seconds, got "
                            f"{self.step_period_s!r}")


def sensor_messages(world: Any, stamp_ns: int, frames: FrameNames) -> dict[str, Any]:
    """What the robot's sensors report now: people, odometry and depth (keys as in ``TopicNames``)."""
    depth_m, _ = world.render(with_rgb=False)
    velocity = world.robot_velocity
    heading = (math.cos(world.robot_yaw), math.sin(world.robot_yaw))
    return {
        "humans": compose.pose_array(world.crowd.positions, stamp_ns, frames.odom, world.crowd.yaws),
        "odom": compose.odometry(world.robot_position[0], world.robot_position[1], world.robot_yaw, stamp_ns,
                                 linear_x=float(velocity[0] * heading[0] + velocity[1] * heading[1]),
                                 frame_id=frames.odom, child_frame_id=frames.base),
        "depth": compose.depth_image(depth_m, stamp_ns, frames.camera or "camera_depth_optical_frame"),
    }


def _number(status: dict, key: str) -> Optional[float]:
    """A numeric status field, or None when absent or not a number."""
    value = status.get(key)
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def goal_message(world: Any, stamp_ns: int, frames: FrameNames) -> PoseStamped:
    return compose.pose_stamped(world.goal[0], world.goal[1], stamp_ns, frames.odom)


def planned_path(world: Any):
    """Shortest path corners (N, 2) from the robot to the goal on the navigable grid; (0, 2) when there is none."""
    return world.scene.shortest_path(world.robot_position, world.goal)


class SimRobot:
    """Publishes a ``SocialNavEnv``'s sensors and applies the node's commands, one step at a time."""

    def __init__(self, env: Any, bus: DdsBus, config: SimRobotConfig = SimRobotConfig()):
        self.env, self.config = env, config
        topics = config.topics
        self._inbox: queue.Queue = queue.Queue()
        self._map_writer = bus.publisher(topics.map, OccupancyGrid, MAP_QOS)
        self._path_writer = bus.publisher(topics.path, Path, MAP_QOS)
        self._writers = {
            "goal": bus.publisher(topics.goal, PoseStamped, RELIABLE_QOS),
            "episode": bus.publisher(topics.episode, String, RELIABLE_QOS),
            "people_state": bus.publisher(topics.people_state, String, RELIABLE_QOS),
            "humans": bus.publisher(topics.humans, PoseArray, SENSOR_QOS),
            "odom": bus.publisher(topics.odom, Odometry, SENSOR_QOS),
            "depth": bus.publisher(topics.depth, Image, SENSOR_QOS),
        }
        bus.subscribe(topics.cmd_vel, TwistStamped, lambda m: self._inbox.put(("cmd", m)), RELIABLE_QOS)
        bus.subscribe(topics.status, String, lambda m: self._inbox.put(("status", m)), RELIABLE_QOS)
        self._bus = bus
        self.stamp_ns = START_NS
        self.ignored_status = 0
        """Status messages that were not a JSON object (another publisher on the topic?)."""
        self.dt_ns = int(round(env.config.step.dt * 1e9))
        self.period_s = config.step_period_s or env.config.step.dt
        """Wall time per step in ``realtime`` timing."""

    def wait_for_node(self) -> None:
        deadline = time.monotonic() + self.config.connect_timeout_s
        while not all(self._bus.matched(w) for w in self._writers.values()):
            if time.monotonic() > deadline:
                raise HumaError(f"huma ros sim: no navigation node subscribed within "
                                f"{self.config.connect_timeout_s:.0f} s; {NODE_HINT}")
            time.sleep(0.02)

    def _next(self, deadline: float) -> tuple[str, Any]:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise queue.Empty
        return self._inbox.get(timeout=remaining)

    def _await_goal_ack(self, goal: list[float], map_stamp_ns: int, episode_id: str) -> None:
        """Wait for a status that shows the new goal and episode (and map, if the node reads maps)."""
        deadline = time.monotonic() + self.config.connect_timeout_s
        try:
            while True:
                kind, msg = self._next(deadline)
                if kind != "status":
                    continue
                status = self._status(msg)
                node_map = _number(status, "map")
                if (status.get("goal") == goal and status.get("episode") == episode_id
                        and (node_map is None or abs(node_map * 1e9 - map_stamp_ns) < 1e3)):
                    return
        except queue.Empty:
            raise HumaError(f"huma ros sim: the node did not take the goal {goal}; {NODE_HINT}") from None

    def _await_action(self, stamp_ns: int) -> Action:
        """The node's answer to the observation stamped ``stamp_ns``.

        Sensors go best effort, so a sample can be lost; after ``resend_s`` of silence the step's
        messages are sent again with the same stamps (the node drops what it already has).
        """
        deadline = time.monotonic() + self.config.command_timeout_s
        last_state = "no status received"
        while True:
            try:
                kind, msg = self._next(min(deadline, time.monotonic() + self.config.resend_s))
            except queue.Empty:
                if time.monotonic() >= deadline:
                    raise HumaError(f"huma ros sim: no command for the step stamped {stamp_ns / 1e9:.3f} s within "
                                    f"{self.config.command_timeout_s:.0f} s (node: {last_state}); {NODE_HINT}") from None
                self._publish_sensors()
                continue
            if kind == "cmd" and msg.header.stamp.to_ns() >= stamp_ns:
                motion = motion_action(msg.twist.linear.x, msg.twist.angular.z)
                if motion is not None:
                    return motion
            elif kind == "status":
                status = self._status(msg)
                if isinstance(status.get("state"), str):
                    last_state = status["state"]
                decided = _number(status, "decided_at")
                if (decided is not None and decided * 1e9 >= stamp_ns - 1e3
                        and status.get("action") in ("STOP", "PAUSE")):
                    return Action[status["action"]]

    def _realtime_action(self) -> Action:
        """What the robot executes after one wall period: the newest command's motion, STOP when
        the node shows it has stopped, and otherwise standing still (PAUSE)."""
        deadline = time.monotonic() + self.period_s
        motion, stopped = None, False
        while True:
            try:
                kind, msg = self._next(deadline)
            except queue.Empty:
                return motion or (Action.STOP if stopped else Action.PAUSE)
            if kind == "cmd":
                motion = motion_action(msg.twist.linear.x, msg.twist.angular.z)
            elif kind == "status":
                stopped = self._status(msg).get("state") == "stopped"

    def _status(self, msg: String) -> dict:
        """The node's JSON status; anything else on the topic is counted in ``ignored_status`` and read as ``{}``."""
        try:
            status = json.loads(msg.data)
        except (TypeError, ValueError):
            status = None
        if not isinstance(status, dict):
            self.ignored_status += 1
            return {}
        return status

    def _write_path(self) -> None:
        path = planned_path(self.env.world)
        self._path_writer.write(compose.path(path, self.stamp_ns, self.config.frames.odom))

    def _publish_sensors(self) -> None:
        messages = sensor_messages(self.env.world, self.stamp_ns, self.config.frames)
        self._write_path()
        self._writers["people_state"].write(people_state_message(self.env.world.state(), self.stamp_ns))
        for key in ("humans", "odom", "depth"):  # depth last: it triggers the decision
            self._writers[key].write(messages[key])

    def run_episode(self, index: int) -> dict:
        """One episode over DDS; returns ``env.episode_summary()`` (the ``huma eval`` row)."""
        self.env.reset(options={"episode_index": index})
        world = self.env.world
        scene = world.scene
        self._map_writer.write(compose.occupancy_grid(scene.height, scene.resolution, scene.origin, self.stamp_ns,
                                                      self.config.frames.odom))
        self._write_path()
        self._writers["episode"].write(String(data=json.dumps(episode_to_json(world.episode))))
        self._writers["goal"].write(goal_message(world, self.stamp_ns, self.config.frames))
        self._await_goal_ack([float(world.goal[0]), float(world.goal[1])], self.stamp_ns, world.episode.episode_id)
        done = False
        while not done:
            self._publish_sensors()
            action = (self._await_action(self.stamp_ns) if self.config.timing == "lockstep"
                      else self._realtime_action())
            _, _, terminated, truncated, _ = self.env.step(action)
            done = terminated or truncated
            self.stamp_ns += self.dt_ns
        return self.env.episode_summary()


def run_sim(episodes: list, world_config: Any, seed: int = 0, bus: Optional[DdsBus] = None,
            config: SimRobotConfig = SimRobotConfig(), on_row=None) -> list[dict]:
    """All ``episodes`` in order over DDS; the same env seeding as ``huma eval``."""
    from huma.sim.env import SocialNavEnv

    robot = SimRobot(SocialNavEnv(episodes, world_config, seed=seed), bus or DdsBus(), config)
    robot.wait_for_node()
    rows = []
    for index in range(len(episodes)):
        row = robot.run_episode(index)
        rows.append(row)
        if on_row is not None:
            on_row(row)
    if robot.ignored_status:
        warnings.warn(f"huma ros sim: ignored {robot.ignored_status} message(s) on {config.topics.status} that were "
                      "not a JSON status object", stacklevel=2)
    return rows
