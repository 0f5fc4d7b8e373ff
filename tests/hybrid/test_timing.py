"""Timing modes change world time as documented (real world, real teacher reasoner, fixed latency)."""

import numpy as np
import pytest

from huma.sim.sets import load_episode_set
from huma.hybrid.timing import LatencyModel, TimingMode, latency_steps
from huma.errors import HumaError
from huma.policies import make_policy
from huma.sim.env import SocialNavEnv, run_episode


def trace(room_set, timing, steps=6):
    """(world time, robot xy, human xy, controller, action) before each of the first ``steps`` steps."""
    env = SocialNavEnv(load_episode_set(str(room_set[1])))
    policy = make_policy("huma", reasoner="teacher", fast_policy="astar", trigger="distance",
                         trigger_radius=50.0, timing=timing, latency="fixed:1.0")
    out = []

    def on_step(env_, obs, info, action):
        if len(out) < steps:
            w = env_.world
            out.append((w.time, w.robot_position.copy(), w.crowd.positions[0].copy(), policy.control, action))

    row = run_episode(env, policy, 0, on_step=on_step)
    return out, row


def test_freeze_applies_the_plan_at_the_request_step(room_set):
    out, row = trace(room_set, "freeze")
    assert out[0][0] == 0.0 and out[0][3] == "vlm"
    assert row["vlm_wait_steps"] == 0


def test_pause_holds_the_robot_while_the_crowd_moves_for_the_latency(room_set):
    out, row = trace(room_set, "pause")
    assert [c for _, _, _, c, _ in out[:4]] == ["wait"] * 4  # 1.0 s / 0.25 s
    assert all(a.name == "PAUSE" for *_, a in out[:4])
    assert np.allclose(out[4][1], out[0][1])  # the robot did not move
    assert not np.allclose(out[4][2], out[0][2])  # the person did
    assert out[4][0] == pytest.approx(1.0) and out[4][3] == "vlm"  # the plan arrives after 1.0 s
    assert row["vlm_wait_steps"] >= 4 and row["steps"] >= 5  # held steps count as steps


def test_realistic_keeps_the_fast_policy_driving_until_the_plan_arrives(room_set):
    out, _ = trace(room_set, "realistic")
    assert [c for _, _, _, c, _ in out[:4]] == ["rl"] * 4
    assert out[4][1][0] > out[0][1][0] + 0.5  # astar drove towards the goal meanwhile
    assert out[4][0] == pytest.approx(1.0) and out[4][3] == "vlm"


def test_latency_models_and_steps():
    assert LatencyModel.parse("measured", "openai").seconds(0.3) == 0.3
    assert LatencyModel.parse("fixed:2.425", "openai").seconds(0.3) == 2.425
    assert LatencyModel.parse("default", "teacher").seconds(0.001) == 2.425
    assert LatencyModel.parse("default", "transformers").fixed_s is None
    assert latency_steps(2.425, 0.25) == 10 and latency_steps(1.0, 0.25) == 4 and latency_steps(0.0, 0.25) == 0
    for bad in ("fixed", "fixed:x", "fixed:-2", "fixed:inf", "soon"):
        with pytest.raises(HumaError):
            LatencyModel.parse(bad, "teacher")
    with pytest.raises(HumaError):
        TimingMode.parse("slow")
