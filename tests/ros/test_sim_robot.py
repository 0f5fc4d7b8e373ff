"""``huma ros sim``'s reading of the node's status: anything on the topic is survived, counted and reported."""

import json
import types

import pytest

pytest.importorskip("cyclonedds")

from huma.actions import Action  # noqa: E402
from huma.ros import sim_robot  # noqa: E402
from huma.ros.msgs import String  # noqa: E402


class FakeBus:
    def publisher(self, topic, msg_type, qos):
        return types.SimpleNamespace(write=lambda msg: None)

    def subscribe(self, topic, msg_type, callback, qos, on_error=None):
        return None


def robot_with_inbox(*statuses):
    env = types.SimpleNamespace(config=types.SimpleNamespace(step=types.SimpleNamespace(dt=0.25)))
    robot = sim_robot.SimRobot(env, FakeBus(), sim_robot.SimRobotConfig(command_timeout_s=5.0, connect_timeout_s=5.0))
    for data in statuses:
        robot._inbox.put(("status", String(data=data)))
    return robot


HOSTILE = ["not json", "[1, 2]", "3", "null", json.dumps({"state": 5, "decided_at": "soon", "map": [1], "action": []})]


def test_a_non_json_status_never_crashes_the_goal_handshake():
    robot = robot_with_inbox(*HOSTILE, json.dumps({"goal": [1.0, 2.0], "map": None}))
    robot._await_goal_ack([1.0, 2.0], sim_robot.START_NS)
    assert robot.ignored_status == 4


def test_a_non_json_status_never_crashes_waiting_for_an_action():
    robot = robot_with_inbox(*HOSTILE, json.dumps({"decided_at": sim_robot.START_NS / 1e9, "action": "STOP"}))
    assert robot._await_action(sim_robot.START_NS) == Action.STOP
    assert robot.ignored_status == 4


def test_ignored_statuses_are_reported_after_the_run(monkeypatch):
    class Robot:
        def __init__(self, env, bus, config):
            self.ignored_status = 2

        def wait_for_node(self):
            pass

        def run_episode(self, index):
            return {"episode_id": str(index)}

    monkeypatch.setattr(sim_robot, "SimRobot", Robot)
    monkeypatch.setattr("huma.sim.env.SocialNavEnv", lambda *a, **k: None)
    with pytest.warns(UserWarning, match="ignored 2 message"):
        assert sim_robot.run_sim([object()], None, bus=FakeBus()) == [{"episode_id": "0"}]
