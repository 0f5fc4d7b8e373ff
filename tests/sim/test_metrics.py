import numpy as np
import pytest

from huma.actions import Action
from huma.sim.config import WorldConfig
from huma.sim.metrics import EpisodeMetrics, aggregate, outcome_breakdown, psc, spl
from huma.sim.episodes import Episode, HumanSpec
from huma.sim.world import World


def test_spl_hand_values():
    assert spl(True, 5.0, 5.0) == 1.0
    assert spl(True, 5.0, 10.0) == 0.5
    assert spl(True, 5.0, 4.0) == 1.0  # p < l cannot exceed 1
    assert spl(False, 5.0, 5.0) == 0.0


def test_psc_edge_cases():
    assert psc(0, 10, human_num=0) == 1.0  # no humans: 1.0
    assert psc(7, 10, human_num=2) == 0.7
    m = EpisodeMetrics(shortest=3.0, human_num=1)
    m.record_step(0.25, np.array([1.0]), False)  # exactly 1.0 m counts as compliant (d >= 1.0)
    m.record_step(0.25, np.array([0.99]), False)
    assert m.summary()["psc"] == 0.5
    # every active human must be outside the radius
    m = EpisodeMetrics(shortest=3.0, human_num=2)
    m.record_step(0.25, np.array([3.0, 0.5]), False)
    assert m.summary()["psc"] == 0.0


def test_psc_ignores_start_pose(room):
    # a person starts 0.8 m away but the robot turns away at once: the start pose is not counted
    ep = Episode("p", "box_room", (3.0, 3.0), 0.0, (6.0, 3.0), 3.0, (HumanSpec((2.2, 3.0), 0.0, ()),))
    cfg = WorldConfig(psc_distance="euclidean", crowd=WorldConfig().crowd.__class__(model="static"))
    w = World(room, ep, cfg)
    w.step(Action.FORWARD)  # robot moves to 3.25: distance 1.05
    assert w.metrics.summary()["psc"] == 1.0


def test_human_collision_ends_episode_as_failure(room, crossing_episode):
    w = World(room, crossing_episode, WorldConfig(), seed=0)
    while not w.done:
        w.step(Action.FORWARD)
    s = w.metrics.summary()
    assert s["human_collision"] and not s["success"] and s["spl"] == 0.0
    assert s["steps"] < 30
    assert s["min_human_distance"] < 0.55


def test_success_needs_stop_within_02m(room):
    ep = Episode("s", "box_room", (1.0, 3.0), 0.0, (2.0, 3.0), 1.0)
    w = World(room, ep, WorldConfig())
    for _ in range(3):
        w.step(Action.FORWARD)  # at 1.75: 0.25 m short
    w.step(Action.STOP)
    assert w.done and not w.metrics.success  # STOP ends the episode, too far
    w = World(room, ep, WorldConfig())
    for _ in range(4):
        w.step(Action.FORWARD)  # at 2.0
    assert not w.done  # no stop latch: being there is not enough
    w.step(Action.STOP)
    s = w.metrics.summary()
    assert s["success"] and s["spl"] == pytest.approx(1.0)


def test_stop_away_from_goal_can_continue(room):
    ep = Episode("s", "box_room", (1.0, 3.0), 0.0, (2.0, 3.0), 1.0)
    w = World(room, ep, WorldConfig(stop_ends_episode=False))
    w.step(Action.STOP)
    assert not w.done


def test_aggregate_is_percent():
    rows = [dict(success=True, spl=0.5, psc=1.0, human_collision=False), dict(success=False, spl=0.0, psc=0.5, human_collision=True)]
    a = aggregate(rows)
    assert a["SR"] == 50.0 and a["SPL"] == 25.0 and a["PSC"] == 75.0 and a["H-Coll"] == 50.0


def test_outcome_breakdown_groups_psc_and_steps_by_how_episodes_ended():
    def row(success, coll, stop, p, steps):
        return dict(success=success, human_collision=coll, stop_called=stop, psc=p, steps=steps)
    rows = [row(True, False, True, 1.0, 40), row(False, True, False, 0.5, 20), row(False, True, False, 0.7, 30),
            row(False, False, False, 0.9, 500)]
    table = outcome_breakdown(rows)
    assert [r["outcome"] for r in table] == ["success", "human collision", "step limit"]  # no wrong stop: no row
    assert table[1]["episodes"] == 2 and table[1]["PSC"] == pytest.approx(60.0) and table[1]["steps"] == 25.0
    assert table[2]["PSC"] == pytest.approx(90.0)
