"""ROS 2 bridge benchmarks (targets in docs/ros.md, "Measured"), all on loopback DDS.

    python3 benchmarks/bench_ros.py encode              # 640x480 depth encode/decode, target <= 5 ms
    python3 benchmarks/bench_ros.py latency [--net small|falcon] [--frames 200]
                                                       # depth -> cmd_vel, RL path, 128x128, target median <= 20 ms
    python3 benchmarks/bench_ros.py closed-loop [--episodes val|generated --limit 30] [--policy NAME [--use-map]]
                                                [--timing lockstep|realtime] [--trace DIR]
                                                [--node-policy-kwargs JSON]
                                                       # huma ros sim + node vs in-process: lockstep target all
                                                       # episodes identical, realtime target >= 95 % completions

``latency`` runs the node in a subprocess (``RLPolicy`` on a randomly initialised network of the
chosen config: the time does not depend on the weights) and measures, in this "robot" process,
from just before writing a depth image to receiving the ``TwistStamped`` that answers it (both
DDS legs included). ``closed-loop`` runs ``huma ros sim`` as a subprocess and the node here; its
default policy is a goal seeker that reads only the observation. ``--trace DIR`` writes what the
policy saw and chose at every step, in-process and in the node (``huma.ros.trace``), and prints
for each field the first step where the two differ. ``--node-policy-kwargs`` adds settings for the
node's policy only: with ``--timing realtime``, ``'{"clock": "wall"}'`` lets the hybrid's async reasoner
answer after wall-clock seconds in the node while the in-process run counts the same latency in
simulated steps, which a simulator paced at one step per control period makes the same time.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

SRC = str(Path(__file__).resolve().parents[1] / "src")
sys.path.insert(0, SRC)

from huma.actions import Action  # noqa: E402
from huma.policies.goal_seeker import GoalSeekerPolicy  # noqa: E402
from huma.ros import compose  # noqa: E402
from huma.ros.msgs import Image  # noqa: E402
from huma.ros.settings import SIM_TIMINGS  # noqa: E402


def bench_encode(repeats: int = 200) -> None:
    rng = np.random.default_rng(0)
    metres = rng.uniform(0.3, 9.5, (480, 640)).astype(np.float32)
    for encoding in ("32FC1", "16UC1"):
        image = compose.depth_image(metres, 123, encoding=encoding)
        image.serialize()
        t = time.perf_counter()
        for _ in range(repeats):
            data = image.serialize()
        encode_ms = (time.perf_counter() - t) / repeats * 1e3
        t = time.perf_counter()
        for _ in range(repeats):
            Image.deserialize(data)
        decode_ms = (time.perf_counter() - t) / repeats * 1e3
        t = time.perf_counter()
        for _ in range(repeats):
            compose.depth_image(metres, 123, encoding=encoding).serialize()
        compose_ms = (time.perf_counter() - t) / repeats * 1e3
        print(f"640x480 {encoding}: {len(data)} bytes, serialize {encode_ms:.3f} ms, "
              f"array->message->bytes {compose_ms:.3f} ms, deserialize {decode_ms:.3f} ms (target encode <= 5 ms)")


NODE_SCRIPT = """
import signal, sys, threading
from huma.rl.net import PointNavNet, get_net_config
from huma.rl.policy import RLPolicy
from huma.ros.dds import DdsBus, DdsSettings
from huma.ros.node import NavigationNode, NodeRunner
from huma.ros.settings import NodeConfig
import torch
torch.set_num_threads(1)
torch.manual_seed(0)
policy = RLPolicy(PointNavNet(get_net_config(sys.argv[2])), deterministic=True)
config = NodeConfig(clock="depth", stamped=True, stale_timeout_s=5.0)
runner = NodeRunner(NavigationNode(policy, config), DdsBus(DdsSettings(domain_id=int(sys.argv[1]))))
stop = threading.Event()
signal.signal(signal.SIGTERM, lambda *_: stop.set())
print("ready", flush=True)
runner.run(stop)
"""


def bench_latency(net: str, frames: int) -> None:
    from huma.ros.dds import RELIABLE_QOS, SENSOR_QOS, DdsBus, DdsSettings
    from huma.ros.msgs import Odometry, PoseArray, PoseStamped, String, TwistStamped

    domain = random.randint(100, 230)
    node = subprocess.Popen([sys.executable, "-c", NODE_SCRIPT, str(domain), net], env=dict(os.environ, PYTHONPATH=SRC),
                            stdout=subprocess.PIPE, text=True)
    try:
        assert node.stdout.readline().strip() == "ready"
        bus = DdsBus(DdsSettings(domain_id=domain))
        goal = bus.publisher("/goal_pose", PoseStamped, RELIABLE_QOS)
        odom = bus.publisher("/odom", Odometry, SENSOR_QOS)
        humans = bus.publisher("/humans", PoseArray, SENSOR_QOS)
        depth = bus.publisher("/camera/depth/image_raw", Image, SENSOR_QOS)
        lock, answered = threading.Lock(), threading.Event()
        pending = {"stamp": None, "decided": None, "action": None, "received": None}
        node_ms = []

        def on_status(msg):
            status = json.loads(msg.data)
            with lock:
                if pending["stamp"] is not None and status["decided_at"] is not None \
                        and round(status["decided_at"] * 1e9) == pending["stamp"]:
                    pending["decided"], pending["action"] = True, status["action"]
                    node_ms.append(status["latency_ms"])

        def on_cmd(msg):
            received = time.perf_counter()
            with lock:
                if pending["decided"] and msg.header.stamp.to_ns() == pending["stamp"]:
                    pending["received"] = received
                    answered.set()

        bus.subscribe("/huma/status", String, on_status)
        bus.subscribe("/cmd_vel", TwistStamped, on_cmd)
        deadline = time.monotonic() + 20
        while not all(bus.matched(w) for w in (goal, odom, humans, depth)) and time.monotonic() < deadline:
            time.sleep(0.02)
        metres = np.random.default_rng(0).uniform(0.5, 9.0, (128, 128)).astype(np.float32)
        latencies, missed, new_goal = [], 0, True
        for k in range(frames + 10):  # the first 10 warm up torch and DDS
            stamp = (k + 1) * 250_000_000
            if new_goal:
                goal.write(compose.pose_stamped(5.0, 1.0, stamp))
                time.sleep(0.05)
            odom.write(compose.odometry(0.01 * k, 0.0, 0.0, stamp))
            humans.write(compose.pose_array(np.array([[2.0, 1.0]]), stamp))
            with lock:
                pending.update(stamp=stamp, decided=None, action=None, received=None)
                answered.clear()
            sent = time.perf_counter()
            depth.write(compose.depth_image(metres, stamp))
            if answered.wait(2.0):
                if k >= 10:
                    latencies.append((pending["received"] - sent) * 1e3)
                new_goal = pending["action"] == Action.STOP.name  # STOP latches; a new goal releases it
            else:
                missed += 1
                new_goal = True
            time.sleep(0.03)
        lat = np.array(latencies)
        print(f"depth->cmd_vel, RLPolicy net={net}, 128x128, loopback, {len(lat)} frames ({missed} unanswered): "
              f"median {np.median(lat):.2f} ms, p90 {np.percentile(lat, 90):.2f} ms, max {lat.max():.2f} ms "
              f"(target median <= 20 ms); node-side arrival->decision median {np.median(node_ms[10:]):.2f} ms")
    finally:
        node.terminate()
        node.wait(timeout=10)




def generated_episodes(n: int) -> list:
    """``n`` seeded 4-15 m episodes, 5 per procedural layout (seeds 300000+), with people.

    Independent of the built-in set files, so the comparison runs while those are regenerated.
    """
    from huma.sim.generate import EpisodeGenerator
    from huma.sim.procgen import kind_for_seed
    from huma.sim.scenes import load_scene, procgen_scene_id

    episodes = []
    for layout in range(math.ceil(n / 5)):
        seed = 300000 + layout
        scene_id = procgen_scene_id(kind_for_seed(seed), seed)
        generator = EpisodeGenerator(load_scene(scene_id), scene_id)
        rng = np.random.default_rng(seed)
        episodes += [generator.episode(rng, f"{scene_id}/{k:03d}") for k in range(5)]
    return episodes[:n]


def bench_closed_loop(episodes_name: str, limit: int, policy_name: str | None, seed: int, use_map: bool,
                      policy_kwargs: dict, timing: str, step_period: float | None, trace: str | None,
                      node_policy_kwargs: dict | None = None) -> None:
    from huma.sim.sets import load_episode_set
    from huma.sim.config import make_world_config
    from huma.sim.metrics import aggregate
    from huma.ros.dds import DdsBus, DdsSettings
    from huma.ros.node import NavigationNode, NodeRunner
    from huma.ros.settings import NodeConfig
    from huma.sim.env import SocialNavEnv, run_episode
    from huma.sim.episodes import save_episodes
    from huma.ros.trace import TracedPolicy, first_differences

    def build(extra: dict):
        if policy_name is None:
            return GoalSeekerPolicy()
        from huma.policies import make_policy

        return make_policy(policy_name, **policy_kwargs, **extra)

    def built(extra: dict | None = None):
        return TracedPolicy(build(extra or {})) if trace else build(extra or {})

    if episodes_name == "generated":
        episodes_name = str(Path(tempfile.mkdtemp()) / "generated.json.gz")
        save_episodes(generated_episodes(limit), episodes_name)
    import torch

    torch.set_num_threads(1)  # the node thread and in-process runs share this process; no oversubscription
    episodes = load_episode_set(episodes_name, limit=limit)
    env, policy = SocialNavEnv(episodes, make_world_config(), seed=seed), built()
    t = time.perf_counter()
    local = [run_episode(env, policy, k) for k in range(len(episodes))]
    local_s = time.perf_counter() - t

    settings = DdsSettings(domain_id=random.randint(100, 230))
    node_policy = built(node_policy_kwargs)
    runner = NodeRunner(NavigationNode(node_policy, NodeConfig(clock="depth", stamped=True, use_map=use_map)),
                        DdsBus(settings))
    stop = threading.Event()
    thread = threading.Thread(target=runner.run, args=(stop,), daemon=True)
    thread.start()
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        try:
            subprocess.run([sys.executable, "-m", "huma.cli", "ros", "sim", "--episodes", episodes_name, "--limit", str(limit),
                            "--seed", str(seed), "--domain-id", str(settings.domain_id), "--out", out,
                            "--timing", timing] + ([] if step_period is None else ["--step-period", str(step_period)]),
                           env=dict(os.environ, PYTHONPATH=SRC), check=True, stdout=subprocess.DEVNULL)
        finally:
            stop.set()
            thread.join(timeout=3)
        dds_s = time.perf_counter() - t
        remote = [json.loads(line) for line in (Path(out) / "episodes.jsonl").read_text().splitlines()]
    steps = sum(r["steps"] for r in local)
    done_local = {r["episode_id"] for r in local if r["success"]}
    done_both = {r["episode_id"] for r in remote if r["success"]} & done_local
    same = sum(a["steps"] == b["steps"] and a["success"] == b["success"] for a, b in zip(local, remote))
    print(f"policy {policy_name or 'goal-seeker'} {policy_kwargs or ''}{' (node reads /map)' if use_map else ''}"
          f"{f', node adds {node_policy_kwargs}' if node_policy_kwargs else ''}, "
          f"{episodes_name} x{len(episodes)}, seed {seed}, {steps} steps, {timing} timing"
          f"{'' if step_period is None else f' ({step_period:g} s per step)'}")
    print(f"  in-process : {json.dumps(aggregate(local))} ({local_s:.1f} s)")
    print(f"  over DDS   : {json.dumps(aggregate(remote))} ({dds_s:.1f} s incl. simulator start)")
    ratio = len(done_both) / len(done_local) if done_local else float("nan")
    print(f"  completed in-process {len(done_local)}, of those also over DDS {len(done_both)} "
          f"({100 * ratio:.1f} %, target >= 95 %); identical episodes (steps and outcome) {same}/{len(local)}")
    if trace:
        Path(trace).mkdir(parents=True, exist_ok=True)
        policy.write(Path(trace) / "in-process.jsonl")
        node_policy.write(Path(trace) / "node.jsonl")
        differences = first_differences(policy.records, node_policy.records)
        print(f"  traces in {trace}: {len(policy.records)} in-process steps, {len(node_policy.records)} node steps; "
              + ("identical" if not differences else "first differences:"))
        for field, where in differences.items():
            print(f"    {field}: {where}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    sub.add_parser("encode")
    latency = sub.add_parser("latency")
    latency.add_argument("--net", default="small")
    latency.add_argument("--frames", type=int, default=200)
    loop = sub.add_parser("closed-loop")
    loop.add_argument("--episodes", default="val", help="set name, file, or 'generated' (see generated_episodes)")
    loop.add_argument("--limit", type=int, default=30)
    loop.add_argument("--policy", default=None, help="a huma policy name (default: the goal seeker above)")
    loop.add_argument("--seed", type=int, default=0)
    loop.add_argument("--use-map", action="store_true", help="the node reads /map (needed by astar, orca, teacher)")
    loop.add_argument("--policy-kwargs", type=json.loads, default={}, help='JSON, e.g. \'{"fast_policy": "astar"}\'')
    loop.add_argument("--timing", choices=SIM_TIMINGS, default="lockstep", help="huma ros sim --timing")
    loop.add_argument("--step-period", type=float, default=None, help="huma ros sim --step-period (realtime)")
    loop.add_argument("--trace", default=None, metavar="DIR", help="write both per-step traces here and diff them")
    loop.add_argument("--node-policy-kwargs", type=json.loads, default={},
                      help='JSON settings for the node\'s policy only, e.g. \'{"clock": "wall"}\' with --timing realtime')
    args = parser.parse_args()
    if args.what == "encode":
        bench_encode()
    elif args.what == "latency":
        bench_latency(args.net, args.frames)
    else:
        bench_closed_loop(args.episodes, args.limit, args.policy, args.seed, args.use_map, args.policy_kwargs,
                          args.timing, args.step_period, args.trace, args.node_policy_kwargs)


if __name__ == "__main__":
    main()
