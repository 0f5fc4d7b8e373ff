"""Shared fixtures: small hand-built scenes and episodes that need no generator or data."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from huma.actions import Action
from huma.sim.episodes import Episode, HumanSpec, save_episodes
from huma.sim.mapio import write_ros_map
from huma.sim.scene import Scene

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared"


def box_room(width_m: float = 8.0, depth_m: float = 6.0, res: float = 0.05, wall: float = 2.6) -> Scene:
    """A rectangular room with 0.1 m walls, origin at (0, 0)."""
    cols, rows = int(round(width_m / res)), int(round(depth_m / res))
    h = np.zeros((rows, cols), np.float32)
    t = int(round(0.1 / res))
    h[:t, :] = h[-t:, :] = wall
    h[:, :t] = h[:, -t:] = wall
    return Scene(h, res, (0.0, 0.0), ceiling_height=wall, name="box_room")


@pytest.fixture
def room() -> Scene:
    return box_room()


@pytest.fixture
def crossing_episode() -> Episode:
    """Robot goes east along y = 3; one person walks west along the same line."""
    return Episode(
        episode_id="cross",
        scene_id="box_room",
        start_position=(1.0, 3.0),
        start_yaw=0.0,
        goal_position=(7.0, 3.0),
        geodesic_distance=6.0,
        humans=(HumanSpec((6.5, 3.0), np.pi, ((1.0, 3.0), (0.6, 0.6))),),
    )


@pytest.fixture
def shared_dir() -> Path:
    if not (SHARED / "data").is_dir():
        pytest.skip("../shared/data is absent (a user's clone has no shared folder)")
    return SHARED


def room_episodes(map_yaml: str, count: int) -> list[Episode]:
    """Robot crosses the room along y = 3 while a person walks the other way on the same line."""
    out = []
    for k in range(count):
        y = 2.5 + 0.25 * k
        out.append(Episode(
            episode_id=f"room/{k:03d}", scene_id=map_yaml, start_position=(1.0, y), start_yaw=0.0,
            goal_position=(6.5, y), geodesic_distance=5.5,
            humans=(HumanSpec(start=(4.0, y + 0.1), start_yaw=math.pi, waypoints=((0.8, y + 0.1), (7.0, y + 0.1))),),
        ))
    return out


@pytest.fixture
def room_set(tmp_path):
    """(map YAML path, episode file with 3 episodes)."""
    height = np.zeros((120, 160), np.float32)
    height[:2, :] = height[-2:, :] = height[:, :2] = height[:, -2:] = 2.6
    yaml_path = write_ros_map(Scene(height=height, resolution=0.05, origin=(0.0, 0.0), name="room"),
                              tmp_path / "maps" / "room.yaml")
    episodes = room_episodes(str(yaml_path), 3)
    return yaml_path, save_episodes(episodes, tmp_path / "room.json.gz")


class ForwardPolicy:
    """A policy from outside huma (no ``PolicyBase``): always FORWARD, counting its calls."""

    name = "forward"

    def __init__(self):
        self.calls = 0

    def reset(self, env_info):
        self.calls = 0

    def act(self, obs, info):
        self.calls += 1
        return Action.FORWARD
