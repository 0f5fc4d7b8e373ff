import json

import numpy as np
import pytest

from huma.actions import RL_ACTIONS
from huma.policies import make_policy
from huma.policies.rl import default_checkpoint_path
from huma.rl import checkpoint as ckpt

SHIPPED = default_checkpoint_path()
pytestmark = pytest.mark.skipif(not SHIPPED.is_file(), reason=f"no shipped RL weights at {SHIPPED}")


def test_shipped_weights_are_small_inference_only_and_record_their_recipe():
    assert SHIPPED.stat().st_size <= 20e6
    tensors, meta = ckpt.read_tensors(SHIPPED)
    assert tensors and all(k.startswith("net.") for k in tensors)
    assert json.loads(meta["net_config"])["name"] == "small"
    recipe = json.loads(meta["train_config"])
    assert recipe["step_preset"] == "classic" and recipe["seed"] == 2  # docs/rl.md: phase B, seed 2
    assert json.loads(meta["source"]).endswith("ckpt.000196.safetensors")


def test_make_policy_rl_loads_the_shipped_weights_by_default():
    policy = make_policy("rl")
    policy.reset({})
    obs = {"depth": np.full((128, 128, 1), 0.3, np.float32), "pointgoal": np.array([4.0, 0.5], np.float32)}
    assert policy.act(obs, {}) in RL_ACTIONS
