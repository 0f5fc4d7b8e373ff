import json

import numpy as np
import pytest

from huma.actions import Action
from huma.reasoning import Mode, PlanStatus, ReasonerConfig, ReasonerError, parse_plan
from huma.reasoning.sft.data import load_jsonl
from huma.reasoning.prompt import Task
from huma.reasoning.templates import HumanView, Situation, answers

pytest.importorskip("huma.policies.teacher", reason="the simulator's teacher is not available")
from huma.reasoning.backends.teacher_backend import TeacherReasoner, situation_from_state  # noqa: E402
from huma.hybrid.rollout_data import MakeDataConfig, make_data, scene_splits  # noqa: E402


def test_templates_read_back_through_the_parser():
    s = Situation(3.0, 0.5, (HumanView(0.8, 0.2, -0.6, 0.0),), (Action.PAUSE, Action.PAUSE, Action.FORWARD))
    texts = answers(s, np.random.default_rng(0))
    assert "0.8 m" in texts[Task.PERCEPTION] and "straight ahead" in texts[Task.PERCEPTION]
    assert "walking toward the robot" in texts[Task.PREDICTION]
    assert "wait" in texts[Task.EXPLANATION]
    assert parse_plan(texts[Task.FULL], 3).actions == s.plan
    assert texts[Task.ACTION] == "[PAUSE] [PAUSE] [FORWARD]"


class FakeState:
    robot_position = np.array([1.0, 1.0])
    robot_yaw = np.pi / 2  # facing +y
    robot_velocity = np.zeros(2)
    human_positions = np.array([[0.0, 3.0]])  # 2 m ahead, 1 m to the left
    human_velocities = np.array([[1.0, 0.0]])  # walking toward +x = to the robot's right
    steps = 3


def test_situation_is_in_robot_frame():
    h = situation_from_state(FakeState(), 3.0, 0.1, ()).humans[0]
    assert (h.x, h.y) == pytest.approx((2.0, 1.0))
    assert (h.vx, h.vy) == pytest.approx((0.0, -1.0))


def test_teacher_reasoner_in_the_simulator():
    from huma.sim.build_sets import generate_procedural
    from huma.sim.env import SocialNavEnv
    from huma.sim.generate import GeneratorConfig

    env = SocialNavEnv(generate_procedural(range(1), 1, 0, GeneratorConfig(), progress=False), seed=0)
    obs, info = env.reset(options={"episode_index": 0})
    info = env.policy_info(info)
    res = TeacherReasoner(ReasonerConfig(mode=Mode.REASONING, n_actions=8)).reason(obs, info)
    assert res.plan.status is PlanStatus.COMPLETE and len(res.plan.actions) == 8 and res.backend == "teacher"
    assert res.raw_text.startswith("Perception:") and res.explanation
    assert parse_plan(res.raw_text, 8).actions == res.plan.actions
    with pytest.raises(ReasonerError, match="info\\['world'\\]"):
        TeacherReasoner().reason(obs, {})


def test_scene_splits_are_disjoint_and_seeded():
    scenes = [f"s{i}" for i in range(10)] * 3
    split = scene_splits(scenes, 0.2, seed=0)
    assert sorted(split.values()).count("test") == 2 and split == scene_splits(scenes, 0.2, seed=0)
    assert set(scene_splits(["a"], 0.5, 0).values()) == {"train"}


def test_make_data_writes_schema_and_resumes(tmp_path):
    cfg = MakeDataConfig(out=str(tmp_path), layouts=(0, 3), episodes_per_layout=1, max_steps=40, ordinary_share=0.2,
                         tasks=(Task.ACTION, Task.FULL), test_fraction=0.34)  # fmt: skip
    summary = make_data(cfg, progress=False)
    assert summary["train"]["scenes"] + summary["test"]["scenes"] <= 3
    train = load_jsonl(tmp_path / "train.jsonl")
    test = load_jsonl(tmp_path / "test.jsonl") if (tmp_path / "test.jsonl").exists() else []
    assert not {s.scene for s in train} & {s.scene for s in test}
    action = [s for s in train if s.task is Task.ACTION]
    assert action and all(parse_plan(s.answer, 8).actions == s.plan for s in action)
    assert all(s.image.is_file() for s in train)
    assert "Actions wanted: 8" in action[0].user and "[STOP]" in action[0].system
    before = (tmp_path / "train.jsonl").read_bytes()
    with (tmp_path / "train.jsonl").open("ab") as f:
        f.write(b'{"id": "torn')  # a crash mid-write
    assert make_data(cfg, progress=False) == summary  # nothing redone, the torn line dropped
    assert (tmp_path / "train.jsonl").read_bytes() == before
    record = json.loads(before.splitlines()[0])
    assert {"episode", "switch", "telemetry", "plan", "messages"} <= set(record)
    assert all(len(p) == 4 for p in record["telemetry"]["people"])
    assert " People: " in action[0].user


def test_make_data_can_leave_the_people_line_out(tmp_path):
    cfg = MakeDataConfig(out=str(tmp_path), layouts=(0, 1), episodes_per_layout=1, max_steps=10, ordinary_share=1.0,
                         tasks=(Task.ACTION,), test_fraction=0.0, people_line=False)  # fmt: skip
    make_data(cfg, progress=False)
    samples = load_jsonl(tmp_path / "train.jsonl")
    assert samples and not any("People:" in s.user for s in samples)


def test_hybrid_driver_records_the_hybrids_own_states(tmp_path):
    from huma.policies import make_policy
    from huma.hybrid.rollout_data import load_source_episodes
    from huma.sim.env import SocialNavEnv, run_episode

    cfg = MakeDataConfig(out=str(tmp_path), layouts=(0, 1), episodes_per_layout=1, max_steps=25, ordinary_share=1.0,
                         tasks=(Task.ACTION,), test_fraction=0.0, driver="huma", explore=0.0)  # fmt: skip
    make_data(cfg, progress=False)
    recorded = [s.meta["telemetry"]["goal_distance_m"] for s in load_jsonl(tmp_path / "train.jsonl")]
    env = SocialNavEnv(load_source_episodes(cfg), seed=cfg.seed)
    env.config = type(env.config)(max_steps=cfg.max_steps)
    seen = []
    run_episode(env, make_policy("huma"), 0, on_step=lambda e, obs, info, a: seen.append(round(float(obs["pointgoal"][0]), 3)))
    assert len(recorded) == len(seen) and recorded == pytest.approx(seen, abs=1e-3)
    with pytest.raises(ValueError, match="explore"):
        MakeDataConfig(out=str(tmp_path), driver="huma")
    with pytest.raises(ValueError, match="driver"):
        MakeDataConfig(out=str(tmp_path), driver="orca")
