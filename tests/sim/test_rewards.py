import numpy as np
import pytest

from huma.sim.config import RewardConfig
from huma.sim.rewards import social_reward


def call(cfg, **kw):
    args = dict(geodesic_before=5.0, geodesic_after=4.75, success=False, human_collision=False,
                scene_collision=False, human_distances=np.zeros(0), robot_xy=np.zeros(2), future_paths=[])
    args.update(kw)
    return social_reward(cfg, **args)


def test_progress_slack_and_success_match_falcon_yaml():
    r, t = call(RewardConfig())
    assert t["progress"] == pytest.approx(1.5 * 0.25) and t["slack"] == -0.002
    assert r == pytest.approx(0.375 - 0.002)
    _, t = call(RewardConfig(), success=True, geodesic_after=0.1)
    assert t["success"] == 10.0


def test_proximity_uses_exp_minus_d_over_2_and_is_gated_near_the_goal():
    d = np.array([1.0, 3.0])  # only the first is within 2 m
    _, t = call(RewardConfig(), human_distances=d)
    assert t["proximity"] == pytest.approx(-0.003 * np.exp(-0.5))
    _, t = call(RewardConfig(), human_distances=d, geodesic_after=1.5)  # goal within 2 m: gated
    assert t["proximity"] == 0.0
    _, t = call(RewardConfig(variant="paper"), human_distances=d, geodesic_after=1.5)
    assert t["proximity"] == pytest.approx(-0.003 * np.exp(-1.0))


def test_trajectory_term_first_hit_per_human():
    path = np.array([[5.0, 5.0], [0.0, 0.01], [0.0, 0.02], [3.0, 3.0], [4.0, 4.0]])
    _, t = call(RewardConfig(), future_paths=[path])
    assert t["trajectory"] == pytest.approx(-0.0005 / 2.0)  # corner t = 1 is the first hit
    _, t = call(RewardConfig(variant="paper"), future_paths=[path])
    assert t["trajectory"] == pytest.approx(-0.0005 * (1 / 2 + 1 / 3))  # k = t+1, t+2 hit


def test_collisions():
    _, t = call(RewardConfig(), human_collision=True, scene_collision=True)
    assert t["human_collision"] == -0.015 and t["scene_collision"] == -0.005


def test_wrong_stop_is_charged_only_when_stop_misses_the_goal():
    cfg = RewardConfig(wrong_stop=2.0)
    _, t = call(cfg, stop=True)
    assert t["wrong_stop"] == -2.0
    _, t = call(cfg, stop=True, success=True, geodesic_after=0.1)
    assert t["wrong_stop"] == 0.0 and t["success"] == 10.0
    _, t = call(cfg)  # no STOP
    assert t["wrong_stop"] == 0.0
    _, t = call(RewardConfig(), stop=True)  # Falcon's reward has no such charge
    assert t["wrong_stop"] == 0.0
