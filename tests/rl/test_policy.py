"""``RLPolicy.observe_executed``: the executed action becomes the previous action the net embeds."""

import torch

from huma.actions import Action
from huma.rl.net import PointNavNet
from huma.rl.policy import RLPolicy


def test_observe_executed_feeds_rl_actions_only(tiny):
    policy = RLPolicy(PointNavNet(tiny), deterministic=True)
    policy.reset({})
    policy.observe_executed(Action.RIGHT)
    assert int(policy._prev[0]) == int(Action.RIGHT)
    for outside_the_rl_space in (Action.PAUSE, Action.BACKWARD):
        policy.observe_executed(outside_the_rl_space)
        assert int(policy._prev[0]) == int(Action.RIGHT)
    policy.observe_executed(Action.FORWARD)
    assert torch.equal(policy._prev, torch.tensor([int(Action.FORWARD)]))
