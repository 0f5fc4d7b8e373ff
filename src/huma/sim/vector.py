"""An in-process batch of N worlds for training and evaluation, with auto-reset.

Observations come back stacked (``depth`` (N, H, W, 1), ``pointgoal`` (N, 2),
``closest_human`` (N, 1)); a finished world starts its next episode at once and reports the
finished episode's metrics in ``infos[i]["episode"]``.
"""

from __future__ import annotations

import os

import numpy as np

from huma.sim.config import WorldConfig
from huma.sim.env import SocialNavEnv, observation_space
from huma.sim.episodes import Episode


def stack(observations: list[dict], out: dict | None = None, rows=None) -> dict:
    """Stack per-env observations; with ``out``, write them into ``out[k][rows]`` instead."""
    if out is None:
        return {k: np.stack([o[k] for o in observations]) for k in observations[0]}
    for k, target in out.items():
        for row, o in zip(rows, observations):
            target[row] = o[k]
    return out


class BatchedEnv:
    """N ``SocialNavEnv`` copies; env i starts at episode i and strides by N over the list.

    ``privileged_state``: each returned info also holds ``"world"`` (``SocialNavEnv.policy_info``),
    for experts that act on it.

    ``first_episodes`` and ``stride`` make the batch one slice of a larger one (its envs start
    at those episodes and stride by the larger batch's size), as ``ProcessBatchedEnv`` needs.
    """

    def __init__(self, num_envs: int, episodes: list[Episode], config: WorldConfig | None = None, seed: int = 0,
                 privileged_state: bool = False, first_episodes: list[int] | None = None, stride: int | None = None):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.num_envs = num_envs
        self.episodes = episodes
        self.envs = [SocialNavEnv(episodes, config, seed=seed) for _ in range(num_envs)]
        self.privileged_state = privileged_state
        self.cursor = list(range(num_envs)) if first_episodes is None else list(first_episodes)
        self.stride = num_envs if stride is None else stride
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space

    def _reset_one(self, i: int):
        obs, info = self.envs[i].reset(options={"episode_index": self.cursor[i]})
        self.cursor[i] += self.stride
        return obs, info

    def _returned_info(self, i: int, info: dict) -> dict:
        return self.envs[i].policy_info(info) if self.privileged_state else info

    def reset(self, out: dict | None = None, rows=None):
        pairs = [self._reset_one(i) for i in range(self.num_envs)]
        return stack([p[0] for p in pairs], out, rows), [self._returned_info(i, p[1]) for i, p in enumerate(pairs)]

    def step(self, actions, out: dict | None = None, rows=None):
        """Step every env; ``out``/``rows``: write observations into those arrays (shared memory)."""
        obs_list, rewards, dones, infos = [], np.zeros(self.num_envs, np.float32), np.zeros(self.num_envs, bool), []
        for i, env in enumerate(self.envs):
            obs, r, term, trunc, info = env.step(int(actions[i]))
            rewards[i] = r
            if term or trunc:
                dones[i] = True
                finished = info
                obs, info = self._reset_one(i)
                info["episode"] = finished["episode"]
                info["terminal_truncated"] = bool(trunc)
            obs_list.append(obs)
            infos.append(self._returned_info(i, info))
        return stack(obs_list, out, rows), rewards, dones, infos


def _slice_env(episodes, config, seed, offset, workers, total, privileged_state) -> BatchedEnv:
    """The envs offset, offset + W, ... of a ``total``-env batch, as their own ``BatchedEnv``."""
    ids = list(range(offset, total, workers))
    return BatchedEnv(len(ids), episodes, config, seed=seed, privileged_state=privileged_state,
                      first_episodes=ids, stride=total)


def _pin_to_core(index: int) -> None:
    """Bind this process to one allowed core (Linux); a process that migrates loses its caches."""
    if hasattr(os, "sched_getaffinity"):
        cores = sorted(os.sched_getaffinity(0))
        try:
            os.sched_setaffinity(0, {cores[index % len(cores)]})
        except OSError:  # a sandbox that forbids it: run unpinned
            pass


def _worker_loop(conn, episodes, config, seed, offset, workers, total, privileged_state, shared_spec):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _pin_to_core(offset)
    env = _slice_env(episodes, config, seed, offset, workers, total, privileged_state)
    rows = range(offset, total, workers)
    shared = {k: np.asarray(np.memmap(path, dtype=dtype, mode="r+", shape=shape))
              for k, (path, shape, dtype) in shared_spec.items()}
    while True:
        cmd, data = conn.recv()
        if cmd == "close":
            conn.close()
            return
        if cmd == "reset":
            _, *rest = env.reset(shared, rows)
        else:
            _, *rest = env.step(data, shared, rows)
        conn.send(rest)  # rewards, dones and infos; the observations are already in shared memory


class ProcessBatchedEnv:
    """``BatchedEnv`` split over ``workers`` cores: the same interface and the same data.

    Slice w holds envs w, w + W, w + 2W, ... The calling process steps slice 0 itself while
    W − 1 worker processes step the others, so no core waits idle for the results. Workers
    write their observations straight into shared-memory arrays (one per observation key), so
    only actions, rewards, dones and infos cross the pipes. Each call returns fresh arrays.
    """

    def __init__(self, num_envs: int, episodes: list[Episode], config: WorldConfig | None = None, seed: int = 0,
                 workers: int = 2, privileged_state: bool = False):
        import multiprocessing as mp
        import tempfile

        if not 1 <= workers <= num_envs:
            raise ValueError(f"workers must be in 1..num_envs ({num_envs}), got {workers}")
        self.num_envs, self.workers = num_envs, workers
        self.procs, self.pipes = [], []
        self.slices = [list(range(w, num_envs, workers)) for w in range(workers)]
        self._dir = tempfile.mkdtemp(prefix="huma-obs-", dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
        spec, self.shared = {}, {}
        for k, box in observation_space(config or WorldConfig()).spaces.items():
            path, shape = os.path.join(self._dir, k), (num_envs,) + box.shape
            self.shared[k] = np.asarray(np.memmap(path, dtype=box.dtype, mode="w+", shape=shape))
            spec[k] = (path, shape, box.dtype.str)
        ctx = mp.get_context("spawn")
        for w in range(1, workers):
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker_loop, daemon=True,
                            args=(child, episodes, config, seed, w, workers, num_envs, privileged_state, spec))
            p.start()
            self.pipes.append(parent)
            self.procs.append(p)
        self.local = _slice_env(episodes, config, seed, 0, workers, num_envs, privileged_state)

    def _run(self, cmd: str, actions=None):
        for w, (pipe, idx) in enumerate(zip(self.pipes, self.slices[1:]), start=1):
            try:
                pipe.send((cmd, None if actions is None else actions[idx]))
            except OSError as exc:  # BrokenPipeError, ConnectionResetError
                raise self._died(w) from exc
        rows = self.slices[0]
        if actions is None:
            _, *local = self.local.reset(self.shared, rows)
        else:
            _, *local = self.local.step(actions[rows], self.shared, rows)
        parts = [local]
        for w, pipe in enumerate(self.pipes, start=1):
            try:
                parts.append(pipe.recv())
            except (EOFError, OSError) as exc:
                raise self._died(w) from exc
        infos = [None] * self.num_envs
        for idx, part in zip(self.slices, parts):
            for j, i in enumerate(idx):
                infos[i] = part[-1][j]
        return {k: v.copy() for k, v in self.shared.items()}, parts, infos

    def _died(self, w: int) -> RuntimeError:
        proc = self.procs[w - 1]
        proc.join(timeout=1)
        return RuntimeError(f"ProcessBatchedEnv worker {w} died (exit code {proc.exitcode})")

    def reset(self):
        obs, _, infos = self._run("reset")
        return obs, infos

    def step(self, actions):
        obs, parts, infos = self._run("step", np.asarray(actions))
        rewards = np.empty(self.num_envs, np.float32)
        dones = np.empty(self.num_envs, bool)
        for idx, (r, d, _) in zip(self.slices, parts):
            rewards[idx] = r
            dones[idx] = d
        return obs, rewards, dones, infos

    def close(self) -> None:
        import shutil

        for pipe, proc in zip(self.pipes, self.procs):
            try:
                pipe.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
            proc.join(timeout=5)
        self.procs, self.pipes, self.shared = [], [], {}
        shutil.rmtree(self._dir, ignore_errors=True)

    def __del__(self):
        if getattr(self, "_dir", None) and os.path.isdir(self._dir):
            self.close()
