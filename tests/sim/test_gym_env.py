"""``huma/SocialNav-v0`` follows gymnasium's conventions: registered by ``import huma``,
plain-data ``info`` (``check_env`` with default arguments), and ``gym.make_vec``."""

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import huma
from huma.sim.world import WorldState

SRC = str(Path(huma.__file__).resolve().parents[1])


def run_python(code: str) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter that imports this checkout's huma."""
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)


def test_import_huma_registers_the_env_cheaply_and_once():
    result = run_python(
        "import importlib, sys, warnings\n"
        "import huma\n"
        "import gymnasium as gym\n"
        "assert 'huma/SocialNav-v0' in gym.registry, 'import huma did not register the env'\n"
        "heavy = [m for m in ('torch', 'huma.sim.env', 'huma.sim.world', 'numba', 'cv2') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    importlib.reload(huma)\n"
        "assert not caught, [str(w.message) for w in caught]\n"
        "assert gym.make('huma/SocialNav-v0').unwrapped.spec.id == 'huma/SocialNav-v0'\n"
    )
    assert result.returncode == 0, result.stderr


def test_gym_make_imports_huma_by_module_prefix():
    """gymnasium >= 1.0 reads no plugin entry points: ``huma:`` makes it import the package."""
    result = run_python("import gymnasium as gym\nprint(type(gym.make('huma:huma/SocialNav-v0').unwrapped).__name__)")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "SocialNavEnv"


def test_check_env_passes_with_default_arguments():
    env = gym.make("huma/SocialNav-v0")
    check_env(env.unwrapped)
    with pytest.warns(UserWarning, match="different from the unwrapped version"):
        check_env(env)  # gymnasium only warns that the checker sees gym.make's wrappers


def test_policy_info_adds_the_world_state_that_info_leaves_out():
    env = gym.make("huma/SocialNav-v0").unwrapped
    obs, info = env.reset(seed=0)
    assert "world" not in info
    seen = env.policy_info(info)
    assert isinstance(seen["world"], WorldState) and "world" not in info
    assert np.array_equal(seen["world"].robot_position, info["robot_position"])
    _, _, _, _, info = env.step(1)
    assert "world" not in info and env.policy_info(info)["world"].steps == 1


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode):
    envs = gym.make_vec("huma/SocialNav-v0", num_envs=2, vectorization_mode=mode)
    try:
        if mode == "async":  # bounded waits: a stuck worker fails the test instead of hanging it
            envs.reset_async(seed=0)
            obs, infos = envs.reset_wait(timeout=60)
        else:
            obs, infos = envs.reset(seed=0)
        assert obs["depth"].shape == (2, 128, 128, 1) and obs["pointgoal"].shape == (2, 2)
        for _ in range(3):
            actions = np.array([1, 2])
            if mode == "async":
                envs.step_async(actions)
                obs, rewards, terminated, truncated, infos = envs.step_wait(timeout=60)
            else:
                obs, rewards, terminated, truncated, infos = envs.step(actions)
        assert rewards.shape == (2,) and terminated.shape == truncated.shape == (2,)
        assert "world" not in infos and infos["human_future"].shape[0] == 2
    finally:
        envs.close(**({"terminate": True} if mode == "async" else {}))
