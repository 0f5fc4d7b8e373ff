import math

import numpy as np
import pytest

from huma.actions import Action
from huma.sim.config import CrowdConfig, WorldConfig, make_world_config
from huma.errors import HumaError
from huma.sim.episodes import Episode, HumanSpec
from huma.sim.generate import EpisodeGenerator
from huma.sim.world import World


def test_forward_and_turn_steps(room):
    ep = Episode("m", "box_room", (2.0, 3.0), 0.0, (6.0, 3.0), 4.0)
    w = World(room, ep, WorldConfig())
    w.step(Action.FORWARD)
    assert np.allclose(w.robot_position, [2.25, 3.0])
    w.step(Action.LEFT)
    assert math.isclose(w.robot_yaw, math.radians(10))
    w.step(Action.RIGHT)
    w.step(Action.BACKWARD)
    assert np.allclose(w.robot_position, [2.0, 3.0])
    assert w.metrics.path_length == pytest.approx(0.5)


def test_wall_slide_and_block(room):
    # heading 45 degrees into the north wall (inner face y = 5.9, robot needs 0.25 m clearance)
    ep = Episode("w", "box_room", (3.0, 5.6), math.radians(45), (6.0, 3.0), 4.0)
    slide = World(room, ep, WorldConfig(collision_mode="slide"))
    slide.step(Action.FORWARD)
    assert slide.robot_position[0] > 3.1 and slide.metrics.wall_collisions == 1
    block = World(room, ep, WorldConfig(collision_mode="block"))
    block.step(Action.FORWARD)
    assert np.allclose(block.robot_position, [3.0, 5.6]) and block.metrics.wall_collisions == 1


def test_same_episode_and_seed_give_same_trajectory(room):
    gen = EpisodeGenerator(room, "box_room")
    ep = gen.episode(np.random.default_rng(3), "d")
    cfg = WorldConfig(crowd=CrowdConfig(model="orca", speed_mode="absolute"))
    runs = []
    for _ in range(2):
        w = World(room, ep, cfg, seed=11)
        rng = np.random.default_rng(0)
        traj = []
        while not w.done and len(traj) < 60:
            w.step(int(rng.choice([1, 1, 2, 3])))
            traj.append(np.concatenate([w.robot_position, w.crowd.positions.ravel()]))
        runs.append(np.array(traj))
    assert np.array_equal(runs[0], runs[1])


def test_hold_moves_crowd_not_robot(room, crossing_episode):
    w = World(room, crossing_episode, WorldConfig())
    before_h = w.crowd.positions.copy()
    results = w.hold(1.0)  # 4 control periods
    assert len(results) == 4
    assert np.allclose(w.robot_position, crossing_episode.start_position)
    assert not np.allclose(w.crowd.positions, before_h)
    assert w.metrics.steps == 4 and w.time == pytest.approx(1.0)


def test_falcon_humans_walk_their_waypoints_then_stand(room):
    ep = Episode("f", "box_room", (1.0, 1.0), 0.0, (1.5, 1.0), 0.5,
                 (HumanSpec((2.0, 3.0), 0.0, ((5.0, 3.0), (5.0, 5.0))),))
    w = World(room, ep, WorldConfig(max_steps=500))
    for _ in range(200):
        if w.done:
            break
        w.step(Action.PAUSE)
    assert np.linalg.norm(w.crowd.positions[0] - [5.0, 5.0]) < 0.3
    assert np.allclose(w.crowd.velocities[0], 0.0)


def test_falcon_speed_ratio(room):
    ep = Episode("f", "box_room", (1.0, 1.0), 0.0, (1.5, 1.0), 0.5, (HumanSpec((2.0, 3.0), 0.0, ((6.0, 3.0),)),))
    w = World(room, ep, WorldConfig())
    w.step(Action.PAUSE)
    per_step = np.hypot(*w.crowd.velocities[0]) * w.config.step.dt
    assert 0.4 * 0.25 * 0.8 - 1e-6 <= per_step <= 0.4 * 0.25 * 1.2 + 1e-6


def test_orca_humans_do_not_overlap(room):
    # six people crossing the room in both directions
    humans = tuple(
        HumanSpec((1.0 + 0.0 * k, 1.0 + k * 0.8), 0.0, ((7.0, 5.0 - k * 0.8),)) for k in range(3)
    ) + tuple(HumanSpec((7.0, 1.0 + k * 0.8), math.pi, ((1.0, 5.0 - k * 0.8),)) for k in range(3))
    ep = Episode("o", "box_room", (4.0, 5.6), 0.0, (4.5, 5.6), 0.5, humans)
    cfg = WorldConfig(crowd=CrowdConfig(model="orca", speed_mode="absolute"), max_steps=200)
    w = World(room, ep, cfg, seed=1)
    closest = np.inf
    for _ in range(80):
        w.step(Action.PAUSE)
        p = w.crowd.positions
        d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(len(p)) * 9
        closest = min(closest, d.min())
    assert closest > 0.6 - 0.05  # two radii, small tolerance


def test_unknown_preset_is_one_clear_error():
    with pytest.raises(HumaError, match="crowd preset must be one of"):
        make_world_config(crowd_preset="fast")
    with pytest.raises(HumaError, match="collision_mode"):
        WorldConfig(collision_mode="bounce")


def test_future_trajectory_sensor_is_robot_relative_and_padded(room, crossing_episode):
    w = World(room, crossing_episode, WorldConfig())
    f = w.future_relative()
    assert f.shape == (6, 5, 2)
    assert np.allclose(f[1:], -100.0)
    # robot at (1, 3) facing +x; the person at (6.5, 3): 5.5 m ahead, 0 m to the left
    assert np.allclose(f[0, 0], [5.5, 0.0], atol=1e-5)
