"""Replayed real pedestrians (crowd model ``replay``) and the episodes that use them.

The people are the ETH / UCY tracks of one file (``huma.sim.pedestrians``), interpolated at the
simulator's clock and replayed exactly: they are robot-blind, as in SocNavBench, so a collision
is always the robot's fault. The scene is open floor of the tracks' extent plus a margin, walled
at its border (the annotations have no obstacles).

A replay episode names its tracks in ``Episode.extra`` (stored in the episode ``info``):

* ``crowd: "replay"``, ``replay_file`` (relative to the folder of the scene map, or absolute),
  ``replay_file_name``, ``replay_sha1`` (the file's content hash; a changed file is an error);
* ``replay_start_time`` (s on the file's clock) and ``replay_start_frame`` (the same instant as
  an annotation frame number, for people who look at the file);
* ``replay_ids``: the tracks replayed, in order of first appearance in the episode's
  ``replay_horizon_s``. ``episode.humans`` holds one ``HumanSpec`` per replayed track (its first
  and last position), so ``human_num`` counts the people and ``--humans K`` keeps the first K.

The crossing rule (where the robot starts and ends). The crowd's main flow is the axis ``u`` of
the largest eigenvalue of ``sum v vᵀ`` over every velocity sample of the first
``FLOW_WINDOW_S`` seconds of the episode (sign-free, so two-way traffic along a street is one
flow). The robot crosses it along the perpendicular ``n``, through the crowd's median position
``c`` shifted along the flow by a uniform draw between the quartiles of the positions: the start
and the goal lie 1 m beyond the 5th and 95th percentiles of the positions along ``n``, at least
``MIN_CROSSING_M`` apart, in a random direction. A start time is redrawn while anyone comes
within ``START_CLEARANCE_M`` of the robot's start in the first 2 s, or nobody is there.
"""

from __future__ import annotations

import math
import os
import zlib
from dataclasses import replace
from pathlib import Path

import numpy as np

from huma.sim.crowd.base import CrowdBase
from huma.errors import HumaError
from huma.sim.episodes import Episode, HumanSpec, relative_scene_id
from huma.sim.pedestrians import TrackSet, load_tracks, track_files
from huma.sim.scene import WALL_HEIGHT, Scene

MARGIN_M = 2.0
RESOLUTION = 0.05
LARGE_EXTENT_M = 50.0
MAX_EXTENT_M = 200.0
"""The widest area a replay scene may cover (2,000 x 2,000 cells); ETH / UCY scenes span about 25 m."""
FLOW_WINDOW_S = 30.0
MIN_CROSSING_M = 4.0
START_CLEARANCE_M = 1.5
HORIZON_S = 125.0  # WorldConfig.max_steps (500) x the control period (0.25 s)
MAX_TRIES = 200


class ReplayCrowd(CrowdBase):
    """The ``replay`` crowd: people who walk their recorded tracks and ignore the robot."""

    def reset(self, scene: Scene, humans: list[HumanSpec], rng: np.random.Generator,
              episode: Episode | None = None) -> None:
        """Start the replay at the episode's start time; ``rng`` is unused (a replay is exact).

        The episode comes as an argument, or as an ``episode`` attribute set before ``reset``.
        """
        episode = episode if episode is not None else getattr(self, "episode", None)
        if episode is None or "replay_file" not in episode.extra:
            raise HumaError(
                "the replay crowd needs a replay episode (made by 'huma episodes generate --crowd replay'); "
                f"got {'no episode' if episode is None else 'episode ' + episode.episode_id}"
            )
        self.tracks = load_tracks(str(resolve_track_file(episode, self.config.pedestrians)))
        expected = episode.extra.get("replay_sha1")
        if expected and expected != self.tracks.sha1:
            raise HumaError(
                f"{self.tracks.source}: the track file changed since episode {episode.episode_id} was made "
                f"(hash {self.tracks.sha1}, episode stores {expected}); regenerate the episodes"
            )
        by_pid = self.tracks.by_pid()
        ids = list(episode.extra.get("replay_ids", []))[: len(humans)]
        missing = [p for p in ids if p not in by_pid]
        if missing:
            raise HumaError(f"{self.tracks.source}: episode {episode.episode_id} replays unknown track ids {missing[:5]}")
        self.selected = [by_pid[p] for p in ids]
        self.time = float(episode.extra["replay_start_time"])
        self.present, self.yaws = [], np.zeros(0)
        self._update()

    def step(self, dt: float, robot_position: np.ndarray, robot_velocity: np.ndarray) -> None:
        self.time += dt
        self._update()

    def _update(self) -> None:
        """Positions, velocities and yaws of the people present now (absent people are removed)."""
        old = {tr.pid: yaw for tr, yaw in zip(self.present, self.yaws)}
        self.present = [tr for tr in self.selected if tr.present(self.time)]
        states = [tr.sample(self.time) for tr in self.present]
        self.positions = np.array([p for p, _ in states]).reshape(-1, 2)
        self.velocities = np.array([v for _, v in states]).reshape(-1, 2)
        yaws = []
        for tr, v in zip(self.present, self.velocities):
            moving = np.hypot(*v) > 0.05
            yaws.append(math.atan2(v[1], v[0]) if moving or tr.pid not in old else old[tr.pid])
        self.yaws = np.array(yaws)
        self.speeds = np.array([tr.mean_speed for tr in self.present])

    def future_path(self, i: int, max_points: int = 5) -> np.ndarray:
        """Current position then the corners of the person's recorded future track, at most
        ``max_points`` in all (Falcon's sensor keeps 5 path vertices)."""
        rest = self.present[i].corners_after(self.time)[: max_points - 1]
        return np.vstack([self.positions[i][None], rest])


def resolve_track_file(episode: Episode, pedestrians: str | None) -> Path:
    """The track file of a replay episode: from ``--pedestrians`` first, then as stored."""
    name = episode.extra.get("replay_file_name") or Path(episode.extra["replay_file"]).name
    if pedestrians:
        p = Path(pedestrians)
        if p.is_dir() and (p / name).is_file():
            return p / name
        if p.is_file() and p.name == name:
            return p
    stored = Path(episode.extra["replay_file"])
    candidates = [stored] if stored.is_absolute() else [Path(episode.scene_id).parent / stored, stored]
    for c in candidates:
        if c.is_file():
            return c
    raise HumaError(
        f"episode {episode.episode_id}: cannot find the track file {name!r} (stored as {str(stored)!r}); "
        "pass --pedestrians FILE_OR_DIR"
    )


# ------------------------------------------------------------------ episodes
def open_scene(tracks: TrackSet, margin: float = MARGIN_M) -> Scene:
    """Open floor over the tracks' extent plus ``margin``, with a one-cell wall at the border.

    Cells are 5 cm, or 10 cm when the extent exceeds ``LARGE_EXTENT_M`` (geodesic fields stay fast);
    tracks wider than ``MAX_EXTENT_M`` are refused, so one outlying position cannot make a huge scene.
    """
    xmin, xmax, ymin, ymax = tracks.extent
    if max(xmax - xmin, ymax - ymin) > MAX_EXTENT_M:
        raise HumaError(f"{tracks.source}: the tracks span {xmax - xmin:.0f} x {ymax - ymin:.0f} m (x {xmin:.1f} to "
                        f"{xmax:.1f}, y {ymin:.1f} to {ymax:.1f}), more than the {MAX_EXTENT_M:g} m a replay scene "
                        "may cover: a position far off the others?")
    resolution = RESOLUTION if max(xmax - xmin, ymax - ymin) <= LARGE_EXTENT_M else 2 * RESOLUTION
    ox = math.floor((xmin - margin) / resolution) * resolution
    oy = math.floor((ymin - margin) / resolution) * resolution
    cols = math.ceil((xmax + margin - ox) / resolution)
    rows = math.ceil((ymax + margin - oy) / resolution)
    height = np.zeros((rows, cols), dtype=np.float32)
    height[[0, -1], :] = WALL_HEIGHT
    height[:, [0, -1]] = WALL_HEIGHT
    return Scene(height=height, resolution=resolution, origin=(ox, oy), name=Path(tracks.source).stem)


def main_flow(velocities: np.ndarray) -> np.ndarray:
    """Unit axis of the dominant walking direction (largest eigenvector of ``sum v vᵀ``)."""
    moving = velocities[np.hypot(velocities[:, 0], velocities[:, 1]) > 0.2]
    if len(moving) == 0:
        return np.array([1.0, 0.0])
    w, vec = np.linalg.eigh(moving.T @ moving)
    return vec[:, int(np.argmax(w))]


def window_samples(tracks: TrackSet, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities of every annotated sample in [t0, t1]."""
    pos, vel = [], []
    for tr in tracks.tracks:
        sel = (tr.times >= t0) & (tr.times <= t1)
        if sel.sum() and len(tr.times) > 1:
            k = np.flatnonzero(sel)
            pos.append(tr.positions[k])
            vel.append(np.array([tr.sample(tr.times[j])[1] for j in k]))
    if not pos:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return np.vstack(pos), np.vstack(vel)


def crossing(tracks: TrackSet, scene: Scene, t0: float, rng: np.random.Generator):
    """(start, goal) crossing the crowd's main flow at time ``t0`` (module docstring), or None."""
    pos, vel = window_samples(tracks, t0, t0 + FLOW_WINDOW_S)
    if len(pos) < 5:
        return None
    u = main_flow(vel)
    n = np.array([-u[1], u[0]])
    c = np.median(pos, axis=0)
    along = (pos - c) @ u
    across = (pos - c) @ n
    a, b = np.percentile(across, 5) - 1.0, np.percentile(across, 95) + 1.0
    if b - a < MIN_CROSSING_M:
        mid = 0.5 * (a + b)
        a, b = mid - 0.5 * MIN_CROSSING_M, mid + 0.5 * MIN_CROSSING_M
    shift = rng.uniform(*np.percentile(along, [25, 75]))
    start, goal = c + shift * u + a * n, c + shift * u + b * n
    if rng.random() < 0.5:
        start, goal = goal, start
    xmin, xmax, ymin, ymax = tracks.extent
    lo, hi = np.array([xmin, ymin]) - 1.0, np.array([xmax, ymax]) + 1.0
    start, goal = np.clip(start, lo, hi), np.clip(goal, lo, hi)
    if not (scene.is_navigable(start) and scene.is_navigable(goal)):
        return None
    return start, goal


def _clear_start(tracks: TrackSet, start: np.ndarray, t0: float) -> bool:
    for t in np.arange(t0, t0 + 2.0 + 1e-9, 0.25):
        _, pos, _ = tracks.state_at(t)
        if len(pos) and np.hypot(*(pos - start).T).min() < START_CLEARANCE_M:
            return False
    return True


def replay_episode(tracks: TrackSet, scene: Scene, scene_id: str, rng: np.random.Generator, episode_id: str,
                   horizon_s: float = HORIZON_S) -> Episode:
    """One replay episode: a start time with people about, and a robot crossing their flow."""
    last_start = max(0.0, tracks.duration - min(horizon_s, tracks.duration) * 0.5)
    for _ in range(MAX_TRIES):
        t0 = float(rng.uniform(0.0, last_start))
        if not tracks.state_at(t0)[0] and not tracks.state_at(t0 + 5.0)[0]:
            continue  # nobody about
        pair = crossing(tracks, scene, t0, rng)
        if pair is None or not _clear_start(tracks, pair[0], t0):
            continue
        start, goal = pair
        geo = scene.geodesic_distance(start, goal)
        if not np.isfinite(geo):
            continue
        window = [tr for tr in tracks.tracks if tr.start <= t0 + horizon_s and tr.end >= t0]
        window.sort(key=lambda tr: (max(tr.start, t0), tr.pid))
        humans = []
        for tr in window:
            first, v = tr.sample(max(tr.start, t0))
            last, _ = tr.sample(min(tr.end, t0 + horizon_s))
            humans.append(HumanSpec((float(first[0]), float(first[1])), float(math.atan2(v[1], v[0])),
                                    ((float(last[0]), float(last[1])),)))
        return Episode(
            episode_id=episode_id,
            scene_id=scene_id,
            start_position=(float(start[0]), float(start[1])),
            start_yaw=float(rng.uniform(-math.pi, math.pi)),
            goal_position=(float(goal[0]), float(goal[1])),
            geodesic_distance=float(geo),
            humans=tuple(humans),
            extra={
                "crowd": "replay",
                "replay_start_time": t0,
                "replay_start_frame": tracks.time_to_frame(t0),
                "replay_horizon_s": horizon_s,
                "replay_ids": [tr.pid for tr in window],
                "replay_sha1": tracks.sha1,
                "euclidean_distance": float(np.hypot(*(goal - start))),
            },
        )
    raise HumaError(f"{tracks.source}: no start time with people and a clear crossing after {MAX_TRIES} tries")


def generate_replay_episodes(pedestrians: str | Path, num: int, seed: int, out_path: str | Path) -> list[Episode]:
    """``num`` replay episodes spread evenly over the track files of ``pedestrians``.

    Each file's open scene is written as a ROS map in ``<out stem>_scenes/`` beside ``out_path``;
    scene ids and track paths are stored relative to it, so the folder can move as a whole.
    """
    from huma.sim.mapio import write_ros_map
    from huma.sim.scenes import load_scene, scene_hash

    out_path = Path(out_path)
    files = track_files(pedestrians)
    base = out_path.name.split(".")[0]
    scene_dir = out_path.parent / f"{base}_scenes"
    per_file = [num // len(files) + (1 if i < num % len(files) else 0) for i in range(len(files))]
    episodes: list[Episode] = []
    for path, count in zip(files, per_file):
        if count == 0:
            continue
        tracks = load_tracks(str(path))
        map_path = write_ros_map(open_scene(tracks), scene_dir / f"{path.stem}.yaml").resolve()
        scene = load_scene(str(map_path))
        rng = np.random.default_rng([seed, zlib.crc32(path.stem.encode())])  # per file, not per listing
        track_ref = os.path.relpath(path.resolve(), scene_dir.resolve())
        for k in range(count):
            ep = replay_episode(tracks, scene, str(map_path), rng, f"{path.stem}/{k:03d}")
            ep.extra.update(replay_file=track_ref, replay_file_name=path.name, scene_hash=scene_hash(scene))
            episodes.append(replace(ep, scene_id=relative_scene_id(str(map_path), out_path)))
    return episodes
