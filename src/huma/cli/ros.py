"""``huma ros run | sim | replay | record``: the ROS 2 bridge on the command line.

``register(subparsers)`` adds the ``ros`` command to the ``huma`` CLI.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import threading
from dataclasses import replace
from pathlib import Path

from huma.errors import HumaError


def _policy(args: argparse.Namespace):
    """``make_policy(NAME, **args)``, or ``module:callable`` for a policy class of your own."""
    import importlib

    from huma.policies import make_policy

    kwargs = {}
    for item in args.policy_arg:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise HumaError(f"--policy-arg {item!r}: expected KEY=VALUE")
        try:
            kwargs[key] = json.loads(value)
        except json.JSONDecodeError:
            kwargs[key] = value
    module, sep, attribute = args.policy.partition(":")
    if not sep:
        return make_policy(args.policy, **kwargs)
    try:
        factory = getattr(importlib.import_module(module), attribute)
    except (ImportError, AttributeError) as error:
        raise HumaError(f"--policy {args.policy}: cannot import {attribute} from {module} ({error})") from None
    return factory(**kwargs)


def _add_policy_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", required=True,
                        help="a huma policy name (rl, huma, vlm, ...) or module:callable for your own Policy")
    parser.add_argument("--policy-arg", action="append", default=[], metavar="KEY=VALUE",
                        help="constructor argument for the policy (JSON value), repeatable")


def _add_dds_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--domain-id", type=int, default=None, help="DDS domain (default: $ROS_DOMAIN_ID or 0)")
    parser.add_argument("--interface", default="lo",
                        help="network interface; the default 'lo' keeps DDS on loopback (opt in with e.g. eth0)")
    parser.add_argument("--peer", action="append", default=[], help="unicast discovery peer (real interface only)")


def _add_node_arguments(parser: argparse.ArgumentParser) -> None:
    from huma.ros.settings import ROUTE_SOURCES, FrameNames, NodeConfig, TopicNames

    topics, frames, node = TopicNames(), FrameNames(), NodeConfig()
    for name in ("depth", "odom", "goal", "humans", "cmd_vel", "status", "map", "path"):
        parser.add_argument(f"--{name.replace('_', '-')}-topic", default=getattr(topics, name),
                            help=f"default {getattr(topics, name)}")
    parser.add_argument("--odom-frame", default=frames.odom)
    parser.add_argument("--base-frame", default=frames.base)
    parser.add_argument("--camera-frame", default=frames.camera, help="required depth frame_id (default: any)")
    parser.add_argument("--stamped", action="store_true", help="publish TwistStamped instead of Twist")
    parser.add_argument("--clock", choices=("wall", "depth"), default=node.clock,
                        help="'depth': node time follows depth stamps (lockstep with 'huma ros sim')")
    parser.add_argument("--rate", type=float, default=node.rate_hz, help="command re-send rate, Hz (>= 10)")
    parser.add_argument("--stale-timeout", type=float, default=node.stale_timeout_s,
                        help="zero velocity when an input is older than this, s")
    parser.add_argument("--max-stamp-ahead", type=float, default=node.max_stamp_ahead_s,
                        help="with --clock wall, drop messages stamped further ahead of this machine's clock, s")
    parser.add_argument("--no-humans", action="store_true", help="do not require a people tracker")
    parser.add_argument("--use-map", action="store_true",
                        help="read the known map (OccupancyGrid, odometry frame) so planners (astar, orca) run")
    parser.add_argument("--route-source", choices=ROUTE_SOURCES, default=node.route_source,
                        help="route for a route-following policy: a nav_msgs/Path (--path-topic, e.g. Nav2's "
                             "planner), the --use-map map, or a map built online from depth (default)")
    parser.add_argument("--path-timeout", type=float, default=node.path_timeout_s,
                        help="with --route-source path, hold when the newest path is older than this, s (0: never)")
    parser.add_argument("--input-qos", choices=("sensor", "reliable"), default=node.input_qos)
    parser.add_argument("--depth-size", default="x".join(map(str, node.depth_size)), help="HxW the policy expects")
    parser.add_argument("--step-preset", default="classic", help="step sizes and period (huma.sim.config STEP_PRESETS)")
    parser.add_argument("--forward-mps", type=float, help="FORWARD speed (default: step / period)")
    parser.add_argument("--backward-mps", type=float, help="BACKWARD speed (default: step / period)")
    parser.add_argument("--turn-degps", type=float, help="turn rate in deg/s (default: step / period)")


def _node_config(args: argparse.Namespace):
    from huma.sim.config import STEP_PRESETS
    from huma.ros.settings import FrameNames, NodeConfig, TopicNames
    from huma.ros.twist import ActionMap

    if args.step_preset not in STEP_PRESETS:
        raise HumaError(f"--step-preset must be one of {', '.join(STEP_PRESETS)}, got {args.step_preset!r}")
    actions = ActionMap.from_step(STEP_PRESETS[args.step_preset])
    speeds = {"forward_mps": args.forward_mps, "backward_mps": args.backward_mps,
              "turn_radps": None if args.turn_degps is None else math.radians(args.turn_degps)}
    actions = replace(actions, **{k: v for k, v in speeds.items() if v is not None})
    try:
        height, width = (int(v) for v in args.depth_size.lower().split("x"))
    except ValueError:
        raise HumaError(f"--depth-size must look like 128x128, got {args.depth_size!r}") from None
    topics = TopicNames(depth=args.depth_topic, odom=args.odom_topic, goal=args.goal_topic,
                        humans=args.humans_topic, cmd_vel=args.cmd_vel_topic, status=args.status_topic,
                        map=args.map_topic, path=args.path_topic)
    frames = FrameNames(odom=args.odom_frame, base=args.base_frame, camera=args.camera_frame)
    return NodeConfig(topics=topics, frames=frames, actions=actions, stamped=args.stamped, rate_hz=args.rate,
                      stale_timeout_s=args.stale_timeout, max_stamp_ahead_s=args.max_stamp_ahead,
                      require_humans=not args.no_humans, clock=args.clock,
                      depth_size=(height, width), input_qos=args.input_qos, use_map=args.use_map,
                      route_source=args.route_source, path_timeout_s=args.path_timeout)


def _bus(args: argparse.Namespace):
    from huma.ros.dds import DdsBus, DdsSettings

    return DdsBus(DdsSettings(domain_id=args.domain_id, interface=args.interface, peers=tuple(args.peer)))


def _stop_on_signals() -> threading.Event:
    """SIGINT and SIGTERM end the run cleanly (the node then sends zero velocity)."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def run_command(args: argparse.Namespace) -> int:
    from huma.ros.node import NavigationNode, NodeRunner

    stop = _stop_on_signals()  # before any DDS entity exists: a peer may signal as soon as it sees one
    config = _node_config(args)
    bus = _bus(args)
    runner = NodeRunner(NavigationNode(_policy(args), config), bus)
    print(f"huma ros run: policy {args.policy}, {config.topics.depth} -> {config.topics.cmd_vel} "
          f"({'TwistStamped' if config.stamped else 'Twist'}, {config.rate_hz:g} Hz); Ctrl-C stops", flush=True)
    try:
        runner.run(stop)
    finally:
        bus.close()  # delete DDS entities before interpreter shutdown races their listener threads
    return 0


def _episodes_and_world(args: argparse.Namespace):
    from huma.sim.sets import load_episode_set
    from huma.sim.config import make_world_config

    episodes = load_episode_set(args.episodes, humans=args.humans, limit=args.limit)
    return episodes, make_world_config(step_preset=args.step_preset, crowd_preset=args.crowd_preset)


def _add_episode_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", default="smoke", help="built-in set name or PointNav-v1 file")
    parser.add_argument("--limit", type=int, help="first N episodes only")
    parser.add_argument("--humans", type=int, help="keep at most K people per episode")
    parser.add_argument("--seed", type=int, default=0, help="world seed (as in 'huma eval')")
    parser.add_argument("--step-preset", default="classic")
    parser.add_argument("--crowd-preset", default="falcon")


def sim_command(args: argparse.Namespace) -> int:
    from huma.sim.metrics import aggregate
    from huma.ros.sim_robot import SimRobotConfig, run_sim

    episodes, world_config = _episodes_and_world(args)
    out = None
    if args.out:
        Path(args.out).mkdir(parents=True, exist_ok=True)
        out = open(Path(args.out) / "episodes.jsonl", "w")
    stop = _stop_on_signals()

    def on_row(row: dict) -> None:
        print(json.dumps({k: row[k] for k in ("episode_id", "success", "spl", "psc", "human_collision", "steps")}),
              flush=True)
        if out is not None:
            out.write(json.dumps(row) + "\n")
            out.flush()
        if stop.is_set():
            raise KeyboardInterrupt

    print(f"huma ros sim: {len(episodes)} episodes; start the node with "
          f"'huma ros run --policy NAME --clock depth --stamped'", flush=True)
    bus = _bus(args)
    try:
        config = SimRobotConfig(timing=args.timing, step_period_s=args.step_period)
        rows = run_sim(episodes, world_config, seed=args.seed, bus=bus, config=config, on_row=on_row)
    except KeyboardInterrupt:
        return 130
    finally:
        bus.close()  # delete DDS entities before interpreter shutdown races their listener threads
        if out is not None:
            out.close()
    print(json.dumps(aggregate(rows)))
    return 0


def replay_command(args: argparse.Namespace) -> int:
    from huma.ros.replay import replay_bag

    summary = replay_bag(args.input, args.output, _policy(args), _node_config(args))
    print(f"huma ros replay: {summary.messages_in} messages in, {summary.decisions} decisions, "
          f"{summary.commands_out} commands written to {args.output} ({summary.skipped} messages skipped)")
    return 0


def record_command(args: argparse.Namespace) -> int:
    from huma.ros.record import record_episode
    from huma.sim.env import SocialNavEnv

    episodes, world_config = _episodes_and_world(args)
    env = SocialNavEnv(episodes, world_config, seed=args.seed)
    row = record_episode(env, _policy(args), args.index, args.output, stamped=args.stamped)
    print(json.dumps({"bag": str(args.output), **{k: row[k] for k in ("episode_id", "success", "spl", "steps")}}))
    return 0


def register(subparsers) -> None:
    """Add ``huma ros ...`` to the ``huma`` command's sub-parsers."""
    ros = subparsers.add_parser("ros", help="ROS 2 bridge over DDS (no ROS install needed)")
    _add_commands(ros.add_subparsers(dest="ros_command", required=True))


def _add_commands(commands) -> None:
    run = commands.add_parser("run", help="the navigation node: depth, odom, goal, people in; cmd_vel out")
    _add_policy_arguments(run)
    _add_node_arguments(run)
    _add_dds_arguments(run)
    run.set_defaults(func=run_command)

    sim = commands.add_parser("sim", help="the simulator as a ROS 2 robot (drive it with 'huma ros run')")
    _add_episode_arguments(sim)
    sim.add_argument("--out", help="directory for episodes.jsonl (the 'huma eval' rows)")
    from huma.ros.settings import SIM_TIMINGS

    sim.add_argument("--timing", choices=SIM_TIMINGS, default="lockstep",
                     help="lockstep: each step waits for the node's answer; realtime: the world does not wait")
    sim.add_argument("--step-period", type=float, default=None,
                     help="with --timing realtime, wall seconds per step (default: the step preset's period)")
    _add_dds_arguments(sim)
    sim.set_defaults(func=sim_command)

    replay = commands.add_parser("replay", help="run the node offline on a bag; write its commands to a new bag")
    replay.add_argument("input", help="rosbag2 directory, .mcap or .db3")
    replay.add_argument("output", help="output .mcap")
    _add_policy_arguments(replay)
    _add_node_arguments(replay)
    replay.set_defaults(func=replay_command)

    record = commands.add_parser("record", help="write one simulator episode as a ROS 2 MCAP bag")
    record.add_argument("output", help="output .mcap")
    _add_policy_arguments(record)
    _add_episode_arguments(record)
    record.add_argument("--index", type=int, default=0, help="episode index in the set")
    record.add_argument("--stamped", action="store_true", help="record cmd_vel as TwistStamped")
    record.set_defaults(func=record_command)

