"""``huma vlm make-data``: SFT data from simulator roll-outs, labelled by the privileged teacher.

Roll-outs: a driver acts in each episode, with probability ``explore`` a random move instead, so
the data also covers states the driver would avoid. The driver is the teacher (``driver="teacher"``)
or the deployed hybrid itself (``driver="huma"``: the shipped RL policy and a reasoner, by
default the shipped one). The second is DAgger (Ross et al. 2011) for the reasoner: a reasoner
trained on teacher-driven states meets other states once its own plans and the RL policy drive,
and only the hybrid's own roll-outs show them to it. Every step HUMA's PSC_W switch is fed the
closest-human distance; a moment is **recorded** when the switch fires (the moments the deployed
reasoner is asked about) and, with probability ``ordinary_share``, on any other step. Every
recorded moment is labelled with the teacher's plan from that state, whoever drives.

For each recorded moment: the fused image (and the RGB frame when rendered) as PNG, and one
sample per task in ``tasks``: the category prompt (``prompt.build_prompt``) with the step's
telemetry, answered from privileged state by ``templates`` (the action answer is the
teacher's n-action plan). Samples follow the schema of ``data`` (one JSONL per split).

Splits are by scene: a seeded share ``test_fraction`` of the scenes goes to ``test.jsonl``, the
rest to ``train.jsonl``, so no layout is in both. The run is resumable: each episode's samples
are appended in one write after the episode ends, and a rerun skips the episodes already in the
files (a torn last line from a crash is dropped).
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from huma.actions import Action
from huma.reasoning.sft.data import Sample, write_jsonl
from huma.reasoning.fuse import FuseConfig, fuse
from huma.reasoning.plan import DEFAULT_PLAN_LENGTH
from huma.reasoning.prompt import Task, Telemetry, build_prompt
from huma.reasoning.reasoner import telemetry_from_obs
from huma.reasoning.templates import answers

EXPLORE_ACTIONS = (Action.FORWARD, Action.LEFT, Action.RIGHT, Action.PAUSE)
DRIVERS = ("teacher", "huma")


@dataclass(frozen=True)
class MakeDataConfig:
    out: str
    episodes: str | None = None  # a built-in set name or an episode file; None = procedural layouts
    layouts: tuple[int, int] = (0, 40)  # procedural layout seeds [start, end)
    episodes_per_layout: int = 3
    test_fraction: float = 0.2
    ordinary_share: float = 0.1
    explore: float = 0.1
    n_actions: int = DEFAULT_PLAN_LENGTH
    tasks: tuple[Task, ...] = tuple(Task)
    max_steps: int = 300
    rgb: bool = False
    seed: int = 0
    fuse: FuseConfig = field(default_factory=FuseConfig)
    driver: str = "teacher"
    driver_model: str | None = None  # the driving hybrid's reasoner directory (None: the hybrid's shipped one)
    driver_checkpoint: str | None = None  # the driving hybrid's RL weights (None: the shipped ones)
    people_line: bool = True  # the prompt's tracked-people line (``prompt.people_text``); training records it in the card

    def __post_init__(self) -> None:
        if self.driver not in DRIVERS:
            raise ValueError(f"--driver must be one of {', '.join(DRIVERS)}, got {self.driver!r}")
        if self.driver == "teacher" and (self.driver_model or self.driver_checkpoint):
            raise ValueError("--driver-model and --driver-checkpoint apply to --driver huma only")
        if self.driver == "huma" and self.explore > 0:
            # the hybrid feeds the action it chose back into its LSTM and prompt; a random move
            # executed behind its back would make both lie
            raise ValueError("--explore must be 0 with --driver huma (the hybrid's own mistakes give the diversity)")


def load_source_episodes(config: MakeDataConfig):
    if config.episodes:
        from huma.sim.sets import load_episode_set

        return load_episode_set(config.episodes)
    from huma.sim.build_sets import generate_procedural
    from huma.sim.generate import GeneratorConfig

    return generate_procedural(range(*config.layouts), config.episodes_per_layout, config.seed, GeneratorConfig(),
                               progress=False)  # fmt: skip


def scene_splits(scene_ids: list[str], test_fraction: float, seed: int) -> dict[str, str]:
    """scene id -> "train" | "test"; a seeded share of the scenes (at least one if > 1) is test."""
    scenes = sorted(set(scene_ids))
    order = np.random.default_rng(seed).permutation(len(scenes))
    n_test = min(len(scenes) - 1, max(1, round(test_fraction * len(scenes)))) if len(scenes) > 1 and test_fraction > 0 else 0
    test = {scenes[i] for i in order[:n_test]}
    return {s: "test" if s in test else "train" for s in scenes}


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text)


def done_episodes(path: Path) -> set[str]:
    """Episode keys already in a split file; truncates a torn last line left by a crash."""
    if not path.is_file():
        return set()
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        data = data[: data.rfind(b"\n") + 1]
        path.write_bytes(data)
    return {json.loads(line)["episode"] for line in data.decode("utf-8").splitlines() if line.strip()}


def _write_png(path: Path, rgb: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"{path}: could not write PNG")


def telemetry_record(telemetry: Telemetry) -> dict:
    """A moment's telemetry as the data file's ``telemetry`` object (people: robot-frame [x, y, vx, vy])."""
    return {"goal_distance_m": round(telemetry.goal_distance_m, 3),
            "goal_angle_rad": round(telemetry.goal_angle_rad, 4),
            "closest_human_m": round(telemetry.closest_human_m, 3),
            "path_distance_m": None if telemetry.path_distance_m is None else round(telemetry.path_distance_m, 3),
            "path_angle_rad": None if telemetry.path_angle_rad is None else round(telemetry.path_angle_rad, 4),
            "last_action": None if telemetry.last_action is None else telemetry.last_action.name,
            "people": [[round(v, 3) for v in (p.x, p.y, p.vx, p.vy)] for p in telemetry.people or ()]}  # fmt: skip


def moment_samples(config: MakeDataConfig, root: Path, key: str, scene: str, episode: str, obs, info, plan,
                   switch: bool, rng: np.random.Generator) -> list[Sample]:  # fmt: skip
    """Save one moment's images; return its samples (one per task)."""
    from huma.reasoning.backends.teacher_backend import situation_from_state

    image_path = root / "images" / f"{key}.png"
    _write_png(image_path, fuse(obs.get("depth"), obs["pointgoal"], obs.get("rgb"), config.fuse))
    meta: dict = {}
    if "rgb" in obs:
        _write_png(root / "images" / f"{key}_rgb.png", obs["rgb"])
        meta["rgb"] = f"images/{key}_rgb.png"
    telemetry = telemetry_from_obs(obs, info)
    situation = situation_from_state(info["world"], telemetry.goal_distance_m, telemetry.goal_angle_rad, tuple(plan))
    texts = answers(situation, rng)
    meta.update({"episode": episode, "switch": switch, "n_actions": config.n_actions,
                 "telemetry": telemetry_record(telemetry)})
    samples = []
    for task in config.tasks:
        prompt = build_prompt(telemetry, config.n_actions, task, config.fuse, people_line=config.people_line)
        samples.append(Sample(id=f"{key}-{task.value}", image=image_path.resolve(), system=prompt.system,
                              user=prompt.user, answer=texts[task], task=task, plan=tuple(plan), scene=scene,
                              meta=dict(meta)))  # fmt: skip
    return samples


def make_driver(config: MakeDataConfig):
    """The policy that drives the roll-outs (None: the teacher's own plan drives)."""
    if config.driver == "teacher":
        return None
    from huma.policies import make_policy

    return make_policy("huma", reasoner="transformers" if config.driver_model else "shipped",
                       model=config.driver_model, checkpoint=config.driver_checkpoint)


def roll_out(config: MakeDataConfig, env, index: int, root: Path, teacher, rng: np.random.Generator,
             driver=None) -> list[Sample]:  # fmt: skip
    from huma.hybrid.switch import PscWindowSwitch

    obs, info = env.reset(options={"episode_index": index})
    ep = env.world.episode
    if driver is not None:
        driver.reset({"episode": ep, "config": env.config})
    episode_key = f"{ep.scene_id}|{ep.episode_id}"
    switch = PscWindowSwitch()
    samples: list[Sample] = []
    previous = None  # the last executed action: the prompt reports it, the teacher keeps it on ties
    for step in range(config.max_steps):
        info = env.policy_info(info)
        fires = switch.update(float(np.asarray(obs["closest_human"]).reshape(-1)[0]))
        record = fires or rng.random() < config.ordinary_share
        env_obs, obs = obs, {**obs, "last_action": -1 if previous is None else int(previous)}
        plan = teacher.plan(info["world"], config.n_actions, previous=previous) if driver is None or record else None
        if record:
            key = f"{_slug(ep.scene_id)}-{_slug(ep.episode_id)}-t{step:04d}"
            samples += moment_samples(config, root, key, ep.scene_id, episode_key, obs, info, plan, fires, rng)
        action = plan[0] if driver is None else driver.act(env_obs, info)
        if rng.random() < config.explore:
            action = EXPLORE_ACTIONS[int(rng.integers(len(EXPLORE_ACTIONS)))]
        previous = action
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return samples


def make_data(config: MakeDataConfig, progress: bool = True) -> dict:
    """Write ``OUT/{train,test}.jsonl`` and ``OUT/images``; returns counts per split."""
    from tqdm import tqdm

    from huma.sim.config import WorldConfig
    from huma.policies.teacher import TeacherPolicy
    from huma.sim.env import SocialNavEnv

    root = Path(config.out)
    root.mkdir(parents=True, exist_ok=True)
    episodes = load_source_episodes(config)
    splits = scene_splits([e.scene_id for e in episodes], config.test_fraction, config.seed)
    files = {name: root / f"{name}.jsonl" for name in ("train", "test")}
    done = set().union(*(done_episodes(p) for p in files.values()))
    env = SocialNavEnv(episodes, WorldConfig(rgb=config.rgb, max_steps=config.max_steps), seed=config.seed)
    teacher = TeacherPolicy()
    driver = make_driver(config)
    for index, ep in enumerate(tqdm(episodes, desc="make-data", disable=not progress)):
        if f"{ep.scene_id}|{ep.episode_id}" in done:
            continue
        rng = np.random.default_rng([config.seed, index])
        samples = roll_out(config, env, index, root, teacher, rng, driver)
        write_jsonl(samples, files[splits[ep.scene_id]], append=True)
    return summarize(root)


def summarize(root: Path) -> dict:
    """Moments, samples, switch share and first-action counts per split (from the files)."""
    out = {}
    for name in ("train", "test"):
        path = root / f"{name}.jsonl"
        records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.is_file() else []
        actions = [r for r in records if r["task"] == Task.ACTION.value]
        out[name] = {
            "samples": len(records),
            "moments": len(actions),
            "scenes": len({r["scene"] for r in records}),
            "switch_share": round(sum(r["switch"] for r in actions) / len(actions), 3) if actions else None,
            "first_actions": dict(Counter(r["plan"][0] for r in actions).most_common()),
        }
    (root / "summary.json").write_text(json.dumps(out, indent=1))
    return out
