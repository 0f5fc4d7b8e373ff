"""Short closed-loop episodes over DDS: ``huma ros sim`` (subprocess) driven by the node (here).

The node runs in lockstep (``clock="depth"``, stamped commands); each episode's metrics, and
with the RL policy every step's observation and action, must equal the in-process
``run_episode`` with the same seed.
"""

import json
import os
import random
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds")

from huma.actions import Action  # noqa: E402
from huma.policies.goal_seeker import GoalSeekerPolicy  # noqa: E402
from huma.sim.episodes import save_episodes  # noqa: E402
from huma.sim.generate import EpisodeGenerator, GeneratorConfig  # noqa: E402
from huma.sim.scenes import load_scene, procgen_scene_id  # noqa: E402
from huma.sim.config import make_world_config  # noqa: E402
from huma.ros.dds import DdsBus, DdsSettings  # noqa: E402
from huma.ros.node import NavigationNode, NodeRunner  # noqa: E402
from huma.ros.settings import NodeConfig  # noqa: E402
from huma.sim.env import SocialNavEnv, run_episode  # noqa: E402

SRC = str(Path(__file__).resolve().parents[2] / "src")




def short_episodes(path: Path) -> list:
    """Two seeded 3-6 m episodes with people, written where the simulator subprocess reads them."""
    scene_id = procgen_scene_id("home", 7)
    generator = EpisodeGenerator(load_scene(scene_id), scene_id, GeneratorConfig(distance_range=(3.0, 6.0)))
    episodes = [generator.episode(np.random.default_rng(seed), f"ros-loop/{k:03d}") for k, seed in enumerate((3, 8))]
    save_episodes(episodes, path)
    return episodes


def astar():
    from huma.policies import make_policy

    return make_policy("astar")


def run_over_dds(tmp_path: Path, episode_file: Path, policy, use_map: bool, *sim_args: str,
                 route_source: str = NodeConfig.route_source) -> list[dict]:
    """``huma ros sim`` (subprocess) driven by a node running ``policy`` here; the episode rows."""
    settings = DdsSettings(domain_id=random.randint(100, 230))
    config = NodeConfig(clock="depth", stamped=True, use_map=use_map, route_source=route_source)
    runner = NodeRunner(NavigationNode(policy, config), DdsBus(settings))
    stop = threading.Event()
    node = threading.Thread(target=runner.run, args=(stop,), daemon=True)
    node.start()
    try:
        sim = subprocess.run(
            [sys.executable, "-m", "huma.cli", "ros", "sim", "--episodes", str(episode_file), "--seed", "0",
             "--domain-id", str(settings.domain_id), "--out", str(tmp_path / "run"), *sim_args],
            env=dict(os.environ, PYTHONPATH=SRC), timeout=120, capture_output=True, text=True)
    finally:
        stop.set()
        node.join(timeout=3.0)
    assert sim.returncode == 0, sim.stderr[-2000:]
    return [json.loads(line) for line in (tmp_path / "run" / "episodes.jsonl").read_text().splitlines()]


@pytest.mark.parametrize("make, use_map", [(GoalSeekerPolicy, False), (astar, True)], ids=["goal-seeker", "astar-on-map"])
def test_closed_loop_episode_matches_in_process(tmp_path, make, use_map):
    episode_file = tmp_path / "episodes.json.gz"
    episodes = short_episodes(episode_file)
    env, policy = SocialNavEnv(episodes, make_world_config(), seed=0), make()
    expected = [run_episode(env, policy, k) for k in range(len(episodes))]
    assert any(e["success"] for e in expected)  # the STOP path is exercised

    rows = run_over_dds(tmp_path, episode_file, make(), use_map)
    assert len(rows) == len(expected)
    for row, want in zip(rows, expected):
        for key in ("episode_id", "success", "steps", "spl", "psc", "human_collision", "path_length"):
            assert row[key] == pytest.approx(want[key]), key


@pytest.mark.parametrize("route_source", ["map", "path", "online"])
def test_route_policy_drives_one_episode_on_each_route_source(tmp_path, route_source):
    """The route follower over DDS reaches the goal with each route source; on the map source
    its route is the simulator's own, so the episode equals the in-process one."""
    from huma.policies import make_policy

    episode_file = tmp_path / "episodes.json.gz"
    episodes = short_episodes(episode_file)[:1]
    save_episodes(episodes, episode_file)
    world_route = "online" if route_source == "online" else "known"
    env = SocialNavEnv(episodes, make_world_config(route=world_route), seed=0)
    expected = run_episode(env, make_policy("route"), 0)
    assert expected["success"]

    rows = run_over_dds(tmp_path, episode_file, make_policy("route"), route_source == "map",
                        route_source=route_source)
    assert rows[0]["success"], rows[0]
    if route_source == "map":
        for key in ("steps", "spl", "path_length"):
            assert rows[0][key] == pytest.approx(expected[key]), key


def test_lockstep_rl_episode_equals_in_process_step_by_step(tmp_path):
    """The sampling RL policy draws every action from its episode-seeded generator, so the node
    must reset it with the simulator's episode (``/huma/episode``) to act as it does in-process."""
    from huma.policies import make_policy
    from huma.ros.trace import TracedPolicy, first_differences

    episode_file = tmp_path / "episodes.json.gz"
    episodes = short_episodes(episode_file)[:1]
    save_episodes(episodes, episode_file)

    in_process, node = (TracedPolicy(make_policy("rl", deterministic=False)) for _ in range(2))
    expected = run_episode(SocialNavEnv(episodes, make_world_config(), seed=0), in_process, 0)
    rows = run_over_dds(tmp_path, episode_file, node, False, "--timing", "lockstep")
    assert rows[0]["steps"] == expected["steps"] == len(in_process.records)
    # people's velocities too: the node has the simulator's own from /huma/people_state
    assert first_differences(in_process.records, node.records) == {}


def test_recorded_episode_replays_to_the_same_actions(tmp_path):
    from huma.ros.bag import read_bag
    from huma.ros.record import record_episode
    from huma.ros.replay import replay_bag

    episodes = short_episodes(tmp_path / "episodes.json.gz")
    recorded, replayed = tmp_path / "episode.mcap", tmp_path / "replayed.mcap"
    row = record_episode(SocialNavEnv(episodes, make_world_config(), seed=0), GoalSeekerPolicy(), 1, recorded)
    topics = {m.topic for m in read_bag(recorded)}
    assert topics == {"/map", "/goal_pose", "/humans", "/odom", "/camera/depth/image_raw", "/cmd_vel", "/huma/status"}
    chosen = [json.loads(m.decode().data)["action"] for m in read_bag(recorded, {"/huma/status"})]
    assert len(chosen) == row["steps"]

    summary = replay_bag(recorded, replayed, GoalSeekerPolicy(), NodeConfig())
    assert summary.decisions == row["steps"] and summary.skipped == 0
    decided = {}  # decision time -> action, from the status the node sends with each decision
    for m in read_bag(replayed, {"/huma/status"}):
        status = json.loads(m.decode().data)
        if status["decided_at"] is not None:
            decided.setdefault(status["decided_at"], status["action"])
    assert list(decided.values()) == chosen


def test_node_observation_equals_the_simulators(tmp_path):
    """Sensors published by the simulated robot rebuild the in-process observation bit for bit."""
    from huma.ros.sim_robot import goal_message, sensor_messages

    episodes = short_episodes(tmp_path / "episodes.json.gz")
    env = SocialNavEnv(episodes, make_world_config(), seed=0)
    obs, _ = env.reset(options={"episode_index": 0})
    node = NavigationNode(GoalSeekerPolicy(), NodeConfig(clock="depth"))
    frames = NodeConfig().frames
    node.on_goal(goal_message(env.world, 1, frames))
    for k in range(12):
        stamp = (k + 1) * 250_000_000
        messages = sensor_messages(env.world, stamp, frames)
        node.on_humans(messages["humans"])
        node.on_odom(messages["odom"])
        node.on_depth(messages["depth"])
        rebuilt, _ = node.observation()
        for key in ("depth", "pointgoal", "closest_human"):
            assert rebuilt[key].dtype == obs[key].dtype and np.array_equal(rebuilt[key], obs[key]), (k, key)
        obs, *_ = env.step([Action.LEFT, Action.FORWARD, Action.RIGHT][k % 3])
