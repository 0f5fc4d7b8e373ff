import json

import numpy as np
import pytest

from huma.actions import RL_ACTIONS
from huma.policies import make_policy
from huma.rl.policy import default_checkpoint_path
from huma.rl import checkpoint as ckpt

SHIPPED = default_checkpoint_path()
pytestmark = pytest.mark.skipif(not SHIPPED.is_file(), reason=f"no shipped RL weights at {SHIPPED}")


def test_shipped_weights_are_small_inference_only_and_record_their_recipe():
    assert SHIPPED.stat().st_size <= 20e6
    tensors, meta = ckpt.read_tensors(SHIPPED)
    assert tensors and all(k.startswith("net.") for k in tensors)
    assert json.loads(meta["net_config"])["name"] == "small"
    recipe = json.loads(meta["train_config"])
    # docs/rl.md, "The shipped small checkpoint": PS6, PPO from PS1 with seed 135, update 350
    assert recipe["algorithm"] == "ppo" and recipe["step_preset"] == "classic" and recipe["seed"] == 135
    assert recipe["reward.wrong_stop"] == 2.0 and recipe["init_from"].endswith("ppo_social_u1500.safetensors")
    assert json.loads(meta["source"]).endswith("ckpt.000350.safetensors")


def test_make_policy_rl_loads_the_shipped_weights_by_default():
    policy = make_policy("rl")
    policy.reset({})
    obs = {"depth": np.full((128, 128, 1), 0.3, np.float32), "pointgoal": np.array([4.0, 0.5], np.float32)}
    assert policy.act(obs, {}) in RL_ACTIONS


def test_the_rl_policy_escapes_stalls_by_default_but_not_inside_the_hybrid():
    assert make_policy("rl").stuck is not None  # argmax: the escape is on (the weights were chosen with it)
    assert make_policy("rl", escape_stuck=False).stuck is None
    assert make_policy("rl", deterministic=False).stuck is None  # sampling needs no escape
    hybrid = make_policy("huma", reasoner="teacher")
    assert hybrid.fast.stuck is None  # the hybrid's own stuck trigger asks the reasoner instead
