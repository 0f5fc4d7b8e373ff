"""Episodes in Habitat's PointNav-v1 JSON(.gz) format with Falcon's ``info`` keys.

One file format for Social-HM3D-style files and ours: ``{"episodes": [...]}`` where each episode
has ``episode_id``, ``scene_id``, ``start_position`` [x, y, z], ``start_rotation`` (quaternion,
x-y-z-w), ``goals`` [{position, radius}], and ``info`` with ``geodesic_distance``, ``human_num``,
``human_{i}_waypoint_{k}_position`` and ``human_{i}_waypoint_0_rotation`` (Falcon's Social-HM3D keys).

Frames: Habitat is y-up with the agent looking along -z at zero rotation; huma is z-up with
yaw counter-clockwise from +x. A huma point (x, y) is Habitat's (x, 0, -y), and a Habitat yaw φ
about +y is huma's ``φ + π/2``.

Scene references: ``procgen:<kind>:<seed>`` for a procedural layout, or a path to a ROS map
YAML (relative paths are relative to the episode file).
"""

from __future__ import annotations

import gzip
import json
import math
import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from huma.errors import InputError



@dataclass(frozen=True)
class HumanSpec:
    """One human: start pose and the two waypoints it walks to (Falcon's robot-blind walkers)."""

    start: tuple[float, float]
    start_yaw: float
    waypoints: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Episode:
    """A PointNav episode among humans; with a seed it determines a run exactly."""

    episode_id: str
    scene_id: str
    start_position: tuple[float, float]
    start_yaw: float
    goal_position: tuple[float, float]
    geodesic_distance: float
    humans: tuple[HumanSpec, ...] = ()
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def human_num(self) -> int:
        return len(self.humans)

    def with_humans(self, count: int) -> "Episode":
        """A copy with the first ``count`` humans (``--humans`` override below the stored count)."""
        from dataclasses import replace

        return replace(self, humans=self.humans[:count])


# ------------------------------------------------------------------ frame conversion
def to_habitat_point(xy) -> list[float]:
    return [float(xy[0]), 0.0, float(-xy[1])]


def from_habitat_point(p) -> tuple[float, float]:
    return (float(p[0]), float(-p[2]))


def yaw_to_habitat_quaternion(yaw: float) -> list[float]:
    """huma yaw to a Habitat rotation quaternion about +y, stored x, y, z, w."""
    phi = yaw - math.pi / 2
    return [0.0, math.sin(phi / 2), 0.0, math.cos(phi / 2)]


def habitat_quaternion_to_yaw(q, order: str = "xyzw") -> float:
    """Habitat rotation quaternion (about +y) to a huma yaw. ``order`` is 'xyzw' or 'wxyz'."""
    if order == "xyzw":
        x, y, z, w = q
    elif order == "wxyz":
        w, x, y, z = q
    else:
        raise ValueError(f"quaternion order must be 'xyzw' or 'wxyz', got {order!r}")
    phi = 2.0 * math.atan2(y, w)
    return wrap_angle(phi + math.pi / 2)


def wrap_angle(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


# ------------------------------------------------------------------ (de)serialisation
def episode_to_json(ep: Episode) -> dict:
    info: dict = {"geodesic_distance": ep.geodesic_distance, "human_num": ep.human_num}
    for i, h in enumerate(ep.humans):
        info[f"human_{i}_waypoint_0_position"] = to_habitat_point(h.start)
        info[f"human_{i}_waypoint_0_rotation"] = float(wrap_angle(h.start_yaw - math.pi / 2))
        for k, wp in enumerate(h.waypoints, start=1):
            info[f"human_{i}_waypoint_{k}_position"] = to_habitat_point(wp)
    info.update(ep.extra)
    return {
        "episode_id": ep.episode_id,
        "scene_id": ep.scene_id,
        "start_position": to_habitat_point(ep.start_position),
        "start_rotation": yaw_to_habitat_quaternion(ep.start_yaw),
        "goals": [{"position": to_habitat_point(ep.goal_position), "radius": None}],
        "info": info,
    }


def _point(value, source: str, fld: str) -> tuple[float, float]:
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 3
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    ):
        raise InputError(source, fld, "a list of three finite numbers [x, y, z]", value)
    return from_habitat_point(value)


def episode_from_json(d: dict, source: str, quaternion_order: str = "xyzw") -> Episode:
    """Validate every field of one episode record and build an ``Episode``."""
    if not isinstance(d, dict):
        raise InputError(source, "episodes[]", "objects", type(d).__name__)
    eid = d.get("episode_id")
    if not isinstance(eid, (str, int)) or isinstance(eid, bool):
        raise InputError(source, "episode_id", "a string", eid)
    src = f"{source} (episode {eid})"
    scene_id = d.get("scene_id")
    if not isinstance(scene_id, str) or not scene_id:
        raise InputError(src, "scene_id", "a non-empty string", scene_id)
    start = _point(d.get("start_position"), src, "start_position")
    rot = d.get("start_rotation")
    if (not isinstance(rot, (list, tuple)) or len(rot) != 4
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in rot)):
        raise InputError(src, "start_rotation", "a quaternion of four finite numbers", rot)
    goals = d.get("goals")
    if not isinstance(goals, list) or not goals or not isinstance(goals[0], dict):
        raise InputError(src, "goals", "a non-empty list of {position: [x, y, z]}", goals)
    goal = _point(goals[0].get("position"), src, "goals[0].position")
    info = d.get("info", {}) or {}
    if not isinstance(info, dict):
        raise InputError(src, "info", "an object", info)
    geo = info.get("geodesic_distance", float("nan"))
    if geo is None:
        geo = float("nan")
    if not isinstance(geo, (int, float)) or isinstance(geo, bool):
        raise InputError(src, "info.geodesic_distance", "a number", geo)
    num = info.get("human_num", 0)
    if not isinstance(num, int) or isinstance(num, bool) or num < 0:
        raise InputError(src, "info.human_num", "a non-negative integer", num)
    humans = []
    for i in range(num):
        key0 = f"human_{i}_waypoint_0_position"
        if key0 not in info:
            raise InputError(src, f"info.{key0}", "present because human_num is " + str(num))
        h_start = _point(info[key0], src, f"info.{key0}")
        yaw_key = f"human_{i}_waypoint_0_rotation"
        h_yaw = info.get(yaw_key, 0.0)
        if not isinstance(h_yaw, (int, float)) or isinstance(h_yaw, bool) or not math.isfinite(h_yaw):
            raise InputError(src, f"info.{yaw_key}", "a yaw angle in radians", h_yaw)
        wps = []
        k = 1
        while f"human_{i}_waypoint_{k}_position" in info:
            key = f"human_{i}_waypoint_{k}_position"
            wps.append(_point(info[key], src, f"info.{key}"))
            k += 1
        humans.append(HumanSpec(h_start, wrap_angle(float(h_yaw) + math.pi / 2), tuple(wps)))
    known = {"geodesic_distance", "human_num"}
    extra = {
        k: v for k, v in info.items() if k not in known and not k.startswith("human_")
    }
    return Episode(
        episode_id=str(eid),
        scene_id=scene_id,
        start_position=start,
        start_yaw=habitat_quaternion_to_yaw(rot, quaternion_order),
        goal_position=goal,
        geodesic_distance=float(geo),
        humans=tuple(humans),
        extra=extra,
    )


def save_episodes(episodes: list[Episode], path: str | Path) -> Path:
    """Write episodes as PointNav-v1 JSON, gzipped when the name ends in ``.gz``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"episodes": [episode_to_json(e) for e in episodes]})
    tmp = path.with_name(path.name + ".tmp")
    if path.suffix == ".gz":
        with gzip.open(tmp, "wt", encoding="utf-8") as f:
            f.write(text)
    else:
        tmp.write_text(text)
    tmp.replace(path)
    return path


def read_episode_file(path: str | Path) -> list[Episode]:
    """Load and validate every episode of a PointNav-v1 JSON or JSON.gz file."""
    path = Path(path)
    source = str(path)
    try:
        if path.suffix == ".gz":
            with gzip.open(path, "rt", encoding="utf-8") as f:
                data = json.load(f)
        else:
            data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(source, None, "does not exist") from None
    except (OSError, EOFError, UnicodeDecodeError, zlib.error):
        raise InputError(source, None, "is not a readable (gzipped) JSON file") from None
    except json.JSONDecodeError as exc:
        raise InputError(source, None, f"is not valid JSON (line {exc.lineno})") from None
    if not isinstance(data, dict) or not isinstance(data.get("episodes"), list):
        raise InputError(source, "episodes", "a list (PointNav-v1 layout: {\"episodes\": [...]})")
    episodes = [episode_from_json(d, source) for d in data["episodes"]]
    base = path.parent
    return [_resolve_scene_path(e, base) for e in episodes]


def _resolve_scene_path(ep: Episode, base: Path) -> Episode:
    from dataclasses import replace

    if ep.scene_id.startswith("procgen:") or Path(ep.scene_id).is_absolute():
        return ep
    candidate = base / ep.scene_id
    return replace(ep, scene_id=str(candidate)) if candidate.exists() else ep


def scene_seed_key(scene_id: str) -> str:
    """The part of a scene reference that seeds an episode's world and extra people.

    A procedural scene is its own key. A map scene is keyed by its file name alone: the stored
    reference is resolved against the episode file's folder, so hashing the whole path would
    give the same episode other people whenever the file is opened from another folder.
    """
    return scene_id if scene_id.startswith("procgen:") else Path(scene_id).name


def relative_scene_id(scene_id: str, out_path: Path) -> str:
    """Scene reference to store in ``out_path``: relative to the file when it is a map path."""
    if scene_id.startswith("procgen:"):
        return scene_id
    return os.path.relpath(Path(scene_id).resolve(), out_path.resolve().parent)

