import pickle

import pytest
import torch

from huma.rl import net as rl
from huma.rl import checkpoint as ckpt


def _outputs(net: rl.PointNavNet) -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    depth, goal = torch.rand(2, 32, 32, 1, generator=g), torch.rand(2, 2, generator=g)
    with torch.no_grad():
        return net(depth, goal, torch.tensor([1, 2]), torch.ones(2), net.initial_hidden(2)).logits


def test_inference_round_trip_rebuilds_the_config_and_has_no_aux_heads(tmp_path, tiny):
    net = rl.PointNavNet(tiny)
    path = ckpt.save_inference(tmp_path / "w.safetensors", net)
    tensors, meta = ckpt.read_tensors(path)
    assert all(k.startswith("net.") for k in tensors)
    loaded = ckpt.load_inference(path)
    assert loaded.cfg == tiny
    assert torch.equal(_outputs(net), _outputs(loaded))


def test_another_architecture_fails_naming_the_mismatched_keys(tmp_path, tiny):
    path = ckpt.save_inference(tmp_path / "tiny.safetensors", rl.PointNavNet(tiny))
    with pytest.raises(ckpt.CheckpointError) as e:
        ckpt.load_inference(path, expected=rl.NET_CONFIGS["small"])
    msg = str(e.value)
    assert "tiny.safetensors" in msg and "does not match" in msg
    assert "encoder.backbone" in msg  # names the keys
    assert "missing keys" in msg and "shape mismatches" in msg


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ckpt.CheckpointError, match="no such checkpoint file"):
        ckpt.load_inference(tmp_path / "absent.safetensors")


class _Trap:
    """Unpickling this would create a marker file."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def test_a_pickle_is_rejected_and_never_unpickled(tmp_path):
    marker = tmp_path / "unpickled"
    bad = tmp_path / "weights.pth"
    bad.write_bytes(pickle.dumps(_Trap(marker)))
    with pytest.raises(ckpt.CheckpointError, match="not a readable safetensors file"):
        ckpt.load_inference(bad)
    assert not marker.exists()


def test_a_safetensors_file_without_huma_metadata_is_rejected(tmp_path):
    from safetensors.torch import save_file

    path = tmp_path / "other.safetensors"
    save_file({"x": torch.zeros(2)}, str(path))
    with pytest.raises(ckpt.CheckpointError, match="net_config"):
        ckpt.load_inference(path)


def test_training_checkpoint_restores_weights_optimizer_and_rng(tmp_path, tiny):
    torch.manual_seed(0)
    net, aux = rl.PointNavNet(tiny), rl.AuxHeads(tiny.hidden_size, rl.AuxConfig())
    params = list(net.parameters()) + list(aux.parameters())
    opt = torch.optim.Adam(params, lr=1e-3)
    out = net(torch.rand(2, 32, 32, 1), torch.rand(2, 2), torch.zeros(2), torch.ones(2), net.initial_hidden(2))
    (out.logits.sum() + out.value.sum()).backward()
    opt.step()
    state = ckpt.TrainingState(counters={"update": 3, "env_steps": 99, "episodes": 2},
                               hyperparameters={"a": 1}, torch_rng={"torch": torch.get_rng_state()})
    path = ckpt.save_training(tmp_path, 3, net, aux, opt, state, aux_config=None)
    assert ckpt.latest_checkpoint(tmp_path) == path

    net2, aux2 = rl.PointNavNet(tiny), rl.AuxHeads(tiny.hidden_size, rl.AuxConfig())
    opt2 = torch.optim.Adam(list(net2.parameters()) + list(aux2.parameters()), lr=1e-3)
    back = ckpt.load_training(path, net2, aux2, opt2)
    assert back.counters == state.counters
    assert torch.equal(back.torch_rng["torch"], state.torch_rng["torch"])
    assert torch.equal(_outputs(net), _outputs(net2))
    s1, s2 = opt.state_dict()["state"], opt2.state_dict()["state"]
    assert s1.keys() == s2.keys()
    assert all(torch.equal(s1[k]["exp_avg"], s2[k]["exp_avg"]) for k in s1)
    # The training file also loads as inference weights.
    assert torch.equal(_outputs(ckpt.load_inference(path)), _outputs(net))


def test_hyperparameter_diff_lists_every_difference():
    diffs = ckpt.diff_hyperparameters({"ppo.lr": 2.5e-4, "seed": 0, "layers": [1, 2]},
                                      {"ppo.lr": 1e-3, "seed": 0, "layers": (1, 2), "new": True})
    assert diffs == ["new: '<absent>' -> True", "ppo.lr: 0.00025 -> 0.001"]


def _hostile(tmp_path, tiny, **fields):
    import dataclasses
    import json

    from safetensors.torch import save_file

    path = tmp_path / "hostile.safetensors"
    meta = {"format": ckpt.FORMAT, "kind": "inference", "net_config": json.dumps({**dataclasses.asdict(tiny), **fields})}
    save_file({"net.actor.weight": torch.zeros(4, 32)}, str(path), metadata=meta)
    return path


@pytest.mark.parametrize("fields, named", [({"hidden_size": 40000}, "'hidden_size' must be an integer in 1..2048"),
                                           ({"layers": [1, 1, 1, 10**6]}, "'layers' must be integers in 1..8"),
                                           ({"rnn_layers": True}, "'rnn_layers' must be an integer"),
                                           ({"block": "huge"}, "'block' must be one of basic, bottleneck"),
                                           ({"ngroups": 3}, "'ngroups' must divide base_planes"),
                                           ({"name": "x" * 1000}, "'name' must be a text")])
def test_hostile_metadata_is_refused_before_any_network_is_built(tmp_path, tiny, monkeypatch, fields, named):
    monkeypatch.setattr(ckpt, "PointNavNet", lambda cfg: pytest.fail("built a network from hostile metadata"))
    with pytest.raises(ckpt.CheckpointError, match="hostile.safetensors: bad 'net_config' metadata") as e:
        ckpt.load_inference(_hostile(tmp_path, tiny, **fields))
    assert named in str(e.value)


def test_every_net_config_field_has_a_bound():
    import dataclasses

    assert {f.name for f in dataclasses.fields(rl.NetConfig)} == set(rl.NET_CONFIG_LIMITS) | {"name"}
    for preset in rl.NET_CONFIGS.values():
        assert rl.NetConfig.from_dict(preset.to_dict()) == preset  # the shipped shapes are inside the bounds


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_weights_are_refused_naming_the_file_and_tensor(tmp_path, tiny, bad):
    net = rl.PointNavNet(tiny)
    with torch.no_grad():
        net.actor.weight.fill_(bad)
    path = ckpt.save_inference(tmp_path / "diverged.safetensors", net)
    with pytest.raises(ckpt.CheckpointError, match=r"diverged.safetensors: tensor 'net.actor.weight' holds non-finite"):
        ckpt.load_inference(path)
