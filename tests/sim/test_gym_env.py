"""``huma/SocialNav-v0`` follows gymnasium's conventions: registered by ``import huma``."""

import os
import subprocess
import sys
from pathlib import Path

import huma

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
