import math

import numpy as np
import pytest
import torch

from huma.actions import RL_ACTIONS, Action
from huma.errors import HumaError
from huma.rl import net as rl
from huma.rl import policy as rl_policy


def test_goal_encoding_matches_hand_computed_values():
    goal = torch.tensor([[2.0, math.pi / 6], [0.5, -math.pi / 2]])
    expected = torch.tensor([[2.0, math.sqrt(3) / 2, -0.5], [0.5, 0.0, 1.0]])
    assert torch.allclose(rl.encode_goal(goal), expected, atol=1e-6)


def test_previous_action_start_token_is_index_zero():
    prev = torch.tensor([2, 0, 3, 1])
    masks = torch.tensor([0.0, 1.0, 1.0, 0.0])
    assert rl.prev_action_index(prev, masks).tolist() == [0, 1, 4, 0]


def test_start_token_embedding_reaches_the_lstm_input(tiny):
    net = rl.PointNavNet(tiny)
    depth, goal = torch.rand(2, 32, 32, 1), torch.rand(2, 2)
    x = net.embed(depth, goal, torch.tensor([3, 3]), torch.tensor([0.0, 1.0]))
    action_part = x[:, -tiny.action_embed:]
    assert torch.equal(action_part[0], net.action_embedding.weight[0])
    assert torch.equal(action_part[1], net.action_embedding.weight[4])


def test_parameter_counts_of_both_presets():
    rows = {name: total for name, total, _, _ in rl.parameter_table()}
    assert rows["falcon"] > 10_000_000  # ResNet-50 (32 planes) + LSTM 512
    assert rows["small"] < 1_000_000
    # The shipped weights must stay under 20 MB as float32.
    assert rows["small"] * 4 < 20e6


def test_falcon_encoder_output_geometry():
    enc = rl.DepthEncoder(rl.NET_CONFIGS["falcon"])
    # 256x256 is pooled to 128, the body ends at 4x4x1024, compression gives 128 channels.
    assert enc.compression[0].in_channels == 1024 and enc.compression[0].out_channels == 128
    assert enc.fc[1].in_features == 2048 and enc.fc[1].out_features == 512


def test_sequence_forward_equals_step_by_step_with_episode_reset(tiny):
    torch.manual_seed(0)
    net = rl.PointNavNet(tiny)
    t, n = 5, 3
    depth, goal = torch.rand(t * n, 32, 32, 1), torch.rand(t * n, 2)
    prev = torch.randint(0, 4, (t * n,))
    masks = torch.ones(t, n)
    masks[0] = 0
    masks[3, 1] = 0  # env 1 starts a new episode at step 3
    masks = masks.view(-1)
    h0 = torch.rand(n, 2 * tiny.rnn_layers, tiny.hidden_size)
    seq = net.forward_sequence(depth, goal, prev, masks, h0)
    h, logits = h0, []
    for k in range(t):
        s = slice(k * n, (k + 1) * n)
        out = net(depth[s], goal[s], prev[s], masks[s], h)
        h = out.hidden
        logits.append(out.logits)
    assert torch.allclose(seq.logits, torch.cat(logits), atol=1e-5)
    assert torch.allclose(seq.hidden, h, atol=1e-5)


def test_depth_size_must_be_a_multiple_of_the_encoder_input(tiny):
    net = rl.PointNavNet(tiny)
    net(torch.rand(1, 64, 64, 1), torch.rand(1, 2), torch.zeros(1), torch.zeros(1), net.initial_hidden(1))
    with pytest.raises(HumaError, match="multiple of 32"):
        net(torch.rand(1, 48, 48, 1), torch.rand(1, 2), torch.zeros(1), torch.zeros(1), net.initial_hidden(1))


def test_the_backbone_sees_plain_nchw_strides(tiny):
    """A (N, H, W, 1) image permuted to NCHW reads as channels-last too; the CPU convolution
    backward corrupted the heap on it, so the encoder reshapes instead, pooled or not."""
    enc = rl.DepthEncoder(tiny)
    seen = []
    enc.backbone.register_forward_pre_hook(lambda _m, args: seen.append(args[0].stride()))
    for side in (32, 64):
        enc(torch.rand(4, side, side, 1)).sum().backward()
    assert seen == [(32 * 32, 32 * 32, 32, 1)] * 2


@pytest.mark.parametrize("channels,hw,kernel,stride,padding,bias,mode", [
    (5, (1, 1), 3, 1, 1, False, "dense"), (5, (2, 2), 3, 1, 1, True, "dense"), (5, (2, 2), 3, 2, 1, False, "dense"),
    (5, (2, 2), 1, 2, 0, False, "dense"), (5, (1, 1), 1, 1, 0, True, "dense"), (5, (2, 1), 3, 1, 1, False, "dense"),
    (1, (32, 32), 7, 2, 3, False, "phase"), (1, (6, 8), 3, 2, 1, True, "phase"), (1, (8, 8), 4, 2, 0, False, "phase"),
    (1, (10, 6), 5, 2, 2, False, "phase"), (3, (8, 8), 3, 2, 1, False, "conv"), (1, (9, 8), 3, 2, 1, False, "conv"),
])
def test_encoder_conv_equals_the_convolution(channels, hw, kernel, stride, padding, bias, mode):
    torch.manual_seed(0)
    conv = rl.EncoderConv2d(channels, 7, kernel, stride, padding, bias=bias)
    conv.plan(*hw)
    assert conv.mode == mode
    x = torch.randn(64, channels, *hw, requires_grad=True)
    y = conv(x)
    ref = torch.nn.functional.conv2d(x, conv.weight, conv.bias, stride, padding)
    torch.testing.assert_close(y, ref)
    grads = torch.autograd.grad(y.square().sum(), [x, conv.weight])
    ref_grads = torch.autograd.grad(ref.square().sum(), [x, conv.weight])
    for g, r in zip(grads, ref_grads):  # sums over thousands of products: float rounding
        torch.testing.assert_close(g, r, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("hw", [(2, 2), (16, 16)])
def test_encoder_conv_kernel_cache_follows_every_write_to_the_weight(hw):
    """Optimizer steps, ``load_state_dict`` and a ``copy_`` into the state-dict tensor (how the
    DD-PPO broadcast writes) must each make the next no-grad call use the new weight."""
    conv = rl.EncoderConv2d(1, 4, 3, 2, 1, bias=False)
    conv.plan(*hw)
    x = torch.randn(64, 1, *hw)

    def check():
        with torch.no_grad():
            torch.testing.assert_close(conv(x), torch.nn.functional.conv2d(x, conv.weight, None, 2, 1))

    check()  # fills the cache
    opt = torch.optim.Adam(conv.parameters(), lr=0.1)
    conv(x).square().sum().backward()
    opt.step()
    check()
    conv.load_state_dict({"weight": torch.randn(4, 1, 3, 3)})
    check()
    with torch.no_grad():
        conv.state_dict()["weight"].copy_(torch.randn(4, 1, 3, 3))
    check()


def test_small_encoder_plans_its_stem_and_last_two_stages():
    net = rl.PointNavNet(rl.NET_CONFIGS["small"])
    planned = sorted((m.mode, m.in_hw) for m in net.encoder.modules()
                     if isinstance(m, rl.EncoderConv2d) and m.mode != "conv")
    assert planned == [("dense", (1, 1))] * 4 + [("dense", (2, 2))] * 5 + [("phase", (32, 32))]
    plain = rl.PointNavNet(rl.NET_CONFIGS["small"])
    plain.load_state_dict(net.state_dict())
    for m in plain.modules():
        if isinstance(m, rl.EncoderConv2d):
            m.mode = "conv"
    depth = torch.rand(64, 32, 32, 1)
    torch.testing.assert_close(net.encoder(depth), plain.encoder(depth))


def test_depth_with_more_than_one_channel_is_refused(tiny):
    with pytest.raises(HumaError, match="3 channels"):
        rl.DepthEncoder(tiny)(torch.rand(1, 32, 32, 3))


def _obs(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    return {"depth": rng.random((32, 32, 1), dtype=np.float32), "pointgoal": np.array([3.0, 0.4], np.float32)}


def test_rl_policy_argmax_sampling_and_reset(tiny):
    torch.manual_seed(0)
    net = rl.PointNavNet(tiny)
    argmax = rl_policy.RLPolicy(net, deterministic=True)
    first = [argmax.act(_obs(i), {}) for i in range(4)]
    assert all(isinstance(a, Action) and a in RL_ACTIONS for a in first)
    argmax.reset({})
    assert [argmax.act(_obs(i), {}) for i in range(4)] == first  # reset restores start token and zero state
    # Sampling follows the softmax: with a strongly peaked actor it matches argmax, with a flat one it varies.
    with torch.no_grad():
        net.actor.weight.zero_()
        net.actor.bias.copy_(torch.tensor([0.0, 0.0, 0.0, 0.0]))
    sampler = rl_policy.RLPolicy(net, deterministic=False, seed=1)
    drawn = {sampler.act(_obs(0), {}) for _ in range(40)}
    assert len(drawn) == 4


def test_aux_targets_are_not_shifted_by_the_robot_position():
    future = torch.arange(6 * 5 * 2, dtype=torch.float32).view(1, 6, 5, 2)
    pos, traj = rl.aux_targets(future)
    assert torch.equal(pos[0], future[0, :, 0])
    assert torch.equal(traj[0], future[0, :, 1:])


def test_masked_mse_ignores_padding():
    pred = torch.tensor([1.0, 2.0, 50.0])
    target = torch.tensor([0.0, 4.0, rl.PAD_VALUE])
    assert rl.masked_mse(pred, target).item() == pytest.approx((1 + 4) / 2)
    assert rl.masked_mse(pred, torch.full((3,), rl.PAD_VALUE)).item() == 0.0


def _aux_batch(n: int = 64):
    g = torch.Generator().manual_seed(0)
    num = torch.randint(0, 7, (n,), generator=g)
    future = torch.full((n, 6, 5, 2), rl.PAD_VALUE)
    for i in range(n):
        future[i, : num[i]] = torch.randn(int(num[i]), 5, 2, generator=g) * 2
    # Features that carry the answer, as a trained LSTM would.
    features = torch.cat([torch.nn.functional.one_hot(num, 7).float(),
                          torch.where(future > -50, future, torch.zeros(())).view(n, -1),
                          torch.randn(n, 128 - 7 - 60, generator=g)], 1)
    return features, num, future


@pytest.mark.parametrize("head", ["count", "position", "trajectory"])
def test_each_aux_head_loss_falls_on_a_fixed_batch(head):
    torch.manual_seed(0)
    cfg = rl.AuxConfig(count=head == "count", position=head == "position", trajectory=head == "trajectory")
    heads = rl.AuxHeads(128, cfg)
    features, num, future = _aux_batch()
    opt = torch.optim.Adam(heads.parameters(), lr=3e-3)
    first = heads.losses(features, num, future)
    assert set(first) == {head}
    for _ in range(60):
        raw = heads.losses(features, num, future)
        opt.zero_grad()
        raw[head].backward()
        opt.step()
    last = heads.losses(features, num, future)[head].item()
    assert last < 0.5 * first[head].item()
    # Falcon's scaling: 0.1·sigmoid(loss) per head, bounded by 0.1.
    total = heads.total(heads.losses(features, num, future))
    assert 0.05 <= total.item() <= 0.1


def test_escape_stuck_samples_eight_actions_once_no_progress_is_made(tiny):
    from huma.policies.stuck import StuckConfig

    torch.manual_seed(0)
    net = rl.PointNavNet(tiny)
    with torch.no_grad():
        net.actor.weight.zero_()
        net.actor.bias.copy_(torch.tensor([0.0, 0.1, 0.0, 0.0]))  # argmax FORWARD, softmax nearly flat
    policy = rl_policy.RLPolicy(net, deterministic=True, seed=3, escape_stuck=StuckConfig(turns=None, steps=10))
    got = [policy.act(_obs(0), {}) for _ in range(10 + rl_policy.ESCAPE_STEPS + 2)]  # the goal never gets closer
    assert got[:10] == [Action.FORWARD] * 10  # step 10 is the 10th without progress
    assert len(set(got[10:10 + rl_policy.ESCAPE_STEPS])) > 1  # sampled
    assert got[10 + rl_policy.ESCAPE_STEPS:] == [Action.FORWARD] * 2  # argmax again, counting afresh from step 10
    plain = rl_policy.RLPolicy(net, deterministic=True)
    assert [plain.act(_obs(0), {}) for _ in range(30)] == [Action.FORWARD] * 30


def test_stuck_detector_counts_turns_and_progress():
    from huma.policies.stuck import StuckConfig, StuckDetector

    d = StuckDetector(StuckConfig(turns=3, steps=4))
    for _ in range(3):
        d.observe(5.0)
        d.executed(Action.LEFT)
    assert d.stuck and d.turns_in_place == 3
    d.restart()
    assert not d.stuck
    for k in range(4):
        d.observe(5.0 - 0.1 * k)  # closer by 10 cm a step: progress
        d.executed(Action.FORWARD)
    assert not d.stuck
    for _ in range(4):
        d.observe(4.7)
    assert d.stuck
    with pytest.raises(HumaError, match="turns"):
        StuckConfig(turns=0)


def test_escape_never_samples_stop(tiny):
    from huma.policies.stuck import StuckConfig

    torch.manual_seed(0)
    net = rl.PointNavNet(tiny)
    with torch.no_grad():
        net.actor.weight.zero_()
        net.actor.bias.copy_(torch.tensor([0.0, 0.1, 0.0, 0.0]))  # STOP about as likely as a turn
    policy = rl_policy.RLPolicy(net, deterministic=True, seed=3, escape_stuck=StuckConfig(turns=None, steps=1))
    got = [policy.act(_obs(0), {}) for _ in range(100)]  # stuck again one step after each escape
    assert Action.STOP not in got and {Action.LEFT, Action.RIGHT} <= set(got)
    sampled = rl_policy.RLPolicy(net, deterministic=False, seed=3)  # plain sampling still may STOP
    assert Action.STOP in [sampled.act(_obs(0), {}) for _ in range(100)]
