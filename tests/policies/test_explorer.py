"""The optimistic explorer: it plans only on the obstacles its camera has shown it."""

import math

import numpy as np

from huma.actions import Action
from huma.sim.config import WorldConfig
from huma.policies import make_policy
from huma.policies.explorer import observe_obstacles
from huma.sim.episodes import Episode
from huma.sim.world import World
from tests.conftest import box_room


def walled_room():
    """The 8 × 6 m room split at x = 4 by a wall with a 1.5 m gap at the north end."""
    scene = box_room()
    scene.height[: int(4.5 / 0.05), 80:82] = 2.6
    return scene


AWAY = -0.75 * math.pi  # facing south-west: the camera sees west to south, not the wall in the east


def episode(yaw: float) -> Episode:
    return Episode(episode_id="wall", scene_id="walled", start_position=(2.0, 1.0), start_yaw=yaw,
                   goal_position=(6.0, 1.0), geodesic_distance=float("nan"), humans=())


def test_the_camera_sees_ahead_not_behind_and_walls_hide_what_is_beyond():
    h = np.zeros((40, 40), np.float32)
    h[:, 30] = 0.5  # low furniture: seen, and the view goes on over it
    h[:, 35] = 2.6  # a wall: seen, and it hides the wall behind it
    h[:, 38] = 2.6
    h[:, 5] = 2.6  # behind the robot
    known, fresh = np.zeros(h.shape, bool), np.zeros(h.shape, bool)
    n = observe_obstacles(h, 0.1, 0.0, 0.0, 1.0, 2.0, 0.0, math.radians(90), 64, 10.0, 1.25, known, fresh)
    assert n == known.sum() == fresh.sum() > 0
    assert known[20, 30] and known[20, 35]
    assert not known[:, 38].any() and not known[:, 5].any()


def test_unseen_walls_are_assumed_free_until_the_robot_looks_at_them():
    scene = walled_room()
    true_distance = World(scene, episode(0.0)).geodesic_to_goal()
    assert true_distance > 8.0  # round the wall through the gap
    explorer = make_policy("explorer")
    explorer.reset({})
    back_to_wall = World(scene, episode(AWAY)).state()
    assert abs(explorer.belief_scene(back_to_wall).geodesic_distance((2.0, 1.0), (6.0, 1.0)) - 4.0) < 0.1
    facing = World(scene, episode(0.0)).state()
    # the camera now shows the wall up to y = 3, not its upper part: the belief routes round it
    # there, longer than the straight line, never longer than the truth
    assert 5.5 < explorer.belief_scene(facing).geodesic_distance((2.0, 1.0), (6.0, 1.0)) < true_distance


def test_the_explorer_finds_the_gap_and_reaches_the_goal():
    world = World(walled_room(), episode(AWAY), WorldConfig())
    explorer = make_policy("explorer", actions="rl")
    explorer.reset({})
    first = None
    while not world.done:
        action = explorer.act({}, {"world": world.state(), "geodesic_to_goal": world.geodesic_to_goal()})
        first = action if first is None else first
        world.step(action)
    assert world.metrics.success
    assert explorer.replans >= 2  # it learnt of the wall on the way
    teacher = make_policy("teacher", actions="rl")
    start = World(walled_room(), episode(AWAY))
    # facing away from the wall, the explorer turns the short way (through south) towards the
    # goal; the omniscient teacher turns the other way (through west), towards the gap
    assert first == Action.LEFT
    assert teacher.act({}, {"world": start.state(), "geodesic_to_goal": start.geodesic_to_goal()}) == Action.RIGHT
