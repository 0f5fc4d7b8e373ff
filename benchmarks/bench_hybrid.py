"""What the hybrid costs per step, and what the benchmark costs against its budget.

1. Per-step overhead of the HUMA wrapper (PSC_W switch + plan queue + counters) around a fast
   policy: steps/s of ``astar`` alone against ``huma`` with ``astar`` as fast policy and a
   reasoner that is never asked (θ tiny), on the same episodes. The ratio should be ≈ 1.
2. Wall time of ``huma bench --quick`` (budget 5 min) in a temporary folder.

Run:  python3 benchmarks/bench_hybrid.py [--episodes smoke] [--no-quick]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time

from huma.sim.sets import load_episode_set
from huma.policies import make_policy
from huma.sim.env import SocialNavEnv, run_episode


def steps_per_second(policy, episodes) -> float:
    env = SocialNavEnv(episodes)
    for k in range(len(episodes)):  # warm-up: numba compilation, scenes and geodesic fields
        run_episode(env, policy, k)
    t, steps = time.perf_counter(), 0
    for k in range(len(episodes)):
        steps += run_episode(env, policy, k)["steps"]
    return steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", default="smoke")
    ap.add_argument("--no-quick", action="store_true")
    args = ap.parse_args()
    episodes = load_episode_set(args.episodes)
    alone = steps_per_second(make_policy("astar"), episodes)
    wrapped = steps_per_second(make_policy("huma", fast_policy="astar", reasoner="teacher", theta=1e-6), episodes)
    print(f"astar alone            {alone:8.0f} steps/s")
    print(f"huma(astar), no calls  {wrapped:8.0f} steps/s   ratio {wrapped / alone:.2f}")
    if not args.no_quick:
        with tempfile.TemporaryDirectory() as out:
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "huma.cli", "bench", "--quick", "--fast-policy", "astar",
                            "--reasoner", "teacher", "--workers", "2", "--out", out],
                           check=True, stdout=subprocess.DEVNULL)
            wall = time.perf_counter() - t
        print(f"huma bench --quick     {wall:8.1f} s      {wall / 300:.2f} of the 5-min budget")


if __name__ == "__main__":
    main()
