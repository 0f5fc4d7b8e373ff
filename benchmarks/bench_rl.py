"""RL speed: end-to-end training throughput and batch-1 inference latency.

    python3 benchmarks/bench_rl.py                       # all measurements, CPU
    python3 benchmarks/bench_rl.py --only latency
    python3 benchmarks/bench_rl.py --only latency --configs small small-route
    python3 benchmarks/bench_rl.py --device cuda --only train --configs falcon

Targets (docs/rl.md): ``small`` training >= 1,000 env-steps/s end to end (simulation, inference and
learning) on the 2-core machine; ``small`` batch-1 CPU inference <= 2 ms per step. ``falcon``
throughput is reported for scale (Falcon's 15 M steps in ~2 days on 4 GPUs is ~90 steps/s).

"train" runs real PPO updates (Falcon hyper-parameters, 128-step rollouts) against huma's
simulator on the built-in ``train`` episodes; "learner" replaces the simulator with the trivial
toy env, to separate the learner's cost from the simulator's. The first update (numba JIT,
scene loading) is not timed. "ddppo" launches the real DD-PPO command on ``--ranks`` local
processes (one torch thread each, every core busy) and reads the rate each update logged:

    python3 benchmarks/bench_rl.py --only ddppo --ranks 2 --updates 10
    python3 benchmarks/bench_rl.py --only ddppo --ranks 2 --updates 10 --configs small small-route
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np
import torch

from huma.rl.net import NET_CONFIGS, PointNavNet
from huma.rl.policy import RLPolicy
from huma.rl.train import TrainConfig, Trainer, with_overrides


def bench_train(config: str, num_envs: int, updates: int, device: str, env_kind: str, num_steps: int) -> float:
    """PPO updates from the shipped weights for ``small`` (random weights for ``falcon``).

    A random policy calls STOP on a quarter of its steps, so its episodes last about four steps
    and the measurement would time episode resets (new geodesic fields and human paths) rather
    than training; the shipped policy's episodes are as long as in a real run.
    """
    from huma.rl.policy import default_checkpoint_path

    init = str(default_checkpoint_path()) if config == "small" and default_checkpoint_path().is_file() else None
    cfg = with_overrides(TrainConfig(net=config, num_envs=num_envs, total_steps=10**12, checkpoint_interval=10**6,
                                     init_from=init), ppo_num_steps=num_steps)
    if env_kind == "sim":
        from huma.rl.simenv import make_sim_envs

        envs, _ = make_sim_envs("train", num_envs, seed=0)
    else:
        from huma.rl.toyenv import ToyGoalEnv

        envs = ToyGoalEnv(num_envs, 128 if config == "small" else 256, seed=0)
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = Trainer(cfg, envs, run_dir, device=device, progress=False)
        trainer.train_update()  # warm-up: JIT, scene caches
        t0, s0 = time.perf_counter(), trainer.env_steps
        collect = learn = 0.0
        for _ in range(updates):
            row = trainer.train_update()
            collect += row["collect_s"]
            learn += row["learn_s"]
        rate = (trainer.env_steps - s0) / (time.perf_counter() - t0)
    print(f"train  {config:6} {env_kind:7} envs={num_envs:3} device={device:5} {rate:8.1f} env-steps/s "
          f"(collect {collect:.1f} s, learn {learn:.1f} s over {updates} updates)")
    return rate


def bench_ddppo(ranks: int, num_envs: int, updates: int, config: str = "small") -> float:
    """``torchrun --nproc_per_node RANKS -m huma.cli train rl`` from the shipped weights of
    ``config`` (``small`` or ``small-route``, whose envs also compute the route), as a user runs
    it; the rate is the median over the updates after the first (JIT, scene loading)."""
    import csv
    import subprocess
    import sys

    from huma.rl.policy import checkpoint_path

    with tempfile.TemporaryDirectory() as run_dir:
        cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", str(ranks), "--master_port", "29517",
               "-m", "huma.cli", "train", "rl", "--config", config, "--env", "sim", "--episodes", "train",
               "--num-envs", str(num_envs), "--seed", "0", "--run-dir", run_dir, "--threads", "1", "--no-progress",
               "--init-from", str(checkpoint_path(config)), "--checkpoint-interval", str(10**6),
               "--total-steps", str((updates + 1) * ranks * num_envs * 128)]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env={**os.environ, "OMP_NUM_THREADS": "1"})
        with open(os.path.join(run_dir, "metrics.csv")) as f:
            rates = [float(row["steps_per_s"]) for row in csv.DictReader(f)][1:]
    rate = float(np.median(rates))
    print(f"ddppo  {config:6} sim     envs={num_envs:3}x{ranks} ranks  {rate:8.1f} env-steps/s median over {len(rates)} "
          f"updates (range {min(rates):.0f}-{max(rates):.0f})")
    return rate


def bench_latency(config: str, device: str, steps: int = 300) -> float:
    """One ``act`` at batch 1; a route network's step includes computing its route on the known
    map (``huma.sim.route.route_from_field``, a smoke episode's scene) from a moving pose."""
    net = PointNavNet(NET_CONFIGS[config])
    policy = RLPolicy(net, deterministic=True, device=device)
    side = 128 if config.startswith("small") else 256
    rng = np.random.default_rng(0)
    obs = {"depth": rng.random((side, side, 1), dtype=np.float32), "pointgoal": np.array([3.0, 0.2], np.float32)}
    route = None
    if net.cfg.goal_sensor == "route":
        from huma.sim.route import route_from_field
        from huma.sim.scenes import load_episode_scene
        from huma.sim.sets import load_episode_set

        episode = load_episode_set("smoke")[0]
        scene, goal = load_episode_scene(episode), np.asarray(episode.goal_position)
        field, start = scene.geodesic_field(goal), np.asarray(episode.start_position)

        def route(k: int) -> np.ndarray:
            position = start + 0.01 * (k % 50) * (goal - start)  # along the straight line towards the goal
            return route_from_field(field, goal, position, 0.1 * k)[0]
    for k in range(20):
        if route is not None:
            obs["route"] = route(k)
        policy.act(obs, {})
    times = []
    for k in range(steps):
        t = time.perf_counter()
        if route is not None:
            obs["route"] = route(k)
        policy.act(obs, {})
        times.append(time.perf_counter() - t)
    ms = 1e3 * float(np.median(times))
    print(f"latency {config:6} batch 1 device={device:5} median {ms:.2f} ms/step, "
          f"p90 {1e3 * float(np.percentile(times, 90)):.2f} ms ({side}x{side} depth)")
    return ms


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", choices=("train", "ddppo", "learner", "latency"), action="append")
    p.add_argument("--configs", nargs="+", default=["small", "falcon"])
    p.add_argument("--device", default="cpu")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--updates", type=int, default=3)
    p.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest on a loaded machine)")
    p.add_argument("--ranks", type=int, default=2, help="DD-PPO processes for --only ddppo (one per core)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f}")
    only = set(args.only or ("train", "ddppo", "learner", "latency"))
    for config in args.configs:
        small = config == "small"
        if "latency" in only:
            rate = bench_latency(config, args.device)
            if config.startswith("small"):
                print(f"  target <= 2 ms: {'met' if rate <= 2.0 else 'NOT met'}")
        if "learner" in only:
            bench_train(config, args.num_envs, args.updates if small else 1, args.device, "toy", 128 if small else 16)
        if "train" in only:
            rate = bench_train(config, args.num_envs, args.updates if small else 1, args.device, "sim",
                               128 if small else 16)
            if small:
                _report_training_target(rate)
        if "ddppo" in only and config.startswith("small"):
            _report_training_target(bench_ddppo(args.ranks, args.num_envs, args.updates, config))


def _report_training_target(rate: float) -> None:
    print(f"  target >= 1,000 env-steps/s: {'met' if rate >= 1000 else 'NOT met'} ({rate / 1000:.2f}x)")


if __name__ == "__main__":
    main()
