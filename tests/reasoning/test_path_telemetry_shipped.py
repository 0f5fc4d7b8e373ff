"""The global-path waypoint in the prompt telemetry, and the shipped reasoner end to end."""

import math

import numpy as np
import pytest

from huma.actions import Action
from huma.errors import HumaError
from huma.reasoning import PlanStatus, Task, Telemetry, build_prompt
from huma.reasoning.prompt import side_word
from huma.reasoning.reasoner import ReasonerError, telemetry_from_obs

OBS = {"pointgoal": np.array([4.0, 0.3], np.float32), "closest_human": np.array([1.2], np.float32)}


def test_prompt_reports_the_path_waypoint_or_says_there_is_no_map():
    with_path = build_prompt(Telemetry(3.2, -0.4, 1.1, path_distance_m=2.5, path_angle_rad=0.9), 8).user
    assert "Path: next waypoint 2.50 m at +0.90 rad (left)." in with_path
    no_map = build_prompt(Telemetry(3.2, -0.4, 1.1), 8, Task.FULL).user
    assert "Path: no map, steer by the goal bearing." in no_map
    paper = build_prompt(Telemetry(3.2, -0.4, 1.1, 2.5, 0.9), 8, path_line=False).user
    assert "Path:" not in paper and "-0.40 rad" in paper


@pytest.mark.parametrize(
    "angle, word", [(0.0, "ahead"), (0.2, "ahead"), (-0.5, "right"), (1.0, "left"), (2.5, "behind left"), (-3.0, "behind right")]
)
def test_side_words(angle, word):
    assert side_word(angle) == word


def test_prompt_reports_the_last_action():
    tel = telemetry_from_obs({**OBS, "last_action": int(Action.LEFT)})
    assert tel.last_action is Action.LEFT
    assert "Last action: [LEFT]." in build_prompt(tel, 8).user
    assert "Last action: none." in build_prompt(telemetry_from_obs({**OBS, "last_action": -1}), 8).user
    assert "Last action" not in build_prompt(tel, 8, path_line=False).user  # the paper's telemetry alone
    with pytest.raises(HumaError, match="last_action"):
        telemetry_from_obs({**OBS, "last_action": 17})


def test_path_point_comes_from_the_observation_or_the_world():
    tel = telemetry_from_obs({**OBS, "path_point": [1.5, -0.25]})
    assert (tel.path_distance_m, tel.path_angle_rad) == pytest.approx((1.5, -0.25))
    assert telemetry_from_obs(OBS).path_angle_rad is None
    with pytest.raises(ReasonerError, match="path_point"):
        telemetry_from_obs({**OBS, "path_point": [1.0, 2.0, 3.0]})

    from huma.sim.build_sets import generate_procedural
    from huma.policies.astar import heading_error, next_path_point
    from huma.sim.env import SocialNavEnv
    from huma.sim.generate import GeneratorConfig

    env = SocialNavEnv(generate_procedural(range(1), 1, 0, GeneratorConfig(), progress=False), seed=0)
    obs, info = env.reset(options={"episode_index": 0})
    info = env.policy_info(info)
    tel = telemetry_from_obs(obs, info)
    state = info["world"]
    point = next_path_point(state)
    assert tel.path_distance_m == pytest.approx(float(np.hypot(*(point - state.robot_position))))
    assert tel.path_angle_rad == pytest.approx(heading_error(state, point))
    assert -math.pi <= tel.path_angle_rad <= math.pi


@pytest.fixture(scope="module")
def shipped():
    pytest.importorskip("transformers", reason="the shipped reasoner runs on the [vlm] extra (transformers)")
    from huma.hybrid.reasoners import make_reasoner

    reasoner = make_reasoner("shipped")
    yield reasoner
    reasoner.close()


@pytest.mark.parametrize("policy", ["vlm", "huma"])
def test_shipped_reasoners_are_small_and_complete(policy):
    from huma.hybrid.reasoners import shipped_reasoner_dir

    root = shipped_reasoner_dir(policy)
    for name in ("config.json", "model.safetensors", "tokenizer.json", "processor_config.json"):
        assert (root / name).is_file(), name
    assert sum(p.stat().st_size for p in root.rglob("*") if p.is_file()) <= 25 * 2**20
    with pytest.raises(HumaError, match="no shipped reasoner for policy 'orca'"):
        shipped_reasoner_dir("orca")


def test_shipped_reasoner_gives_a_complete_plan(shipped):
    rng = np.random.default_rng(0)
    obs = {**OBS, "depth": rng.uniform(0.0, 1.0, (64, 64, 1)).astype(np.float32), "path_point": [1.0, 0.8]}
    result = shipped.reason(obs)
    assert result.plan.status is PlanStatus.COMPLETE, result.raw_text
    assert len(result.plan.actions) == 8 and all(isinstance(a, Action) for a in result.plan.actions)
    assert result.latency_s > 0  # its speed is measured by benchmarks/bench_reasoner.py


def test_the_hybrids_shipped_reasoner_reads_the_people_and_answers_one_action():
    pytest.importorskip("transformers", reason="the shipped reasoner runs on the [vlm] extra (transformers)")
    from huma.hybrid.controller import make_huma_policy

    hybrid = make_huma_policy(fast_policy="astar")  # --reasoner shipped, plan length 8 asked
    reasoner = hybrid.reasoner
    assert reasoner.model_dir.name == "hybrid_reasoner"
    assert reasoner.config.n_actions == 1 and reasoner.config.people_line and reasoner.config.path_line
    rng = np.random.default_rng(0)
    obs = {**OBS, "depth": rng.uniform(0.0, 1.0, (64, 64, 1)).astype(np.float32), "path_point": [1.0, 0.8],
           "people": [[1.0, 0.2, -0.5, 0.0]]}
    user = reasoner.build_inputs(obs, {})[1].user
    assert "People: 1.02 m at +0.20 rad (ahead), approaching" in user and "Actions wanted: 1." in user
    result = reasoner.reason(obs)
    assert result.plan.status is PlanStatus.COMPLETE and len(result.plan.actions) == 1, result.raw_text
    reasoner.close()
