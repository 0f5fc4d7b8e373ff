"""Discrete actions → REP 103 velocities: signs, magnitudes, hold durations."""

import math

import pytest

from huma.actions import Action
from huma.sim.config import StepConfig
from huma.errors import HumaError
from huma.ros.twist import ActionMap, motion_action


def test_defaults_cover_one_simulator_step_per_control_period():
    step = StepConfig()
    assert ActionMap() == ActionMap.from_step(step)
    amap = ActionMap()
    assert amap.velocity(Action.FORWARD)[0] * amap.duration_s(Action.FORWARD) == pytest.approx(step.forward_m)
    assert amap.velocity(Action.LEFT)[1] * amap.duration_s(Action.LEFT) == pytest.approx(math.radians(step.turn_deg))
    assert amap.duration_s(Action.FORWARD) == pytest.approx(step.dt)


def test_signs_follow_rep_103():
    amap = ActionMap(forward_mps=0.25, backward_mps=0.1, turn_radps=0.35)
    assert amap.velocity(Action.FORWARD) == (0.25, 0.0)
    assert amap.velocity(Action.BACKWARD) == (-0.1, 0.0)
    assert amap.velocity(Action.LEFT) == (0.0, 0.35)  # counter-clockwise, angular.z > 0
    assert amap.velocity(Action.RIGHT) == (0.0, -0.35)
    assert amap.velocity(Action.PAUSE) == amap.velocity(Action.STOP) == (0.0, 0.0)
    assert amap.duration_s(Action.FORWARD) == pytest.approx(1.0)
    assert amap.duration_s(Action.BACKWARD) == pytest.approx(2.5)
    assert amap.duration_s(Action.LEFT) == pytest.approx(math.radians(10) / 0.35)
    assert amap.duration_s(Action.STOP) == math.inf


def test_velocity_decodes_back_to_the_motion():
    amap = ActionMap()
    for action in (Action.FORWARD, Action.BACKWARD, Action.LEFT, Action.RIGHT):
        assert motion_action(*amap.velocity(action)) == action
    assert motion_action(0.0, 0.0) is None
    assert motion_action(float("nan"), 0.0) is None


def test_bad_speed_is_rejected():
    with pytest.raises(HumaError, match="forward_mps"):
        ActionMap(forward_mps=0.0)
