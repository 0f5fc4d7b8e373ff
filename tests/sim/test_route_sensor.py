"""The route sensor against hand-computed values on small maps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from huma.sim.config import WorldConfig
from huma.sim.env import SocialNavEnv
from huma.sim.route import ROUTE_SIZE, route_from_field, route_from_path, straight_route
from huma.sim.scene import Scene
from huma.sim.sets import load_episode_set
from tests.conftest import box_room


def points(route: np.ndarray) -> np.ndarray:
    return route[:-1].reshape(-1, 2)


def field_route(scene: Scene, start, goal, yaw: float):
    goal = np.asarray(goal, float)
    return route_from_field(scene.geodesic_field(goal), goal, start, yaw)


def test_straight_corridor_points_lie_ahead_at_their_distances():
    room = box_room(10.0, 4.0)
    route, ok = field_route(room, (1.0, 2.0), (7.0, 2.0), 0.0)
    assert ok and route.shape == (ROUTE_SIZE,)
    np.testing.assert_allclose(points(route), [[0.5, 0], [1, 0], [2, 0], [4, 0]], atol=0.06)
    assert route[-1] == pytest.approx(6.0, abs=0.05)


def test_points_turn_with_the_robot():
    room = box_room(10.0, 4.0)
    route, _ = field_route(room, (1.0, 2.0), (7.0, 2.0), math.pi / 2)  # facing +y: the route is on the right
    np.testing.assert_allclose(points(route), [[0, -0.5], [0, -1], [0, -2], [0, -4]], atol=0.06)


def test_points_past_the_goal_are_the_goal():
    room = box_room(10.0, 4.0)
    route, _ = field_route(room, (1.0, 2.0), (2.5, 2.0), 0.0)
    np.testing.assert_allclose(points(route), [[0.5, 0], [1, 0], [1.5, 0], [1.5, 0]], atol=0.06)
    assert route[-1] == pytest.approx(1.5, abs=0.05)


def test_route_bends_around_a_wall():
    """A wall from y = 0 to 3 m at x = 3 m: from (1, 1) to (5, 1) the route goes up past its end
    (y ≥ 3 + robot radius) and down again: the 2 m point is up towards the wall's end, the 4 m
    point past the wall (cells are 5 cm, so points sit within a cell diagonal of their place)."""
    room = box_room(6.0, 5.0)
    res = room.resolution
    room.height[: int(3.0 / res), int(2.95 / res): int(3.05 / res)] = 2.6
    room._fields.clear()
    route, ok = field_route(room, (1.0, 1.0), (5.0, 1.0), 0.0)
    assert ok
    pts = points(route)
    steps = np.linalg.norm(np.diff(np.vstack([[0, 0], pts]), axis=0), axis=1)
    assert np.all(steps <= np.array([0.5, 0.5, 1.0, 2.0]) + res * math.sqrt(2))
    assert pts[1, 1] > 0.3 and pts[2, 1] > 1.0  # heading up (+y = left of an east-facing robot)
    assert pts[3, 0] > 2.05 and pts[3, 1] > 1.0  # past the wall (x = 3 m in the world)
    # remaining length: up to the wall's end and down again, at least 2·sqrt(2² + 2²) = 5.66 m,
    # and with the 0.25 m clearance round the end of the 0.1 m wall, 2·sqrt(2² + 2.3²) + 0.1 = 6.2 m
    assert route[-1] == pytest.approx(6.2, abs=0.1)


def test_off_the_map_is_a_straight_route_and_not_ok():
    room = box_room(6.0, 4.0)
    route, ok = field_route(room, (-5.0, 1.0), (3.0, 2.0), 0.0)
    assert not ok
    np.testing.assert_allclose(route, straight_route((3.0, 2.0), (-5.0, 1.0), 0.0))


def test_path_route_by_arc_length_from_the_nearest_point():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 5.0]])
    route = route_from_path(path, (0.0, 0.1), 0.0)
    np.testing.assert_allclose(points(route), [[0.5, -0.1], [1, -0.1], [1, 0.9], [1, 2.9]], atol=1e-6)
    assert route[-1] == pytest.approx(6.1)


def test_a_one_point_path_is_straight_to_it():
    np.testing.assert_allclose(route_from_path(np.array([[3.0, 4.0]]), (0.0, 0.0), 0.0),
                               [3, 4, 3, 4, 3, 4, 3, 4, 5])


def test_the_env_gives_a_route_observation_only_when_asked():
    episodes = load_episode_set("smoke")[:1]
    assert "route" not in SocialNavEnv(episodes, seed=0).reset()[0]
    env = SocialNavEnv(episodes, WorldConfig(route="known"), seed=0)
    obs, info = env.reset()
    assert env.observation_space.contains(obs)
    assert obs["route"][-1] == pytest.approx(info["geodesic_to_goal"], abs=1e-4)
    distances = np.linalg.norm(points(obs["route"]), axis=1)
    np.testing.assert_allclose(distances[:2], [0.5, 1.0], atol=0.08)
