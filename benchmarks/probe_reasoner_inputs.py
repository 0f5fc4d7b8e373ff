"""How much do the prompt's numbers say? Random-forest probes of the teacher's first action.

    python3 benchmarks/probe_reasoner_inputs.py DATA_DIR                    # offline probe
    python3 benchmarks/probe_reasoner_inputs.py DATA_DIR --closed-loop val50 # + the probe as the hybrid's reasoner

DATA_DIR is a ``huma vlm make-data`` output (its ``telemetry`` records carry the goal, the path
waypoint, the last action and the tracked people). A random forest (200 trees,
``min_samples_leaf=2``, seed 0) is fitted on ``train.jsonl`` and scored on ``test.jsonl`` with
three input sets: the telemetry numbers, + the last action, + the two nearest people (robot-frame
position and velocity). It sees no image, so it is a floor on what those inputs tell a model.

``--closed-loop EPISODES`` (an episode set name or file; ``val50`` = every sixth val episode,
the benchmark's 50-episode subset) runs the hybrid (shipped RL policy, default settings) with a
forest as its reasoner, once with and once without the people inputs, giving one-action plans
(n = 1). It answers whether a reasoner that reads these numbers well would beat ``rl`` alone.
Needs scikit-learn (not a huma dependency).
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

import numpy as np

LAST_ACTIONS = (None, "STOP", "FORWARD", "LEFT", "RIGHT", "BACKWARD", "PAUSE")
NO_PERSON = [20.0, 0.0, 0.0, 0.0]


def features(telemetry: dict, use_last: bool, use_people: bool) -> list[float]:
    """One forest input row from a data file's ``telemetry`` object (``simdata.telemetry_record``)."""
    row = [telemetry["goal_distance_m"], telemetry["goal_angle_rad"], min(telemetry["closest_human_m"], 20.0),
           telemetry["path_distance_m"], telemetry["path_angle_rad"]]  # fmt: skip
    if use_last:
        row += [float(telemetry["last_action"] == k) for k in LAST_ACTIONS]
    if use_people:
        near = sorted(telemetry.get("people", []), key=lambda p: np.hypot(p[0], p[1]))[:2]
        row += [v for p in near for v in p] + NO_PERSON * (2 - len(near))
    return row


def load(path: Path) -> tuple[list[dict], list[str]]:
    """The action moments' ``telemetry`` objects and the teacher's first actions."""
    records = [json.loads(line) for line in path.read_text().splitlines()]
    actions = [r for r in records if r["task"] == "action"]
    return [r["telemetry"] for r in actions], [r["plan"][0] for r in actions]


INPUTS = {"telemetry": (False, False), "+ last action": (True, False), "+ people": (True, True)}


def fit(records, labels, use_last, use_people):
    from sklearn.ensemble import RandomForestClassifier

    x = [features(r, use_last, use_people) for r in records]
    return RandomForestClassifier(200, min_samples_leaf=2, random_state=0, n_jobs=1).fit(x, labels)


class ForestReasoner:
    """The hybrid's reasoner interface over a fitted forest: a one-action plan per call."""

    name = "forest"
    config = None

    def __init__(self, forest, use_people: bool):
        self.forest, self.use_people = forest, use_people

    def reason(self, obs, info=None):
        from huma.actions import Action
        from huma.reasoning.plan import Plan, PlanStatus
        from huma.reasoning.reasoner import ReasonerResult, telemetry_from_obs
        from huma.hybrid.rollout_data import telemetry_record

        telemetry = telemetry_record(telemetry_from_obs(obs, info))
        action = Action[self.forest.predict([features(telemetry, True, self.use_people)])[0]]
        return ReasonerResult(Plan((action,), PlanStatus.COMPLETE, action.token, 1), action.token, 0.0, 0, 0, None,
                              self.name)  # fmt: skip

    def close(self) -> None:
        return None


def closed_loop(forest, use_people: bool, episodes) -> dict:
    from huma.hybrid.controller import make_huma_policy
    from huma.sim.env import SocialNavEnv, run_episode

    policy = make_huma_policy(reasoner="teacher", plan_length=1)
    policy.reasoner = ForestReasoner(forest, use_people)
    env = SocialNavEnv(episodes, seed=0)
    ends = collections.Counter()
    for k in range(len(episodes)):
        row = run_episode(env, policy, k)
        ends["success" if row["success"] else "human collision" if row["human_collision"] else
             "early stop" if row["stop_called"] else "timeout"] += 1  # fmt: skip
    return {"SR": 100 * ends["success"] / len(episodes), "H-Coll": 100 * ends["human collision"] / len(episodes),
            "ends": dict(ends)}  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("data", type=Path, help="a huma vlm make-data directory")
    parser.add_argument("--closed-loop", metavar="EPISODES", help="also run the hybrid with the forest as reasoner")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    train, train_y = load(args.data / "train.jsonl")
    test, test_y = load(args.data / "test.jsonl")
    print(f"{len(train)} train / {len(test)} test moments; majority first action "
          f"{collections.Counter(test_y).most_common(1)[0]}")  # fmt: skip
    forests = {}
    for name, (use_last, use_people) in INPUTS.items():
        forests[name] = fit(train, train_y, use_last, use_people)
        x = [features(r, use_last, use_people) for r in test]
        print(f"{name:>15}: held-out first-action accuracy {np.mean(forests[name].predict(x) == np.array(test_y)):.3f}")
    if args.closed_loop:
        from huma.sim.sets import load_episode_set

        episodes = load_episode_set("val")[::6] if args.closed_loop == "val50" else load_episode_set(args.closed_loop)
        for name in ("+ last action", "+ people"):
            print(f"closed loop, {name}, {len(episodes)} episodes:", closed_loop(forests[name], name == "+ people", episodes))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
