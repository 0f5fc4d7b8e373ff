"""Simulator speed: full env step, depth render, batched stepping and reset.

Run: ``OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python benchmarks/bench_sim.py``.
Single-core rates are per second of this process's CPU time (``time.process_time``), so they
stay meaningful on a shared, loaded machine; the batched rate is wall-clock over both cores.
Targets (docs/simulator.md): env step >= 3,000 steps/s/core (128x128 depth, 6 falcon humans, metrics on),
>= 6,000 steps/s batched over 2 cores, depth render >= 10,000 frames/s/core, reset <= 50 ms.
Building scale (issue 34): a new episode on a 2000^2-cell map resets in <= 100 ms (median of 20),
a map's first load takes <= 2 s and <= 0.5 s from the grid cache; a step with 50 humans costs at
most 3x a step with 6. ``--scale`` prints those tables (reset and load against map size, step
cost against crowd size) and writes ``reset_vs_map_size.png``. ``--memory [CELLS]`` runs one
``huma eval --policy astar`` worker on a CELLS-square building (default 4000) in its own process and
prints its peak memory (target: 2 GB).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from huma.sim.config import WorldConfig
from huma.sim.episodes import Episode
from huma.sim.generate import EpisodeGenerator, GeneratorConfig
from huma.sim.render import DepthCamera, render_depth, render_depth_batch
from huma.sim.scenes import load_scene
from huma.sim.world import World

SCENE_ID = "procgen:home:100000"


def episodes_with_six(scene, n=8) -> list[Episode]:
    gen = EpisodeGenerator(scene, SCENE_ID, GeneratorConfig(human_count=6))
    rng = np.random.default_rng(0)
    return [gen.episode(rng, str(k)) for k in range(n)]


def bench_step(scene, episodes, seconds=4.0) -> float:
    rng = np.random.default_rng(0)
    steps, spent, k = 0, 0.0, 0
    while spent < seconds:
        w = World(scene, episodes[k % len(episodes)], WorldConfig(), seed=k)
        k += 1
        t = time.process_time()
        while not w.done:
            w.step(int(rng.choice([1, 1, 1, 2, 3])))
            w.observe()
            w.privileged()
            steps += 1
        spent += time.process_time() - t
    return steps / spent


def bench_summary(scene, episodes, steps=300, repeats=50) -> float:
    """Milliseconds of CPU for one episode's metrics row after at most ``steps`` steps (the social metrics
    are computed from the trajectory then, once per episode)."""
    w = World(scene, episodes[0], WorldConfig(max_steps=steps), seed=0)
    rng = np.random.default_rng(0)
    while not w.done:
        w.step(int(rng.choice([1, 1, 1, 2, 3])))
    t = time.process_time()
    for _ in range(repeats):
        w.metrics.summary()
    return (time.process_time() - t) / repeats * 1000


def bench_render(scene, seconds=2.0) -> tuple[float, float]:
    cam = DepthCamera()
    humans = np.array([[2.0, 2.0], [3.0, 1.0], [4.0, 4.0], [1.0, 3.0], [5.0, 2.0], [2.5, 3.5]])
    p = scene.sample_navigable(np.random.default_rng(1))
    n, t = 0, time.process_time()
    while time.process_time() - t < seconds:
        render_depth(scene, cam, p[0], p[1], 0.01 * n, humans)
        n += 1
    single = n / (time.process_time() - t)
    poses = np.tile([p[0], p[1], 0.0], (32, 1))
    clock = time.perf_counter  # wall clock: prange uses both cores
    poses[:, 2] = np.linspace(-3, 3, 32)
    hb = np.repeat(humans[None], 32, axis=0)
    counts = np.full(32, 6)
    render_depth_batch(scene, cam, poses, hb, counts)
    n, t = 0, clock()
    while clock() - t < seconds:
        render_depth_batch(scene, cam, poses, hb, counts)
        n += 32
    return single, n / (clock() - t)


def bench_batched(episodes, workers: int = 2, num_envs: int = 16, steps: int = 1500) -> float:
    """Wall-clock env-steps/s of ``ProcessBatchedEnv`` (one worker process per core)."""
    from huma.sim.vector import ProcessBatchedEnv

    env = ProcessBatchedEnv(num_envs, episodes, WorldConfig(), workers=workers)
    rng = np.random.default_rng(0)
    try:
        env.reset()
        for _ in range(20):  # warm-up (JIT in the workers)
            env.step(rng.choice([1, 1, 1, 2, 3], size=num_envs))
        t = time.perf_counter()
        for _ in range(steps):
            env.step(rng.choice([1, 1, 1, 2, 3], size=num_envs))
        return steps * num_envs / (time.perf_counter() - t)
    finally:
        env.close()


def bench_reset(scene, episodes, cached_paths: bool) -> float:
    """Median ms of a reset; ``cached_paths=False`` plans every human path again (a new episode)."""
    if cached_paths:
        for k, ep in enumerate(episodes):
            World(scene, ep, WorldConfig(), seed=k)
    times = []
    for k, ep in enumerate(episodes):
        if not cached_paths:
            scene._paths.clear()
        t = time.process_time()
        World(scene, ep, WorldConfig(), seed=k).observe()
        times.append(time.process_time() - t)
    return float(np.median(times[1:])) * 1000


def building_scene(cells: int, tile_id: str = "procgen:office:100000"):
    """A ``cells`` x ``cells`` map at 5 cm: a procedural office tiled, with 1.5 m corridors through
    each tile's middle row and column joining the copies into one navigable building."""
    from huma.sim.scene import Scene

    tile = load_scene(tile_id).height
    reps = int(np.ceil(cells / min(tile.shape)))
    height = np.tile(tile, (reps, reps))[:cells, :cells].copy()
    half_width = 15
    for k in range(reps):
        for axis, size in ((0, tile.shape[0]), (1, tile.shape[1])):
            c = k * size + size // 2
            index = [slice(None), slice(None)]
            index[axis] = slice(max(c - half_width, 1), c + half_width)
            height[tuple(index)] = 0.0
    height[[0, -1], :] = height[:, [0, -1]] = 2.6
    return Scene(height=height, resolution=0.05, origin=(0.0, 0.0), name=f"building{cells}")


def load_time(path: Path) -> float:
    """CPU seconds to load a map and derive its grids (from the grid cache when it has them)."""
    load_scene.cache_clear()
    t = time.process_time()
    scene = load_scene(str(path))
    scene.navigable, scene.human_navigable, scene.free_skip
    return time.process_time() - t


def bench_scale_reset(cells: int, folder: Path, episodes: int = 20) -> dict:
    """First load, cached load and new-episode reset (median, ms), in CPU time, on a ``cells``-square building."""
    from huma.sim.mapio import write_ros_map

    path = write_ros_map(building_scene(cells), folder / f"building{cells}.yaml")
    first, cached = (load_time(path) for _ in range(2))
    scene = load_scene(str(path))
    gen = EpisodeGenerator(scene, str(path), GeneratorConfig(human_count=6))
    rng = np.random.default_rng(0)
    eps = [gen.episode(rng, str(k)) for k in range(episodes + 1)]
    scene._goal_fields.clear()
    scene._paths.clear()
    times = []
    for k, ep in enumerate(eps):
        t = time.process_time()
        World(scene, ep, WorldConfig(), seed=k).observe()
        times.append(time.process_time() - t)
    return {"cells": cells, "first_load_s": first, "cached_load_s": cached,
            "reset_ms": float(np.median(times[1:])) * 1000}


def bench_crowd_size(scene, counts=(0, 6, 20, 50), model: str = "falcon", steps: int = 300) -> dict:
    """CPU ms per env step (step + observe + privileged) against the number of humans, after 20
    untimed steps. The robot turns in place, so what it costs by itself (rays down long corridors, its
    goal field growing as it wanders) is the same for every crowd; an episode that ends (a person walks
    into the robot) restarts, untimed."""
    from dataclasses import replace

    out = {}
    for count in counts:
        gen = EpisodeGenerator(scene, "bench", GeneratorConfig(human_count=count, max_humans=count,
                                                               min_human_separation=0.8, min_robot_separation=1.5))
        ep = gen.episode(np.random.default_rng(count), "crowd")
        config = replace(WorldConfig(), crowd=replace(WorldConfig().crowd, model=model), max_steps=10**6)
        w = World(scene, ep, config)
        rng = np.random.default_rng(0)
        spent, t = 0.0, None
        for k in range(20 + steps):
            if k == 20:
                t = time.process_time()
            if w.done:  # the clock stops over the reset (CPU clocks tick coarsely, so time whole runs)
                spent += time.process_time() - t if t is not None else 0.0
                w.reset()
                t = time.process_time() if t is not None else None
            w.step(int(rng.choice([2, 3])))
            w.observe()
            w.privileged()
        out[len(ep.humans)] = (spent + time.process_time() - t) / steps * 1000
    return out


def main_scale(sizes=(200, 1000, 2000, 4000)) -> None:
    import resource

    """The building-scale tables, with a procedural-layout reset measured in the same run."""
    scene = load_scene(SCENE_ID)
    episodes = episodes_with_six(scene, n=21)
    bench_step(scene, episodes, seconds=0.5)  # JIT warm-up
    procedural_ms = bench_reset(scene, episodes, cached_paths=False)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["HUMA_GRID_CACHE"] = str(Path(tmp) / "grids")
        for cells in sizes:
            rows.append(bench_scale_reset(cells, Path(tmp)))
            print(f"  measured {cells}^2", file=sys.stderr)
    print(f"procedural layout reset (median, CPU time): {procedural_ms:7.1f} ms")
    print("cells      first load s  cached load s  reset ms (median of 20 new episodes; all CPU time)")
    for r in rows:
        print(f"{r['cells']:>5}^2  {r['first_load_s']:12.2f}  {r['cached_load_s']:13.2f}  {r['reset_ms']:9.1f}")
    big = next((r for r in rows if r["cells"] == 2000), None)
    if big:
        print(f"2000^2 reset: target <= 100 ms, ratio {100 / big['reset_ms']:.2f}; first load target <= 2 s, "
              f"ratio {2 / big['first_load_s']:.2f}; cached load target <= 0.5 s, ratio {0.5 / big['cached_load_s']:.2f}")
    print(f"peak memory of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20:.2f} GB")
    for model in ("falcon", "orca", "static"):
        costs = bench_crowd_size(building_scene(1000), model=model)
        line = "  ".join(f"{k} humans {v:6.2f} ms" for k, v in costs.items())
        ks = sorted(costs)
        print(f"step cost, {model}: {line}   50/6 ratio {costs[ks[-1]] / costs[ks[1]]:.2f} (target <= 3)")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(4, 3))
        ax.loglog([r["cells"] ** 2 for r in rows], [r["reset_ms"] for r in rows], "o-")
        ax.set_xlabel("map cells")
        ax.set_ylabel("reset ms (median)")
        fig.tight_layout()
        fig.savefig("reset_vs_map_size.png", dpi=100)
    except ImportError:
        pass


def main_memory(cells: int = 4000, episodes: int = 5, target_gb: float = 2.0) -> None:
    """Peak memory of one ``huma eval --policy astar`` worker on a ``cells``-square building: the map
    and its episodes are made here, the worker runs in its own process (target: 2 GB at 4000^2)."""
    import resource
    import subprocess

    from huma.sim.episodes import save_episodes
    from huma.sim.mapio import write_ros_map

    with tempfile.TemporaryDirectory() as tmp:
        path = write_ros_map(building_scene(cells), Path(tmp) / f"building{cells}.yaml")
        scene = load_scene(str(path))
        gen = EpisodeGenerator(scene, str(path), GeneratorConfig(human_count=6))
        rng = np.random.default_rng(0)
        save_episodes([gen.episode(rng, str(k)) for k in range(episodes)], Path(tmp) / "episodes.json.gz")
        del scene, gen
        load_scene.cache_clear()
        env = {**os.environ, "HUMA_GRID_CACHE": str(Path(tmp) / "grids")}
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "huma.cli", "eval", "--policy", "astar", "--episodes",
                        str(Path(tmp) / "episodes.json.gz"), "--out", str(Path(tmp) / "run"), "--workers", "1"],
                       check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2**20
    print(f"{cells}^2 map, {episodes} episodes of huma eval --policy astar in one worker: peak memory "
          f"{peak:.2f} GB (target <= {target_gb:g} GB, ratio {target_gb / peak:.2f}), {wall:.0f} s wall")


def main() -> None:
    scene = load_scene(SCENE_ID)
    episodes = episodes_with_six(scene)
    bench_step(scene, episodes, seconds=0.5)  # JIT warm-up
    reset_ms = bench_reset(scene, episodes, cached_paths=False)
    repeat_ms = bench_reset(scene, episodes, cached_paths=True)
    step_rate = bench_step(scene, episodes)
    summary_ms = bench_summary(scene, episodes)
    single, batch = bench_render(scene)
    batched = bench_batched(episodes)
    print(f"env step (128x128 depth, 6 falcon humans, metrics): {step_rate:8.0f} steps/s   target 3000  ratio {step_rate / 3000:.2f}")
    print(f"env step batched, 16 envs over 2 processes (wall):{batched:8.0f} steps/s   target 6000  ratio {batched / 6000:.2f}")
    print(f"depth render, one frame per call:                   {single:8.0f} frames/s  target 10000 ratio {single / 10000:.2f}")
    print(f"depth render, batch of 32 (prange, wall clock):     {batch:8.0f} frames/s")
    print(f"reset (median, new episode, scene loaded):          {reset_ms:8.1f} ms        target <= 50")
    print(f"reset (median, repeated episode, paths cached):     {repeat_ms:8.1f} ms")
    print(f"episode row with social metrics (<= 300 steps):     {summary_ms:8.2f} ms")


if __name__ == "__main__":
    if "--scale" in sys.argv:
        main_scale(tuple(int(a) for a in sys.argv[sys.argv.index("--scale") + 1:]) or (200, 1000, 2000, 4000))
    elif "--memory" in sys.argv:
        main_memory(*(int(a) for a in sys.argv[sys.argv.index("--memory") + 1:][:1]))
    else:
        main()
