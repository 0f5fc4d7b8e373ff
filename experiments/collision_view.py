"""Replay a policy's human-collision episodes and ask who closed the gap, and whether the
person it touched was in the camera's view in the steps before contact.

A depth-only policy can only dodge what its camera shows; the teacher, which knows every
path, dodges the rest. This measures how much of a student's H-Coll is of the second kind.
Results and the command: docs/rl-experiments.md, "Who walks into whom".

    python experiments/collision_view.py --weights W --episodes SET --run DIR_OF_AN_EVAL_OF_W
"""

from __future__ import annotations

import argparse
import json
import math
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from huma.bench.runner import PolicySpec
from huma.bench.sets import load_episode_set
from huma.config import make_world_config
from huma.sim.env import SocialNavEnv, run_episode
from huma.sim.episodes import wrap_angle

LAST_STEPS = 8
HALF_FOV = math.radians(45)  # the default depth camera's 90° horizontal field of view
_args: dict = {}


def _init(weights: str, episodes: str) -> None:
    import torch

    torch.set_num_threads(1)
    _args["env"] = SocialNavEnv(load_episode_set(episodes), make_world_config(), seed=0)
    _args["policy"] = PolicySpec("rl", {"checkpoint": weights}).build()


def replay(index: int) -> dict | None:
    """The last ``LAST_STEPS`` steps before contact, seen from the person finally touched."""
    env, log = _args["env"], []

    def hook(env, obs, info, action):
        w = env.world
        log.append((w.robot_position.copy(), float(w.robot_yaw), w.crowd.positions.copy(), int(action)))

    row = run_episode(env, _args["policy"], index, on_step=hook)
    if not row["human_collision"]:
        return None  # the replay diverged from the recorded run
    w = env.world
    h = int(np.argmin(np.linalg.norm(w.crowd.positions - w.robot_position, axis=-1)))
    seen = []
    for pos, yaw, people, _ in log[-LAST_STEPS:]:
        v = people[h] - pos
        seen.append(abs(wrap_angle(math.atan2(v[1], v[0]) - yaw)) < HALF_FOV)
    robot0, _, people0, _ = log[-LAST_STEPS]
    gap = people0[h] - robot0
    u = gap / max(float(np.linalg.norm(gap)), 1e-9)
    return {"index": index, "seen_any": any(seen), "seen_last": seen[-1],
            "forward_share": float(np.mean([a == 1 for *_, a in log[-LAST_STEPS:]])),
            "robot_closed": float(np.dot(w.robot_position - robot0, u)),
            "person_closed": float(np.dot(people0[h] - w.crowd.positions[h], u)), "gap": float(np.linalg.norm(gap))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--weights", required=True, help="the RL policy's inference .safetensors")
    p.add_argument("--episodes", required=True, help="the episode set the run used")
    p.add_argument("--run", required=True, help="the output folder of 'huma eval' for these weights (episodes.jsonl)")
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args()
    episodes = load_episode_set(a.episodes)
    index = {e.episode_id: i for i, e in enumerate(episodes)}
    rows = [json.loads(line) for line in (Path(a.run) / "episodes.jsonl").read_text().splitlines()]
    todo = [index[r["episode_id"]] for r in rows if r["human_collision"]]
    with Pool(a.workers, initializer=_init, initargs=(a.weights, a.episodes)) as pool:
        out = [o for o in pool.map(replay, todo) if o is not None]
    n = max(len(out), 1)
    def mean(k):
        return float(np.mean([o[k] for o in out]))
    print(f"{len(out)} of {len(todo)} collisions replayed; over the last {LAST_STEPS} steps before contact:")
    print(f"  the person was in the 90° view at some step: {sum(o['seen_any'] for o in out) / n:.2f}, "
          f"at the last step: {sum(o['seen_last'] for o in out) / n:.2f}")
    print(f"  FORWARD share of the robot's actions: {mean('forward_share'):.2f}")
    print(f"  gap {mean('gap'):.2f} m closed by the robot {mean('robot_closed'):.2f} m, by the person "
          f"{mean('person_closed'):.2f} m; the person closed more in {sum(o['person_closed'] > o['robot_closed'] for o in out) / n:.2f}")


if __name__ == "__main__":
    main()
