"""Replay policies on the episodes that two eval runs both completed and count what each did.

A student whose SPL is far under A*'s on the episodes both finish either takes a longer route
(more FORWARD steps) or dithers on the spot (turns, and LEFT straight after RIGHT or back). The
first is a navigation gap, the second an argmax cycle; the two call for different fixes.
Results and the command: docs/rl-experiments.md, "Is the 128-unit LSTM too small?".

    python experiments/action_mix.py --run-a DIR_A --run-b DIR_B --episodes SET \
        --policy rl:WEIGHTS --policy astar --policy teacher
"""

from __future__ import annotations

import argparse
from multiprocessing import Pool

import numpy as np

from huma.actions import Action
from huma.bench.compare import pair_rows, read_run
from huma.bench.runner import PolicySpec
from huma.bench.sets import load_episode_set
from huma.config import make_world_config
from huma.sim.env import SocialNavEnv, run_episode

TURNS = (int(Action.LEFT), int(Action.RIGHT))
_worker: dict = {}


def _start(policy: str, episodes: str) -> None:
    import torch

    torch.set_num_threads(1)
    name, _, weights = policy.partition(":")
    _worker["env"] = SocialNavEnv(load_episode_set(episodes), make_world_config(), seed=0)
    _worker["policy"] = PolicySpec(name, {"checkpoint": weights} if weights else {}).build()


def count_actions(index: int) -> dict:
    """One episode's FORWARD steps, turns and direct turn reversals."""
    actions: list[int] = []
    row = run_episode(_worker["env"], _worker["policy"], index,
                      on_step=lambda env, obs, info, action: actions.append(int(action)))
    reversals = sum(1 for x, y in zip(actions, actions[1:]) if x in TURNS and y in TURNS and x != y)
    return {"success": bool(row["success"]), "steps": len(actions), "forward": actions.count(int(Action.FORWARD)),
            "turns": sum(a in TURNS for a in actions), "reversals": reversals}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run-a", required=True, help="a 'huma eval --out' folder")
    p.add_argument("--run-b", required=True, help="another, of the same episode set")
    p.add_argument("--episodes", required=True, help="the episode set both runs used")
    p.add_argument("--policy", action="append", required=True, help="NAME or rl:WEIGHTS (repeatable)")
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args()
    index = {e.episode_id: i for i, e in enumerate(load_episode_set(a.episodes))}
    pa, pb = pair_rows(read_run(a.run_a), read_run(a.run_b))
    todo = [index[ra["episode_id"]] for ra, rb in zip(pa, pb) if ra["success"] and rb["success"]]
    print(f"{len(todo)} episodes both runs completed; per episode:")
    print("| policy | completed on replay | steps | FORWARD | turns | LEFT-RIGHT reversals |")
    print("|---|---:|---:|---:|---:|---:|")
    for policy in a.policy:
        with Pool(a.workers, initializer=_start, initargs=(policy, a.episodes)) as pool:
            out = pool.map(count_actions, todo, chunksize=4)
        def mean(k):
            return float(np.mean([o[k] for o in out]))
        print(f"| {policy} | {sum(o['success'] for o in out)} | {mean('steps'):.1f} | {mean('forward'):.1f} | "
              f"{mean('turns'):.1f} | {mean('reversals'):.2f} |")


if __name__ == "__main__":
    main()
