import numpy as np
import pytest

from huma.actions import Action
from huma.reasoning.plan import format_plan


@pytest.fixture(scope="session", autouse=True)
def one_torch_thread():
    """The CI box has 2 shared cores: one thread avoids OpenMP over-subscription (10x slower)."""
    try:
        import torch
    except ImportError:
        return
    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def tiny_dir(tmp_path_factory):
    """A tiny random Qwen3-VL built once per test session (about 5 s)."""
    pytest.importorskip("transformers", reason="the [vlm] extra (transformers) is not installed")
    from huma.reasoning.sft.tiny import build_tiny

    return build_tiny(tmp_path_factory.mktemp("tiny") / "model", preset="tiny", seed=0)


def make_samples(root, n, seed=0, system=""):
    """``n`` fused images (a box at a random column) with short prompts and random 8-action plans."""
    import cv2

    from huma.reasoning.sft.data import Sample
    from huma.reasoning.fuse import fuse

    rng = np.random.default_rng(seed)
    samples = []
    for i in range(n):
        depth = np.full((64, 64, 1), 0.7, np.float32)
        x = int(rng.integers(5, 40))
        depth[10:50, x : x + 20] = rng.uniform(0.05, 0.4)
        image = fuse(depth, np.array([rng.uniform(1, 8), rng.uniform(-2, 2)]))
        path = root / f"img{i}.png"
        cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        plan = tuple(Action(int(a)) for a in rng.integers(0, len(Action), 8))
        samples.append(
            Sample(id=f"s{i}", image=path.resolve(), system=system, user=f"Goal {i}.", answer=format_plan(plan),
                   plan=plan, scene=f"scene{i % 2}")
        )  # fmt: skip
    return samples
