"""The simulator's people state (``/huma/people_state``): what the node gives the privileged
planners from it, malformed messages, and a lockstep ``teacher`` episode over DDS that equals
the in-process one step by step."""

import json

import numpy as np
import pytest

from huma.actions import Action
from huma.ros import compose
from huma.ros.msgs import String
from huma.ros.node import NavigationNode
from huma.ros.people_state import people_state_message, read_people_state
from huma.ros.settings import NodeConfig
from huma.sim.scenes import load_scene
from huma.sim.world import WorldState

MS = 1_000_000
TOPIC = "/huma/people_state"


class Recorder:
    name = "recorder"

    def __init__(self):
        self.infos = []

    def reset(self, env_info):
        pass

    def act(self, obs, info):
        self.infos.append(info)
        return Action.FORWARD


class WorldRecorder:
    """``policy`` unchanged, keeping the people's paths and speeds of each step's ``info["world"]``."""

    def __init__(self, policy):
        self.policy, self.name, self.people = policy, policy.name, []

    def reset(self, env_info):
        self.policy.reset(env_info)

    def act(self, obs, info):
        world = info["world"]
        self.people.append(([p.tolist() for p in world.human_paths], world.human_speeds.tolist()))
        return self.policy.act(obs, info)


def people(stamp, velocities, speeds, paths):
    state = WorldState(scene=None, config=None, robot_position=None, robot_yaw=0.0, robot_velocity=None,
                       goal_position=None, human_positions=None, human_velocities=np.array(velocities),
                       human_paths=[np.array(p) for p in paths], human_speeds=np.array(speeds))
    return people_state_message(state, stamp)


def node_on_map(**config):
    scene = load_scene("procgen:home:7")
    free = np.argwhere(scene.navigable)
    robot, goal = scene.cell_to_world(*free[0]), scene.cell_to_world(*free[-1])
    recorder = Recorder()
    node = NavigationNode(recorder, NodeConfig(use_map=True, clock="depth", **config))
    node.on_map(compose.occupancy_grid(scene.height, scene.resolution, scene.origin, 1))
    node.on_goal(compose.pose_stamped(*goal, 1))
    return node, recorder, robot


def step(node, robot, t, humans):
    node.on_odom(compose.odometry(*robot, 0.0, t))
    node.on_humans(compose.pose_array(np.array(humans), t))
    node.on_depth(compose.depth_image(np.full((128, 128), 2.0), t))


def events(node):
    return json.loads(node.status_message(node.command()).data)["events"]


def test_the_message_round_trips_exactly():
    velocities, speeds, paths = [[0.1 + 1e-17, -1 / 3]], [0.7071067811865476], [[[1.0, 2.0], [2 / 3, 5.5]]]
    state = read_people_state(people(123, velocities, speeds, paths), TOPIC)
    assert state.stamp_ns == 123 and state.velocities.tolist() == velocities
    assert state.speeds.tolist() == speeds and [p.tolist() for p in state.paths] == paths
    assert read_people_state(people(5, np.zeros((0, 2)), [], []), TOPIC).velocities.shape == (0, 2)


def test_the_planners_get_the_simulators_people_state_only_for_its_stamp():
    node, recorder, robot = node_on_map()
    t = 1_000 * MS
    node.on_people_state(people(t, [[0.5, 0.0]], [0.8], [[[1.0, 1.0], [3.0, 1.0], [3.0, 4.0]]]))
    step(node, robot, t, [[1.0, 1.0]])
    assert node.decide() == Action.FORWARD
    info = recorder.infos[-1]
    world = info["world"]
    assert info["human_velocities"].tolist() == [[0.5, 0.0]] and world.human_velocities.tolist() == [[0.5, 0.0]]
    assert [p.tolist() for p in world.human_paths] == [[[1.0, 1.0], [3.0, 1.0], [3.0, 4.0]]]
    assert world.human_speeds.tolist() == [0.8]

    # a simulator that has sent people states is waited for, like odometry in lockstep
    t += 250 * MS
    step(node, robot, t, [[1.1, 1.0]])
    assert not node.decision_due()
    node.on_people_state(people(t, [[0.4, 0.0]], [0.8], [[[1.1, 1.0], [3.0, 1.0]]]))
    assert node.decide() == Action.FORWARD
    assert recorder.infos[-1]["human_velocities"].tolist() == [[0.4, 0.0]]


def test_without_a_people_state_the_tracker_estimates_are_used():
    node, recorder, robot = node_on_map()
    t = 1_000 * MS
    step(node, robot, t, [[1.0, 1.0]])
    node.decide()
    t += 250 * MS
    step(node, robot, t, [[1.5, 1.0]])
    node.decide()
    world = recorder.infos[-1]["world"]
    assert world.human_velocities == pytest.approx(np.array([[2.0, 0.0]]))
    assert world.human_paths[0] == pytest.approx(np.array([[1.5, 1.0], [11.5, 1.0]]))  # 5 s at constant velocity


@pytest.mark.parametrize("data, event", [
    ("{not json", "not a JSON message"),
    ("[1, 2]", "not a JSON object"),
    ('{"velocities": [], "speeds": [], "paths": []}', "field 'stamp_ns'"),
    ('{"stamp_ns": 1, "velocities": [[NaN, 0]], "speeds": [1], "paths": [[[0, 0]]]}', "field 'velocities'"),
    ('{"stamp_ns": 1, "velocities": [[0, 0], [1]], "speeds": [1, 1], "paths": [[[0, 0]], [[0, 0]]]}',
     "field 'velocities'"),
    ('{"stamp_ns": 1, "velocities": [[0, 0]], "speeds": [1], "paths": [[]]}', "field 'paths'"),
    ('{"stamp_ns": 1, "velocities": [[0, 0]], "speeds": [], "paths": [[[0, 0]]]}', "per person"),
])
def test_a_malformed_people_state_is_reported_in_one_line(data, event):
    node, recorder, robot = node_on_map()
    node.on_people_state(String(data=data))
    reported = [e for e in events(node) if e.startswith(TOPIC + ":")]
    assert len(reported) == 1 and event in reported[0] and "\n" not in reported[0], reported
    step(node, robot, 1_000 * MS, [[1.0, 1.0]])
    assert node.decide() == Action.FORWARD  # nothing to wait for: no people state was accepted


def test_a_people_state_for_other_people_is_ignored_and_reported():
    node, recorder, robot = node_on_map()
    t = 1_000 * MS
    node.on_people_state(people(t, [[0.5, 0.0], [0.0, 0.5]], [0.8, 0.8], [[[1.0, 1.0]], [[2.0, 2.0]]]))
    step(node, robot, t, [[1.0, 1.0]])
    assert node.decide() == Action.FORWARD
    assert recorder.infos[-1]["human_velocities"].tolist() == [[0.0, 0.0]]
    assert any("2 people, but the PoseArray of the same stamp has 1" in e for e in events(node))


def test_lockstep_teacher_episode_equals_in_process_step_by_step(tmp_path):
    """The teacher plans on people's true paths and velocities; over DDS it gets them from the
    simulator's people state, so every step's observation, ``info`` and action is the in-process one."""
    pytest.importorskip("cyclonedds")
    from test_sim_loop import run_over_dds, short_episodes

    from huma.policies import make_policy
    from huma.ros.trace import TracedPolicy, first_differences
    from huma.sim.config import make_world_config
    from huma.sim.env import SocialNavEnv, run_episode
    from huma.sim.episodes import save_episodes

    episode_file = tmp_path / "episodes.json.gz"
    episodes = short_episodes(episode_file)[:1]
    save_episodes(episodes, episode_file)
    in_process, node = (TracedPolicy(WorldRecorder(make_policy("teacher"))) for _ in range(2))
    expected = run_episode(SocialNavEnv(episodes, make_world_config(), seed=0), in_process, 0)
    rows = run_over_dds(tmp_path, episode_file, node, True, "--timing", "lockstep")
    assert rows[0]["steps"] == expected["steps"] == len(in_process.records)
    assert first_differences(in_process.records, node.records) == {}
    # the planner's people: the true remaining paths and speeds, not constant-velocity predictions
    want, got = in_process.policy.people, node.policy.people
    assert any(len(path) > 2 for paths, _ in want for path in paths)
    assert len(got) == len(want) and all(g == w for g, w in zip(got, want))
