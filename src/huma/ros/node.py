"""The huma navigation node: ROS messages in, the simulator's observation, any policy, ``cmd_vel`` out.

Inputs (topics are settings, ``TopicNames``): depth ``sensor_msgs/Image``, odometry
``nav_msgs/Odometry``, a goal ``geometry_msgs/PoseStamped`` in the odometry frame, and people as
``geometry_msgs/PoseArray`` (odometry or base frame); with ``use_map``, a latched
``nav_msgs/OccupancyGrid`` for the planners; with ``route_source="path"``, a ``nav_msgs/Path``
(``huma.ros.route``). Outputs: ``cmd_vel`` (``Twist``, or
``TwistStamped`` with ``stamped=True``) and a JSON ``std_msgs/String`` status.

Behaviour (docs/ros.md, "Safety"):
- A decision is taken on a depth image newer than the last one used, once the previous action's
  hold has ended. The action's velocity is held for its duration (``ActionMap``) and re-sent at
  ``rate_hz`` (≥ 10 Hz) so the base's own command timeout never fires.
- Zero velocity when STOP is chosen (latched until a new goal), during PAUSE, while any input is
  older than ``stale_timeout_s`` (arrival time, so robot and laptop clocks may differ), before a
  goal arrives, on shutdown, and while the policy is still deciding: the command stream runs on
  its own thread, so a slow reasoner never blocks it.
- Each goal message starts a new navigation: ``policy.reset``, the STOP latch is cleared.
- A policy that reads the route (``needs_route``) gets ``obs["route"]`` from
  ``NodeConfig.route_source``; while there is no route to trust the node itself holds the robot
  (PAUSE, without asking the policy) and says why in the status ``route`` state.
- Bad input (wrong encoding or frame, NaN, empty or out-of-order/duplicated messages) is dropped
  or repaired and counted in the status ``events``; nothing a message holds can crash the node.
- Stamps: with the wall clock, a message stamped more than ``max_stamp_ahead_s`` ahead of the
  node's clock is dropped. A stamp more than ``stamp_jump_back_s`` older than its topic's newest,
  or ``reorder_limit`` older stamps in a row, mean the sender's clock jumped: the topic's order
  check restarts from that message. Both are reported, so one wrongly stamped message cannot
  blind the node.

``clock="depth"`` makes the node's time follow the newest depth stamp, the way ``use_sim_time``
follows ``/clock``: holds then last in simulated time and ``TwistStamped`` carries the stamp of
the image the command answers, so ``huma ros sim`` can step the world in lockstep.

With ``huma ros sim``, an episode message (``TopicNames.episode``) tells the node which
simulator episode a goal belongs to; the policy's ``reset`` then gets that ``Episode`` as it does
in ``run_episode``, so a policy that seeds itself from the episode (the RL policy's stuck escape
samples from an episode-seeded generator) acts as it does in-process. A robot sends no such
message and the policy is reset with the goal alone. Likewise the people-state message
(``TopicNames.people_state``, ``huma.ros.people_state``) gives the people's true velocities,
speeds and remaining paths; when one carries the stamp of the people in use, ``info`` and the
planners' ``WorldState`` hold those instead of the tracker's finite differences and
constant-velocity predictions. Once one has arrived, a ``clock="depth"`` decision waits for the
step's people state as it does for odometry. A robot sends none, and nothing changes.

``NavigationNode`` is the transport-free core (used directly by bag replay and the tests);
``NodeRunner`` connects it to a ``DdsBus`` with its two threads.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np

from huma.actions import Action
from huma.errors import HumaError
from huma.policies.base import PolicyBase, as_policy
from huma.ros.msgs import (Header, Image, OccupancyGrid, Odometry, Path, PoseArray, PoseStamped, String, Time,
                           Twist, TwistStamped, Vector3)
from huma.ros.observation import (Pose2D, closest_human, decode_depth, goal_position,
                                  human_positions, pointgoal, robot_pose, scene_from_map)
from huma.ros.people_state import PeopleState, read_people_state
from huma.ros.route import NodeRoute
from huma.ros.settings import NodeConfig

PREDICTION_S = 5.0
"""How far ahead (s) a person's path is extrapolated at constant velocity for the planners."""

UNREACHABLE_GOAL_M = 100.0
"""``geodesic_to_goal`` when the map has no path, as ``huma.sim.world.World.geodesic_to_goal``."""


@dataclass
class Command:
    """What the node sends now: velocity, the action it belongs to and why."""

    linear_x: float
    angular_z: float
    action: Optional[Action]
    state: str
    stamp_ns: int


def _policy_error(policy: PolicyBase, error: Exception) -> str:
    """One line for the status; privileged simulator-only policies get told what is missing."""
    if isinstance(error, KeyError) and error.args and error.args[0] in ("world", "geodesic_to_goal"):
        return (f"policy {policy.name} needs the simulator's privileged state (info[{error.args[0]!r}]); give the node a "
                "known map (--use-map) or use a policy that reads only the observation (rl, vlm)")
    return f"policy {policy.name}: {type(error).__name__}: {error}"


class NavigationNode:
    """Message handlers, the observation, decisions and the command of the moment (thread-safe).

    ``policy`` is any object with ``name``, ``reset`` and ``act``; one that does not inherit
    ``PolicyBase`` is given the optional abilities (``status`` for the status topic) by ``as_policy``.
    """

    def __init__(self, policy: Any, config: NodeConfig = NodeConfig(),
                 clock: Callable[[], int] = time.time_ns, arrival_clock: Callable[[], int] = time.monotonic_ns):
        self.policy = as_policy(policy)
        self.config = config
        self._clock = clock
        self._arrival_clock = arrival_clock
        self._lock = threading.RLock()
        self._last_stamp: dict[str, int] = {}
        self._older: Counter[str] = Counter()
        self._arrival: dict[str, int] = {}
        self._events: Counter[str] = Counter()
        self._depth: Optional[np.ndarray] = None
        self._depth_stamp: Optional[int] = None
        self._depth_arrival = 0
        self._used_depth_stamp: Optional[int] = None
        self._pose: Optional[Pose2D] = None
        self._goal: Optional[np.ndarray] = None
        self._humans = np.zeros((0, 2))
        self._human_velocities = np.zeros((0, 2))
        self._humans_stamp: Optional[int] = None
        self._robot_velocity = np.zeros(2)
        self._scene: Any = None
        self._map_stamp: Optional[int] = None
        self._episode: Any = None
        self._people_state: Optional[PeopleState] = None
        self._route = NodeRoute(config)
        self._holding_for_route = False
        self._reset_pending = False
        self._acknowledge = False
        self._deciding = False
        self._stopped = False
        self._halted = False
        self._action: Optional[Action] = None
        self._hold_until = -1
        self._decided_at: Optional[int] = None
        self._policy_ms = math.nan
        self._latency_ms = math.nan
        self._decisions = 0

    # ---------------------------------------------------------------- inputs (any thread)

    def now(self) -> int:
        """Node time in ns: the system clock, or the newest depth stamp (``clock="depth"``)."""
        if self.config.clock == "depth":
            return self._depth_stamp if self._depth_stamp is not None else 0
        return self._clock()

    def report(self, event: str) -> None:
        """Count a problem; it is sent (and cleared) with the next status message."""
        with self._lock:
            self._events[event] += 1

    def halt(self) -> None:
        """Shutdown: zero velocity from now on, and a decision still in progress is discarded."""
        with self._lock:
            self._halted = True

    def _accept(self, key: str, msg: Any, apply: Callable[[Any, int], None], stamp: Optional[int] = None) -> None:
        """Order checks, then ``apply``; any problem is reported and the message dropped.

        ``stamp``: the message's stamp when it has no ``header`` (default: ``msg.header.stamp``).
        """
        topic = getattr(self.config.topics, key)
        with self._lock:
            try:
                stamp = msg.header.stamp.to_ns() if stamp is None else stamp
                if not self._in_order(key, topic, stamp):
                    return
                apply(msg, stamp)
                self._last_stamp[key] = stamp
                self._older[key] = 0
                self._arrival[key] = self._arrival_clock()
            except Exception as error:  # malformed messages are reported, never fatal
                self.report(f"{topic}: {error}")

    def _in_order(self, key: str, topic: str, stamp: int) -> bool:
        """Whether a message with ``stamp`` is used: not from the future, newer than the last, or after a clock jump."""
        cfg = self.config
        if cfg.clock == "wall" and stamp - self._clock() > cfg.max_stamp_ahead_s * 1e9:
            self.report(f"{topic}: stamp more than {cfg.max_stamp_ahead_s:g} s ahead of the node's clock dropped")
            return False
        last = self._last_stamp.get(key)
        if last is None or stamp > last:
            return True
        if stamp == last:
            self.report(f"{topic}: duplicated stamp dropped")
            return False
        self._older[key] += 1
        if last - stamp <= cfg.stamp_jump_back_s * 1e9 and self._older[key] < cfg.reorder_limit:
            self.report(f"{topic}: out-of-order stamp dropped")
            return False
        self.report(f"{topic}: stamps jumped back {(last - stamp) / 1e9:.3f} s (sender clock reset); order check restarted")
        if key == "depth" and cfg.clock == "depth":
            self._hold_until = -1  # a hold counted in the old clock's time would never end
        return True

    def on_depth(self, msg: Image) -> None:
        arrival = self._arrival_clock()

        def apply(m: Image, stamp: int) -> None:
            frames = self.config.frames
            if frames.camera and m.header.frame_id != frames.camera:
                raise HumaError(f"field 'header.frame_id' must be {frames.camera!r}, got {m.header.frame_id!r}")
            depth, n_invalid = decode_depth(m, self.config.depth_size, self.config.max_depth_m,
                                            self.config.invalid_depth_m, self.config.topics.depth)
            if n_invalid:
                self.report(f"{self.config.topics.depth}: invalid depth pixels (NaN/inf/0) set to "
                             f"{self.config.invalid_depth_m} m")
            self._depth, self._depth_stamp, self._depth_arrival = depth, stamp, arrival

        self._accept("depth", msg, apply)

    def on_odom(self, msg: Odometry) -> None:
        def apply(m: Odometry, stamp: int) -> None:
            self._pose = robot_pose(m, self.config.frames.odom, self.config.topics.odom)
            forward = m.twist.twist.linear.x if math.isfinite(m.twist.twist.linear.x) else 0.0
            self._robot_velocity = forward * np.array([math.cos(self._pose.yaw), math.sin(self._pose.yaw)])

        self._accept("odom", msg, apply)

    def on_goal(self, msg: PoseStamped) -> None:
        """Every goal message starts a new navigation, like RViz's "2D Goal Pose" for Nav2."""
        def apply(m: PoseStamped, stamp: int) -> None:
            self._goal = goal_position(m, self.config.frames.odom, self.config.topics.goal)
            self._reset_pending = True
            self._stopped = False
            self._action, self._hold_until = None, -1
            self._humans_stamp = None  # people's velocities restart: a simulator's next episode is another world
            self._route.restart()
            self._acknowledge = True

        self._accept("goal", msg, apply)

    def on_humans(self, msg: PoseArray) -> None:
        def apply(m: PoseArray, stamp: int) -> None:
            frames = self.config.frames
            humans = human_positions(m, frames.odom, frames.base, self._pose, self.config.topics.humans)
            # velocities by finite differences; a PoseArray has no identities, so only when the count holds
            same = self._humans_stamp is not None and len(humans) == len(self._humans) and stamp > self._humans_stamp
            self._human_velocities = ((humans - self._humans) / ((stamp - self._humans_stamp) / 1e9) if same
                                      else np.zeros_like(humans))
            self._humans, self._humans_stamp = humans, stamp
            if len(self._humans) == 0:
                self.report(f"{self.config.topics.humans}: empty PoseArray (nobody tracked)")

        self._accept("humans", msg, apply)

    def on_map(self, msg: OccupancyGrid) -> None:
        def apply(m: OccupancyGrid, stamp: int) -> None:
            self._scene = scene_from_map(m, self.config.frames.odom, self.config.topics.map)
            self._map_stamp = stamp
            self._acknowledge = True

        self._accept("map", msg, apply)

    def on_path(self, msg: Path) -> None:
        """A planned path to the goal (``route_source="path"``); the newest one is the route."""
        self._accept("path", msg, lambda m, stamp: self._route.on_path(m, self._arrival_clock()))

    def on_episode(self, msg: String) -> None:
        """The simulator's episode (``episode_to_json`` as JSON); kept for the goal it names."""
        from huma.sim.episodes import episode_from_json

        topic = self.config.topics.episode
        try:
            episode = episode_from_json(json.loads(msg.data), topic)
        except Exception as error:  # a malformed message is reported, never fatal
            self.report(f"{topic}: {error}")
            return
        with self._lock:
            self._episode = episode
            self._acknowledge = True

    def on_people_state(self, msg: String) -> None:
        """The simulator's people state for one step (``huma.ros.people_state``); kept for the people of its stamp."""
        try:
            state = read_people_state(msg, self.config.topics.people_state)
        except Exception as error:  # a malformed message is reported, never fatal
            self.report(str(error))
            return
        self._accept("people_state", state, lambda m, stamp: setattr(self, "_people_state", m), state.stamp_ns)

    def _privileged_people(self) -> Optional[PeopleState]:
        """The simulator's people state for the people in use, or None (always on a robot)."""
        state = self._people_state
        if state is None or state.stamp_ns != self._last_stamp.get("humans"):
            return None
        if len(state.velocities) != len(self._humans):
            self.report(f"{self.config.topics.people_state}: {len(state.velocities)} people, but the PoseArray of "
                        f"the same stamp has {len(self._humans)}; ignored")
            return None
        return state

    def _current_episode(self) -> Any:
        """The simulator episode whose goal is the current goal, or None (always on a robot)."""
        episode = self._episode
        if episode is None or self._goal is None or not np.allclose(episode.goal_position, self._goal, atol=1e-6):
            return None
        return episode

    # ---------------------------------------------------------------- decisions

    def _stale_inputs(self) -> list[str]:
        required = ["depth", "odom"] + (["humans"] if self.config.require_humans else [])
        timeout_ns = int(self.config.stale_timeout_s * 1e9)
        now = self._arrival_clock()
        return [getattr(self.config.topics, k) for k in required
                if k not in self._arrival or now - self._arrival[k] > timeout_ns]

    def _inputs_in_step(self) -> bool:
        """With ``clock="depth"``, odometry and people must carry the depth image's stamp (lockstep)."""
        if self.config.clock != "depth":
            return True
        keys = (["odom"] + (["humans"] if self.config.require_humans else [])
                + (["people_state"] if "people_state" in self._last_stamp else []))
        return all(self._last_stamp.get(k, -1) >= self._depth_stamp for k in keys)

    def decision_due(self) -> bool:
        with self._lock:
            return (not self._deciding and not self._stopped and not self._halted and self._goal is not None
                    and self._pose is not None and self._depth_stamp is not None
                    and (self._scene is not None or not self.config.use_map)
                    and self._depth_stamp != self._used_depth_stamp and self._inputs_in_step()
                    and self.now() >= self._hold_until and not self._stale_inputs())

    def observation(self) -> tuple[dict, dict]:
        """The simulator's observation and the non-privileged ``info`` a policy may read.

        ``obs["route"]`` is there only for a policy that reads it, and only when its source has
        a route to trust (``huma.ros.route``).
        """
        with self._lock:
            obs = {"depth": self._depth,
                   "pointgoal": pointgoal(self._pose, self._goal),
                   "closest_human": closest_human(self._pose, self._humans)}
            people = self._privileged_people()
            velocities = self._human_velocities if people is None else people.velocities
            info = {"robot_position": np.array([self._pose.x, self._pose.y]), "robot_yaw": self._pose.yaw,
                    "goal_position": self._goal.copy(), "human_positions": self._humans.copy(),
                    "human_velocities": velocities.copy(), "human_num": len(self._humans)}
            if self._scene is not None:
                info.update(self._map_state(info, people))
            if self.policy.needs_route:
                reading = self._route.read(self._pose, self._goal, self._depth, self._scene, self._arrival_clock())
                if reading.vector is not None:
                    obs["route"] = reading.vector
        return obs, info

    def _map_state(self, info: dict, people: Optional[PeopleState]) -> dict:
        """What the planners read: a ``WorldState`` on the known map and the geodesic goal distance.

        A robot does not know where people will walk; each path is a constant-velocity prediction
        over ``PREDICTION_S`` (a people tracker's usual motion model), or the current position
        for someone standing still. ``people`` (the simulator's people state) replaces those
        predictions and speeds with the true paths and walking speeds.
        """
        from huma.sim.config import StepConfig, WorldConfig
        from huma.sim.world import WorldState

        amap = self.config.actions
        step = StepConfig(forward_m=amap.forward_m, backward_m=amap.backward_m, turn_deg=math.degrees(amap.turn_rad),
                          dt=amap.pause_s)
        robot, goal = info["robot_position"], info["goal_position"]
        geodesic = self._scene.geodesic_distance(robot, goal)
        positions, velocities = info["human_positions"], info["human_velocities"]
        if people is None:
            paths = [np.vstack([p, p + v * PREDICTION_S]) if np.hypot(*v) > 1e-3 else p[None]
                     for p, v in zip(positions, velocities)]
            speeds = np.hypot(*velocities.T) if len(positions) else np.zeros(0)
        else:
            paths, speeds = [p.copy() for p in people.paths], people.speeds.copy()
        state = WorldState(scene=self._scene, config=WorldConfig(step=step), robot_position=robot,
                           robot_yaw=info["robot_yaw"], robot_velocity=self._robot_velocity.copy(), goal_position=goal,
                           human_positions=positions, human_velocities=velocities, human_paths=paths,
                           human_speeds=speeds, time=self.now() / 1e9, steps=self._decisions)
        return {"world": state, "geodesic_to_goal": geodesic if math.isfinite(geodesic) else UNREACHABLE_GOAL_M}

    def decide(self) -> Optional[Action]:
        """Run the policy on the newest inputs if a decision is due; the lock is free while it thinks."""
        with self._lock:
            if not self.decision_due():
                return None
            self._deciding = True
            obs, info = self.observation()
            hold = self.policy.needs_route and "route" not in obs
            reset = self._reset_pending and not hold
            self._reset_pending &= hold
            reset_info = {"goal_position": info["goal_position"]}
            if self._current_episode() is not None:
                reset_info["episode"] = self._current_episode()
            depth_stamp, depth_arrival = self._depth_stamp, self._depth_arrival
        started = time.perf_counter()
        action: Optional[Action] = Action.PAUSE  # no route to trust: hold still, retry on the next frame
        try:
            if reset:
                self.policy.reset(reset_info)
            if not hold:
                action = Action(int(self.policy.act(obs, info)))
        except Exception as error:  # a failing policy holds the robot still and is reported
            action = None
            self.report(_policy_error(self.policy, error))
        with self._lock:
            self._deciding = False
            self._holding_for_route = hold
            self._used_depth_stamp = depth_stamp
            self._policy_ms = (time.perf_counter() - started) * 1e3
            if action is not None and not self._halted:
                start = depth_stamp if self.config.clock == "depth" else self.now()
                self._action = action
                self._stopped = action == Action.STOP
                duration = self.config.actions.duration_s(action)
                self._hold_until = start + int(round(duration * 1e9)) if math.isfinite(duration) else start
                self._decided_at = start
                self._decisions += not hold
                self._latency_ms = (self._arrival_clock() - depth_arrival) / 1e6
        return action

    # ---------------------------------------------------------------- outputs

    def command(self) -> Command:
        """The velocity to send now (zero unless an action is being held and inputs are fresh)."""
        with self._lock:
            now = self.now()
            if self._halted:
                return Command(0.0, 0.0, None, "shut down", now)
            stale = self._stale_inputs()
            if stale:
                self._hold_until = -1
                return Command(0.0, 0.0, None, "stale: " + ", ".join(stale), now)
            if self._stopped:
                return Command(0.0, 0.0, Action.STOP, "stopped", now)
            if self._goal is None:
                return Command(0.0, 0.0, None, "waiting for a goal", now)
            if self.config.use_map and self._scene is None:
                return Command(0.0, 0.0, None, "waiting for a map", now)
            if self._action is not None and now < self._hold_until:
                vx, wz = self.config.actions.velocity(self._action)
                state = f"holding: {self._route.state}" if self._holding_for_route else "acting"
                return Command(vx, wz, self._action, state, now)
            return Command(0.0, 0.0, None, "deciding" if self._deciding else "waiting for depth", now)

    def take_acknowledgement(self) -> bool:
        """True once after a new goal or map: the status should go out now, not at the next 2 Hz tick."""
        with self._lock:
            due, self._acknowledge = self._acknowledge, False
            return due

    @property
    def decisions(self) -> int:
        """How many actions the policy has chosen so far."""
        return self._decisions

    def command_message(self, command: Command) -> Twist | TwistStamped:
        twist = Twist(linear=Vector3(x=command.linear_x), angular=Vector3(z=command.angular_z))
        if not self.config.stamped:
            return twist
        return TwistStamped(header=Header(stamp=Time.from_ns(command.stamp_ns), frame_id=self.config.frames.base),
                            twist=twist)

    def status_message(self, command: Command) -> String:
        """JSON status: mode, PSC_W, plan, latency, the current action and reported events."""
        with self._lock:
            events, self._events = dict(self._events), Counter()
            status = {"stamp": command.stamp_ns / 1e9, "state": command.state,
                      "action": command.action.name if command.action is not None else None,
                      "decided_at": None if self._decided_at is None else self._decided_at / 1e9,
                      "decisions": self._decisions,
                      "policy": self.policy.name,
                      "latency_ms": None if math.isnan(self._latency_ms) else round(self._latency_ms, 3),
                      "policy_ms": None if math.isnan(self._policy_ms) else round(self._policy_ms, 3),
                      "goal": None if self._goal is None else self._goal.tolist(),
                      "map": None if self._map_stamp is None else self._map_stamp / 1e9,
                      "episode": None if self._current_episode() is None else self._current_episode().episode_id,
                      "route": {"source": self.config.route_source,
                                "state": self._route.state if self.policy.needs_route else "not read by the policy"},
                      "events": events}
        status.update(self.policy.status())
        return String(data=json.dumps(status, default=str))


class NodeRunner:
    """``NavigationNode`` on a ``DdsBus``: a decision thread and a fixed-rate command thread."""

    def __init__(self, node: NavigationNode, bus: Any):
        from huma.ros.dds import MAP_QOS, QOS_PROFILES, RELIABLE_QOS

        self.node = node
        cfg = node.config
        self._wake = threading.Event()
        self._write_lock = threading.Lock()
        cmd_type = TwistStamped if cfg.stamped else Twist
        self._cmd_writer = bus.publisher(cfg.topics.cmd_vel, cmd_type, RELIABLE_QOS)
        self._status_writer = bus.publisher(cfg.topics.status, String, RELIABLE_QOS)
        input_qos = QOS_PROFILES[cfg.input_qos]

        def handler(on_message: Callable[[Any], None]) -> Callable[[Any], None]:
            def handle(msg: Any) -> None:
                on_message(msg)
                self._wake.set()
            return handle

        self.readers = [
            bus.subscribe(cfg.topics.depth, Image, handler(node.on_depth), input_qos, node.report),
            bus.subscribe(cfg.topics.odom, Odometry, handler(node.on_odom), input_qos, node.report),
            bus.subscribe(cfg.topics.goal, PoseStamped, handler(node.on_goal), RELIABLE_QOS, node.report),
            bus.subscribe(cfg.topics.humans, PoseArray, handler(node.on_humans), input_qos, node.report),
        ]
        self.readers.append(bus.subscribe(cfg.topics.episode, String, handler(node.on_episode), RELIABLE_QOS,
                                          node.report))
        self.readers.append(bus.subscribe(cfg.topics.people_state, String, handler(node.on_people_state),
                                          RELIABLE_QOS, node.report))
        if cfg.use_map:
            self.readers.append(bus.subscribe(cfg.topics.map, OccupancyGrid, handler(node.on_map), MAP_QOS, node.report))
        if cfg.route_source == "path" and node.policy.needs_route:
            # reliable and volatile: matches Nav2's planner and a latched (transient-local) writer alike
            self.readers.append(bus.subscribe(cfg.topics.path, Path, handler(node.on_path), RELIABLE_QOS,
                                              node.report))

    def publish(self, with_status: bool) -> Command:
        """Send the current command (and the status first, so a listener sees why)."""
        with self._write_lock:
            command = self.node.command()
            if with_status:
                self._status_writer.write(self.node.status_message(command))
            self._cmd_writer.write(self.node.command_message(command))
        return command

    def _decide_loop(self, stop: threading.Event) -> None:
        period = 1.0 / self.node.config.rate_hz
        while not stop.is_set():
            self._wake.wait(period)
            self._wake.clear()
            if self.node.take_acknowledgement() and not stop.is_set():
                self.publish(with_status=True)
            while not stop.is_set() and self.node.decide() is not None and not stop.is_set():
                self.publish(with_status=True)

    def run(self, stop: threading.Event) -> None:
        """Until ``stop`` is set; then send zero velocity several times (shutdown rule)."""
        decider = threading.Thread(target=self._decide_loop, args=(stop,), name="huma-decide", daemon=True)
        decider.start()
        cfg = self.node.config
        period = 1.0 / cfg.rate_hz
        status_every = max(1, round(cfg.rate_hz / cfg.status_hz))
        tick = 0
        next_tick = time.monotonic()
        try:
            while not stop.is_set():
                self.publish(with_status=tick % status_every == 0)
                tick += 1
                next_tick += period
                stop.wait(max(0.0, next_tick - time.monotonic()))
        finally:
            self.shutdown()
            decider.join(timeout=1.0)

    def shutdown(self, repeats: int = 5) -> None:
        self.node.halt()
        for _ in range(repeats):
            self.publish(with_status=True)
            time.sleep(0.01)
