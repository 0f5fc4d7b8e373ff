"""Parallel, resumable evaluation: one JSON line per episode in ``DIR/episodes.jsonl``.

Episodes run in worker processes (spawned, so torch and numba start clean); each finished
episode is appended as one newline-terminated write and flushed to disk at once, so an
interrupted run resumes by skipping the episode ids already in the file. Only complete lines are
rows: a torn last line (a run killed mid-write) is never read as one and is cut before new rows
are appended. A run resumes only with the settings its folder records (``run_record``) and holds
the folder's lock while it writes. ``--shard i/N`` keeps every N-th episode starting at i, so a
cluster can split a run and ``merge_results`` joins the shards.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from huma.bench import run_record
from huma.sim.config import WorldConfig
from huma.errors import HumaError
from huma.sim.metrics import aggregate
from huma.sim.episodes import Episode

RESULTS_FILE = "episodes.jsonl"


@dataclass(frozen=True)
class PolicySpec:
    """A picklable recipe for a policy: its name and constructor arguments."""

    name: str
    kwargs: dict = field(default_factory=dict)
    label: str | None = None

    @property
    def display(self) -> str:
        return self.label or self.name

    def build(self):
        from huma.policies import make_policy

        return make_policy(self.name, **self.kwargs)


def parse_shard(text: str | None) -> tuple[int, int]:
    if text is None:
        return 0, 1
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise HumaError(f"--shard must look like i/N (e.g. 0/4), got {text!r}") from None
    if not (n >= 1 and 0 <= i < n):
        raise HumaError(f"--shard i/N needs 0 <= i < N, got {text!r}")
    return i, n


def drop_torn_tail(path: Path) -> None:
    """Cut a half-written last line (a run killed mid-write), so appended rows start cleanly."""
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with path.open("r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def read_rows(path: Path) -> list[dict]:
    """Rows of a results file: its complete lines (a torn last line, killed mid-write, is not a row).

    A complete line that is not a JSON object with an ``episode_id`` is a damaged file: a
    one-line ``HumaError`` names it and the line.
    """
    if not path.exists():
        return []
    data = path.read_bytes()
    rows = []
    for number, line in enumerate(data[: data.rfind(b"\n") + 1].splitlines(), start=1):
        try:
            row = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            row = None
        if not isinstance(row, dict) or "episode_id" not in row:
            raise HumaError(f"{path}: line {number} is not a results row (a JSON object with an 'episode_id'); "
                            "remove the line, or start the folder afresh")
        rows.append(row)
    return rows


def _append_line(fd: int, line: bytes) -> None:
    """One row: written whole (looping over short writes) and flushed to disk before the next."""
    view = memoryview(line)
    while view:
        view = view[os.write(fd, view):]
    os.fsync(fd)


_worker = {}


def _init_worker(spec: PolicySpec, episodes: list[Episode], config: WorldConfig, seed: int,
                 out_dir: Path | None = None, traced: frozenset = frozenset()) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # torch, if a policy loads it, starts with one thread
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)
    from huma.sim.env import SocialNavEnv

    _worker["env"] = SocialNavEnv(episodes, config, seed=seed)
    _worker["policy"] = spec.build()
    _worker["trace"] = (out_dir, traced, spec.display)


def _run_index(index: int) -> dict:
    """One episode's row; its trace is written beside the rows when it is one of the traced ids."""
    from huma.bench.traces import driver_recorder, trace_from_world, trace_path
    from huma.sim.env import run_episode

    env, policy = _worker["env"], _worker["policy"]
    out_dir, traced, method = _worker["trace"]
    on_step, drivers = driver_recorder(policy) if env.episodes[index].episode_id in traced else (None, None)
    t = time.perf_counter()
    row = run_episode(env, policy, index, on_step=on_step)
    row["wall_s"] = time.perf_counter() - t
    if on_step is not None:
        trace_from_world(env.world, drivers, method).save(trace_path(out_dir, row["episode_id"]))
    return row


def evaluate(
    spec: PolicySpec,
    episodes: list[Episode],
    config: WorldConfig,
    out_dir: str | Path,
    workers: int = 1,
    seed: int = 0,
    shard: tuple[int, int] = (0, 1),
    progress: bool = True,
    force_new: bool = False,
    options: dict | None = None,
    traced: frozenset = frozenset(),
) -> list[dict]:
    """Run ``episodes`` with ``spec`` and return all rows (old and new) of ``out_dir``.

    The episodes whose ids are in ``traced`` also leave their per-step trace in
    ``out_dir/trajectories`` as they run (``huma.bench.traces``; episodes already in the folder
    are not run again, so they keep the trace they have, if any).
    The folder's ``run.json`` must record the same settings (``options`` adds the caller's own,
    e.g. ``--humans``), else a one-line ``HumaError`` names what differs; ``force_new`` deletes
    the folder's rows and record first. A second writer to the same folder fails at once.
    """
    out_dir = Path(out_dir)
    path = out_dir / RESULTS_FILE
    ids = [e.episode_id for e in episodes]
    if len(set(ids)) != len(ids):
        raise HumaError("episode ids must be unique within a run")
    record = run_record.run_record(spec, episodes, config, seed, options)
    with run_record.locked(out_dir):
        if force_new:
            path.unlink(missing_ok=True)
            (out_dir / run_record.RECORD_FILE).unlink(missing_ok=True)
        drop_torn_tail(path)
        old = read_rows(path)
        run_record.claim(out_dir, record, bool(old), lambda: _could_be_from(spec, old))
        rows = _run(spec, episodes, config, path, {r["episode_id"] for r in old}, workers, seed, shard, progress,
                    frozenset(traced))
    i, n = shard
    wanted = {episodes[k].episode_id for k in range(len(episodes)) if k % n == i}
    return first_per_episode(r for r in rows if r["episode_id"] in wanted)


def _could_be_from(spec: PolicySpec, rows: list[dict]) -> bool:
    """Whether rows without a record may be ``spec``'s.

    An unlabelled run's rows carry its policy name; a labelled one (``huma bench``) lives in a
    folder named by the hash of its recipe, whatever its label.
    """
    return spec.label is not None or all(r.get("method") == spec.name for r in rows)


def first_per_episode(rows) -> list[dict]:
    """The first row of each episode id, in order (a folder doubled by an older huma counts once)."""
    seen, out = set(), []
    for r in rows:
        if r["episode_id"] not in seen:
            seen.add(r["episode_id"])
            out.append(r)
    return out


def _run(spec, episodes, config, path, done, workers, seed, shard, progress, traced) -> list[dict]:
    """Append a row for every episode of the shard not in ``done``; all rows of the file."""
    i, n = shard
    todo = [k for k in range(len(episodes)) if k % n == i and episodes[k].episode_id not in done]
    bar = tqdm(total=len(todo), desc=spec.display, disable=not progress, unit="ep")
    t0 = time.perf_counter()
    steps = 0
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:

        def write(row):
            nonlocal steps
            row["method"] = spec.display
            _append_line(fd, (json.dumps(row) + "\n").encode())
            steps += row["steps"]
            bar.update(1)
            bar.set_postfix(steps_s=f"{steps / max(time.perf_counter() - t0, 1e-9):.0f}")

        if workers > 1 and len(todo) > 1:
            ctx = mp.get_context("spawn")
            with ctx.Pool(workers, initializer=_init_worker, initargs=(spec, episodes, config, seed, path.parent, traced)) as pool:
                for row in pool.imap_unordered(_run_index, todo):
                    write(row)
                # let the workers exit on their own, so their finalizers run; the context
                # manager alone terminates them and leaks their semaphores
                pool.close()
                pool.join()
        elif todo:  # a finished run is only read back: building its policy would cost seconds
            _init_worker(spec, episodes, config, seed, path.parent, traced)
            for k in todo:
                write(_run_index(k))
    finally:
        os.close(fd)
    bar.close()
    return read_rows(path)


def summarize(rows: list[dict]) -> dict:
    """SR, SPL, PSC, H-Coll (%), the RoboSense score, steps/s and the hybrid's counters when present."""
    out = aggregate(rows)
    if rows:
        wall = sum(r.get("wall_s", 0.0) for r in rows)
        out["steps/s"] = sum(r["steps"] for r in rows) / wall if wall > 0 else float("nan")
        for key in ("vlm_calls", "vlm_step_share", "vlm_ms_per_call", "vlm_fallbacks"):
            vals = [r[key] for r in rows if r.get(key) is not None]
            if vals:
                out[key] = sum(vals) if key in ("vlm_calls", "vlm_fallbacks") else sum(vals) / len(vals)
    return out


def merge_results(shard_dirs: list[Path], out_dir: Path) -> Path:
    """Join shard result files into one, keeping the first row of each episode id.

    The shards must record equal settings; their record goes with the joined rows.
    """
    records = [r for r in map(run_record.read_record, shard_dirs) if r is not None]
    if any(r != records[0] for r in records):
        raise HumaError(f"{', '.join(map(str, shard_dirs))}: the shards were run with different settings")
    rows = first_per_episode(r for d in shard_dirs for r in read_rows(Path(d) / RESULTS_FILE))
    path = out_dir / RESULTS_FILE
    with run_record.locked(out_dir):
        run_record.write_atomic(path, "".join(json.dumps(r) + "\n" for r in rows))
        if records:
            run_record.write_record(out_dir, records[0])
    return path
