"""Paired comparison of two evaluation runs on the same episodes, with bootstrap intervals.

On 300 episodes SR has a standard error of about 3 points and PSC, a per-episode ratio, of
about 0.6 (the stop-fixed average on val), so whether one policy "beats" another by a point is a
statistical question. Both runs share their episodes, so the right interval is the paired one:
resample episodes with replacement and take the mean of the per-episode differences (run A
minus run B) each time. Episode difficulty then cancels, and the interval is narrower than the
two runs' own intervals would suggest. The percentile bootstrap is used; with 10,000 resamples
the PSC end points move by about 0.05 points between seeds, the SR ones by one episode at most.

Episodes on one layout are not independent: a layout whose corridors trap one policy traps it
in all ten of its episodes. By default the resampled unit is therefore the scene (a cluster
bootstrap: draw scenes with replacement, pool their episodes), which keeps that layout-to-layout
spread in the interval; ``unit="episode"`` gives the per-episode one. Neither covers choices
made on the same set (a checkpoint picked because it scored well there).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from huma.bench.runner import RESULTS_FILE, read_rows
from huma.errors import HumaError
from huma.metrics import SUMMARY_KEYS

METRIC_NAMES = dict(zip(SUMMARY_KEYS, ("SR", "SPL", "PSC", "H-Coll")))
UNITS = ("scene", "episode")
CHUNK = 1000  # resamples drawn at once, so 10,000 × 3,000 episodes never sits in memory whole


def read_run(path: str | Path) -> list[dict]:
    """The rows of a ``huma eval`` output folder (or of its ``episodes.jsonl`` itself)."""
    path = Path(path)
    file = path / RESULTS_FILE if path.is_dir() else path
    rows = read_rows(file)
    if not rows:
        raise HumaError(f"{path}: no episode rows (expected a 'huma eval --out' folder holding {RESULTS_FILE})")
    return rows


def pair_rows(rows_a: list[dict], rows_b: list[dict]) -> tuple[list[dict], list[dict]]:
    """The rows of both runs on the episodes they share, in the same order."""
    key = lambda r: (r["scene_id"], r["episode_id"])
    by_b = {key(r): r for r in rows_b}
    shared = [r for r in rows_a if key(r) in by_b]
    if not shared:
        raise HumaError("the two runs share no episode (compare runs of the same episode set)")
    return shared, [by_b[key(r)] for r in shared]


def paired_differences(rows_a: list[dict], rows_b: list[dict], samples: int = 10000, level: float = 0.95,
                       seed: int = 0, unit: str = "scene") -> list[dict]:
    """Per metric: A's and B's mean (%), A − B, and its paired percentile-bootstrap interval.

    ``rows_a`` and ``rows_b`` must already be paired (:func:`pair_rows`). ``unit`` is what is
    resampled: ``"scene"`` (every episode of a drawn scene, the default) or ``"episode"``.
    ``share_above`` is the fraction of resamples in which A − B is positive, a one-sided reading
    of the same numbers.
    """
    if samples < 100:
        raise HumaError(f"--samples must be at least 100, got {samples}")
    if not 0.5 <= level < 1.0:
        raise HumaError(f"--level must be in [0.5, 1), got {level}")
    if unit not in UNITS:
        raise HumaError(f"--unit must be one of {', '.join(UNITS)}, got {unit!r}")
    rng = np.random.default_rng(seed)
    # per-unit sums of the differences and episode counts: a resample's mean is sum / count
    groups = [r["scene_id"] if unit == "scene" else i for i, r in enumerate(rows_a)]
    _, member = np.unique(np.array(groups, dtype=object).astype(str), return_inverse=True)
    units = int(member.max()) + 1
    counts = np.bincount(member, minlength=units).astype(float)
    diffs = {k: 100.0 * (np.array([float(r[k]) for r in rows_a]) - np.array([float(r[k]) for r in rows_b]))
             for k in SUMMARY_KEYS}
    sums = {k: np.bincount(member, weights=diffs[k], minlength=units) for k in SUMMARY_KEYS}
    boot = {k: [] for k in SUMMARY_KEYS}
    for start in range(0, samples, CHUNK):
        idx = rng.integers(0, units, size=(min(CHUNK, samples - start), units))
        n = counts[idx].sum(axis=1)
        for k in SUMMARY_KEYS:
            boot[k].append(sums[k][idx].sum(axis=1) / n)
    table = []
    for k in SUMMARY_KEYS:
        b = np.concatenate(boot[k])
        low, high = np.quantile(b, [(1 - level) / 2, (1 + level) / 2])
        table.append({"metric": METRIC_NAMES[k],
                      "A": 100.0 * float(np.mean([float(r[k]) for r in rows_a])),
                      "B": 100.0 * float(np.mean([float(r[k]) for r in rows_b])),
                      "A − B": float(diffs[k].mean()), "low": float(low), "high": float(high),
                      "share_above": float(np.mean(b > 0))})
    return table
