"""Real pedestrian tracks (ETH / UCY 4-column files): reader, interpolation and statistics.

A track file has one observation per line, ``frame  pedestrian_id  x  y``, separated by tabs or
spaces, positions in metres, annotated every ``frame_step`` video frames = 0.4 s (2.5 Hz), the
convention of the ETH (Pellegrini et al. 2009) and UCY (Lerner et al. 2007) annotations used by
trajectory-forecasting benchmarks. The frame step is read from the file (the most common gap
between a person's consecutive frames), so files counted in other frame units work too.

A person who is missing for more than ``MAX_GAP_SAMPLES`` samples left the view: the track is
split there, and each piece is interpolated linearly between its samples (the position is
continuous; the velocity is the slope of the current piece). The tracks are resampled at the
simulator's control period by evaluating that interpolation on the simulator's clock.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from huma.errors import InputError

SAMPLE_PERIOD = 0.4
"""Seconds between two annotated samples of ETH / UCY files (10 frames at 25 fps)."""
KNOWN_SAMPLE_PERIODS = {"biwi_eth": SAMPLE_PERIOD * 10 / 6}
"""Files whose 10-frame step is not 0.4 s. The widely redistributed ``biwi_eth`` file was
interpolated from the original annotation, made every 6 frames = 0.4 s, onto every 10th frame,
so its step is 10/6 x 0.4 s (discussed in Trajectron++ issue #67 and sgan issue #84); read at
0.4 s its walkers would median 2.5 m/s instead of 1.5 m/s."""
MAX_GAP_SAMPLES = 2
"""A longer gap between two samples of one id splits it into two tracks."""
TRACK_SUFFIXES = (".txt", ".csv", ".tsv")
SPLIT_ID_STRIDE = 100000
MAX_SPEED_MPS = 12.0
"""Faster than a sprint between two samples of one track: an annotation error (the file is refused)."""


@dataclass(frozen=True)
class Track:
    """One person's continuous track: sample times (s, ascending) and positions (m)."""

    pid: int
    times: np.ndarray
    positions: np.ndarray
    corners: np.ndarray = field(default=None, repr=False)  # indices kept by path simplification

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    def present(self, t: float) -> bool:
        return self.start <= t <= self.end

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity at time ``t`` (linear interpolation between samples)."""
        if len(self.times) == 1:
            return self.positions[0].copy(), np.zeros(2)
        k = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2))
        dt = self.times[k + 1] - self.times[k]
        velocity = (self.positions[k + 1] - self.positions[k]) / dt
        return self.positions[k] + velocity * (t - self.times[k]), velocity

    def corners_after(self, t: float) -> np.ndarray:
        """The simplified track's corners strictly after ``t`` (its future path)."""
        idx = self.corners[self.times[self.corners] > t]
        return self.positions[idx]

    @property
    def mean_speed(self) -> float:
        if len(self.times) < 2:
            return 0.0
        return float(np.hypot(*np.diff(self.positions, axis=0).T).sum() / (self.end - self.start))


@dataclass(frozen=True)
class TrackSet:
    """All tracks of one file, with the clock that maps frames to seconds."""

    source: str
    tracks: tuple[Track, ...]
    first_frame: float
    frame_step: float
    sha1: str
    sample_period: float = SAMPLE_PERIOD

    def frame_to_time(self, frame: float) -> float:
        return (frame - self.first_frame) / self.frame_step * self.sample_period

    def time_to_frame(self, t: float) -> float:
        return self.first_frame + t / self.sample_period * self.frame_step

    @property
    def duration(self) -> float:
        return max(tr.end for tr in self.tracks)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of every sample."""
        xy = np.vstack([tr.positions for tr in self.tracks])
        return float(xy[:, 0].min()), float(xy[:, 0].max()), float(xy[:, 1].min()), float(xy[:, 1].max())

    def by_pid(self) -> dict[int, Track]:
        return {tr.pid: tr for tr in self.tracks}

    def state_at(self, t: float, pids=None) -> tuple[list[int], np.ndarray, np.ndarray]:
        """(ids present at ``t``, positions (K, 2), velocities (K, 2)), optionally among ``pids``."""
        tracks = self.tracks if pids is None else [self.by_pid()[p] for p in pids]
        ids, pos, vel = [], [], []
        for tr in tracks:
            if tr.present(t):
                p, v = tr.sample(t)
                ids.append(tr.pid)
                pos.append(p)
                vel.append(v)
        return ids, np.array(pos).reshape(-1, 2), np.array(vel).reshape(-1, 2)


# ------------------------------------------------------------------ reading
def _parse(path: Path) -> np.ndarray:
    """(n, 4) float64 rows of frame, id, x, y; a malformed line is an error naming it."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError(str(path), None, "does not exist") from None
    except (OSError, UnicodeDecodeError):
        raise InputError(str(path), None, "is not a readable text file") from None
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        parts = stripped.replace(",", " ").split()
        try:
            values = [float(v) for v in parts]
        except ValueError:
            values = []
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise InputError(
                f"{path}: line {number}", None, f"must hold four numbers 'frame id x y', got {stripped[:60]!r}"
            )
        rows.append(values)
    if not rows:
        raise InputError(str(path), None, "holds no observations ('frame id x y' lines)")
    return np.array(rows)


def simplify(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Indices of the Ramer–Douglas–Peucker simplification of a polyline (ends always kept)."""
    keep = np.zeros(len(points), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(points) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        seg = points[b] - points[a]
        rel = points[a + 1 : b] - points[a]
        length = np.hypot(*seg)
        if length < 1e-9:
            dist = np.hypot(rel[:, 0], rel[:, 1])
        else:
            dist = np.abs(seg[0] * rel[:, 1] - seg[1] * rel[:, 0]) / length
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            m = a + 1 + k
            keep[m] = True
            stack += [(a, m), (m, b)]
    return np.flatnonzero(keep)


def sample_period_for(path: Path) -> float:
    """The seconds per annotated sample of a file: 0.4 s unless its stem is a known exception."""
    return KNOWN_SAMPLE_PERIODS.get(path.stem, SAMPLE_PERIOD)


def read_tracks(path: str | Path, sample_period: float | None = None, corner_tolerance: float = 0.1) -> TrackSet:
    """Read an ETH / UCY track file into continuous, time-stamped tracks.

    ``sample_period`` (seconds per annotated sample) defaults to :func:`sample_period_for`.
    """
    path = Path(path)
    sample_period = sample_period_for(path) if sample_period is None else sample_period
    rows = _parse(path)
    order = np.lexsort((rows[:, 0], rows[:, 1]))
    rows = rows[order]
    same = rows[1:, 1] == rows[:-1, 1]
    gaps = np.diff(rows[:, 0])[same]
    if (gaps == 0).any():
        k = int(np.flatnonzero(same & (np.diff(rows[:, 0]) == 0))[0])
        raise InputError(str(path), None, f"lists pedestrian {rows[k, 1]:g} twice in frame {rows[k, 0]:g}")
    if len(gaps):
        values, counts = np.unique(gaps, return_counts=True)
        frame_step = float(values[np.argmax(counts)])
    else:
        frame_step = 1.0
    first = float(rows[:, 0].min())
    tracks = []
    for pid in np.unique(rows[:, 1]):
        sel = rows[rows[:, 1] == pid]
        t = (sel[:, 0] - first) / frame_step * sample_period
        cuts = np.flatnonzero(np.diff(t) > MAX_GAP_SAMPLES * sample_period + 1e-9) + 1
        _check_speed(path, pid, sel[:, 0], t, sel[:, 2:4])
        for k, (piece_t, piece_xy) in enumerate(zip(np.split(t, cuts), np.split(sel[:, 2:4], cuts))):
            # the k-th piece of a split track gets id pid + k * SPLIT_ID_STRIDE
            tracks.append(Track(int(pid) + k * SPLIT_ID_STRIDE, piece_t, piece_xy, simplify(piece_xy, corner_tolerance)))
    return TrackSet(str(path), tuple(tracks), first, frame_step, hashlib.sha1(path.read_bytes()).hexdigest()[:12],
                    sample_period)


def _check_speed(path: Path, pid: float, frames: np.ndarray, t: np.ndarray, xy: np.ndarray) -> None:
    """Refuse a track with a jump no walker makes (one position hundreds of metres off, say)."""
    if len(t) < 2:
        return
    speed = np.hypot(*np.diff(xy, axis=0).T) / np.diff(t)
    k = int(np.argmax(speed))
    if speed[k] > MAX_SPEED_MPS:
        raise InputError(str(path), None, f"moves pedestrian {pid:g} {np.hypot(*(xy[k + 1] - xy[k])):.1f} m between "
                                          f"frames {frames[k]:g} and {frames[k + 1]:g} ({speed[k]:.0f} m/s, more "
                                          f"than {MAX_SPEED_MPS:g}): a wrong position?")


@lru_cache(maxsize=32)
def load_tracks(path: str) -> TrackSet:
    """``read_tracks``, cached per process (a replay crowd resets once per episode)."""
    return read_tracks(path)


def track_files(file_or_dir: str | Path) -> list[Path]:
    """A track file, or every track file (``*.txt``, ``*.csv``, ``*.tsv``) of a directory, sorted."""
    p = Path(file_or_dir)
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in TRACK_SUFFIXES)
        if not files:
            raise InputError(str(p), None, f"holds no pedestrian track files ({', '.join(TRACK_SUFFIXES)})")
        return files
    if not p.exists():
        raise InputError(str(p), None, "does not exist (expected a track file or a directory of them)")
    return [p]


# ------------------------------------------------------------------ statistics
def resample(tracks: TrackSet, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Every track on one clock of period ``dt``: positions (T, N, 2) with NaN where absent, and
    velocities (T, N, 2)."""
    steps = int(math.floor(tracks.duration / dt)) + 1
    times = np.arange(steps) * dt
    pos = np.full((steps, len(tracks.tracks), 2), np.nan)
    vel = np.full_like(pos, np.nan)
    for n, tr in enumerate(tracks.tracks):
        for k in np.flatnonzero((times >= tr.start) & (times <= tr.end)):
            pos[k, n], vel[k, n] = tr.sample(times[k])
    return pos, vel


def crowd_statistics(tracks: TrackSet, standing_speed: float = 0.2) -> dict:
    """Speeds and interpersonal distances of one file, on the file's own 0.4 s samples.

    * ``speed``: per-sample speeds (displacement between consecutive samples / 0.4 s) of people
      who walk (above ``standing_speed``), and ``standing_share`` of samples below it.
    * ``person_speed``: each walker's mean speed over its track (the walking speed a simulated
      person should draw).
    * ``nearest``: at each sample, each person's distance to the nearest other person present;
      ``person_min``: each person's minimum of that over its track (how close people get).
    """
    speeds, standing = [], 0
    person_speeds = []
    for tr in tracks.tracks:
        if len(tr.times) < 2:
            continue
        s = np.hypot(*np.diff(tr.positions, axis=0).T) / np.diff(tr.times)
        walking = s[s >= standing_speed]
        standing += int((s < standing_speed).sum())
        speeds.append(walking)
        if tr.mean_speed >= standing_speed:
            person_speeds.append(tr.mean_speed)
    speeds = np.concatenate(speeds) if speeds else np.zeros(0)
    pos, _ = resample(tracks, tracks.sample_period)
    nearest, person_min = [], np.full(pos.shape[1], np.inf)
    for frame in pos:
        present = np.flatnonzero(~np.isnan(frame[:, 0]))
        if len(present) < 2:
            continue
        p = frame[present]
        d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
        np.fill_diagonal(d, np.inf)
        nn = d.min(axis=1)
        nearest.append(nn)
        person_min[present] = np.minimum(person_min[present], nn)
    nearest = np.concatenate(nearest) if nearest else np.zeros(0)
    person_min = person_min[np.isfinite(person_min)]
    total = len(speeds) + standing
    return {
        "file": Path(tracks.source).name,
        "people": len({tr.pid % SPLIT_ID_STRIDE for tr in tracks.tracks}),
        "duration_s": tracks.duration,
        "speed": _summary(speeds),
        "standing_share": standing / total if total else float("nan"),
        "person_speed": _summary(np.array(person_speeds)),
        "nearest": _summary(nearest),
        "nearest_below_1m": float((nearest < 1.0).mean()) if len(nearest) else float("nan"),
        "person_min": _summary(person_min),
        "_samples": {"speed": speeds, "person_speed": np.array(person_speeds), "nearest": nearest,
                     "person_min": person_min, "standing": standing},
    }


def pooled_statistics(stats: list[dict]) -> dict:
    """The statistics of several files pooled sample by sample."""
    keys = ("speed", "person_speed", "nearest", "person_min")
    pooled = {k: np.concatenate([s["_samples"][k] for s in stats]) for k in keys}
    standing = sum(s["_samples"]["standing"] for s in stats)
    total = standing + len(pooled["speed"])
    return {
        "file": "all",
        "people": sum(s["people"] for s in stats),
        "duration_s": sum(s["duration_s"] for s in stats),
        **{k: _summary(v) for k, v in pooled.items()},
        "standing_share": standing / total if total else float("nan"),
        "nearest_below_1m": float((pooled["nearest"] < 1.0).mean()) if len(pooled["nearest"]) else float("nan"),
        "_samples": pooled,
    }


def _summary(x: np.ndarray) -> dict:
    if len(x) == 0:
        return {"n": 0}
    q = np.percentile(x, [5, 25, 50, 75, 95])
    return {"n": int(len(x)), "mean": float(x.mean()), "std": float(x.std()), "min": float(x.min()),
            "p5": float(q[0]), "p25": float(q[1]), "p50": float(q[2]), "p75": float(q[3]), "p95": float(q[4])}
