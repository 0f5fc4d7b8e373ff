"""Do the teacher's omniscient labels differ from what the robot could know? An agreement probe.

    python3 benchmarks/probe_expert_agreement.py --episodes val --limit 30
    python3 benchmarks/probe_expert_agreement.py --episodes runs/select300.json.gz --limit 30 --checkpoint W.safetensors

The RL policy (the shipped weights unless ``--checkpoint``; argmax) drives each episode. At
every step the ``teacher`` (plans on the floor plan) and the ``explorer`` (the same planner on
the map its camera has shown it, unseen space free) label the state, both told the action the
robot last executed, as under DAgger. It prints how often the policy's action matches each
label and how often the two labels agree, plus the commonest (policy, explorer) pairs. If the
teacher's labels were hard to imitate because they use map knowledge the robot lacks, the two
labels would disagree often on the policy's own states. The policy's agreement with the
explorer is also split by the goal's bearing and by the distance to the nearest person.
"""

from __future__ import annotations

import argparse
import collections

import numpy as np
from tqdm import tqdm

from huma.sim.sets import load_episode_set
from huma.policies import make_policy
from huma.sim.env import SocialNavEnv


BEARING_BINS_DEG = (0, 30, 90, 150, 180)


def situation(obs: dict, info: dict) -> tuple[str, str]:
    """(goal bearing bin, people near or not) of one step."""
    bearing = abs(np.degrees(float(obs["pointgoal"][1])))
    k = min(int(np.searchsorted(BEARING_BINS_DEG, bearing, side="right")), len(BEARING_BINS_DEG) - 1)
    people = info["world"].human_positions
    near = len(people) > 0 and np.linalg.norm(people - info["world"].robot_position, axis=1).min() < 2.0
    return f"goal {BEARING_BINS_DEG[k - 1]}-{BEARING_BINS_DEG[k]} deg", "person within 2 m" if near else "nobody within 2 m"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", default="val", help="episode set name or .json.gz file")
    ap.add_argument("--limit", type=int, default=30, help="first N episodes")
    ap.add_argument("--checkpoint", default=None, help="RL inference weights (default: the shipped ones)")
    args = ap.parse_args()

    episodes = load_episode_set(args.episodes, limit=args.limit)
    env = SocialNavEnv(episodes, seed=0)
    policy = make_policy("rl", checkpoint=args.checkpoint)
    counts: collections.Counter = collections.Counter()
    pairs: collections.Counter = collections.Counter()
    split: dict[str, list[int]] = collections.defaultdict(lambda: [0, 0])
    for k in tqdm(range(len(episodes)), desc="episodes"):
        obs, info = env.reset(options={"episode_index": k})
        policy.reset({"episode": env.world.episode, "config": env.config})
        teacher, explorer = make_policy("teacher", actions="rl"), make_policy("explorer", actions="rl")
        teacher.reset({})
        explorer.reset({})
        told, done = obs, False
        while not done:
            info = env.policy_info(info)
            t, e = teacher.act(told, info), explorer.act(told, info)
            a = policy.act(obs, info)
            counts.update(steps=1, policy_teacher=a == t, policy_explorer=a == e, teacher_explorer=t == e)
            pairs[(a.name, e.name)] += 1
            for key in situation(obs, info):
                split[key][0] += 1
                split[key][1] += a == e
            obs, _, terminated, truncated, info = env.step(a)
            told, done = {**obs, "last_action": int(a)}, terminated or truncated
    n = counts["steps"]
    print(f"{n} steps in {len(episodes)} episodes")
    for key in ("policy_teacher", "policy_explorer", "teacher_explorer"):
        print(f"  agreement {key.replace('_', ' = ')}: {counts[key] / n:.3f}")
    order = [f"goal {lo}-{hi} deg" for lo, hi in zip(BEARING_BINS_DEG, BEARING_BINS_DEG[1:])]
    for key in order + ["nobody within 2 m", "person within 2 m"]:
        if key not in split:
            continue
        steps, agree = split[key]
        print(f"  {key}: {steps / n:.3f} of the steps, policy = explorer on {agree / steps:.3f}")
    print("  commonest (policy, explorer) actions:", ", ".join(f"{p}/{e} {c / n:.3f}" for (p, e), c in pairs.most_common(8)))


if __name__ == "__main__":
    main()
