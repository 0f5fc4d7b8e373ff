import json

import pytest
import torch

from huma.cli.main import main
from huma.rl import net as rl
from huma.rl import checkpoint as ckpt
from huma.rl.soup import average_networks, normalised_coefficients


def _net(cfg: rl.NetConfig, seed: int) -> rl.PointNavNet:
    torch.manual_seed(seed)
    return rl.PointNavNet(cfg)


def test_soup_is_the_weighted_mean_of_every_weight(tmp_path, tiny):
    a, b = _net(tiny, 0), _net(tiny, 1)
    pa = ckpt.save_inference(tmp_path / "a.safetensors", a)
    pb = ckpt.save_inference(tmp_path / "b.safetensors", b)
    mixed = average_networks([pa, pb], [1.0, 3.0])  # scaled to 0.25 / 0.75
    for key, value in mixed.state_dict().items():
        expected = 0.25 * a.state_dict()[key] + 0.75 * b.state_dict()[key]
        assert torch.allclose(value, expected, atol=1e-6), key
    ends = average_networks([pa, pb], [0.0, 1.0]).state_dict()
    assert all(torch.equal(ends[k], b.state_dict()[k]) for k in ends)


def test_soup_command_writes_a_loadable_checkpoint_with_its_recipe(tmp_path, tiny, capsys):
    paths = [ckpt.save_inference(tmp_path / f"{i}.safetensors", _net(tiny, i)) for i in range(3)]
    out = tmp_path / "soup.safetensors"
    assert main(["rl", "soup", *map(str, paths), "--out", str(out)]) == 0
    assert "0.333 ×" in capsys.readouterr().out
    net = ckpt.load_inference(out)
    assert net.cfg == tiny
    recipe = json.loads(ckpt.read_tensors(out)[1]["soup"])
    assert [r["checkpoint"] for r in recipe] == list(map(str, paths))
    assert sum(r["coefficient"] for r in recipe) == pytest.approx(1.0)


def test_soup_refuses_other_architectures_and_bad_coefficients(tmp_path, tiny):
    pa = ckpt.save_inference(tmp_path / "tiny.safetensors", _net(tiny, 0))
    pb = ckpt.save_inference(tmp_path / "small.safetensors", rl.PointNavNet(rl.NET_CONFIGS["small"]))
    with pytest.raises(ckpt.CheckpointError, match="small.safetensors.*does not match"):
        average_networks([pa, pb])
    with pytest.raises(ckpt.CheckpointError, match="at least two"):
        average_networks([pa])
    for bad in ([0.5], [1.0, -1.0], [0.0, 0.0], [float("nan"), 1.0]):
        with pytest.raises(ckpt.CheckpointError, match="--coefficients"):
            normalised_coefficients(bad, 2)
