import json
import subprocess
import sys

import numpy as np
import pytest

from huma.reasoning import Mode, PlanStatus, ReasonerConfig, ReasonerError

pytest.importorskip("transformers", reason="the [vlm] extra (transformers) is not installed")
from huma.reasoning.backends.transformers_backend import TransformersConfig, TransformersReasoner  # noqa: E402


def observation(seed=0):
    rng = np.random.default_rng(seed)
    return {
        "depth": rng.random((96, 96, 1), dtype=np.float32),
        "pointgoal": np.array([3.0, 0.4], np.float32),
        "closest_human": np.array([0.8], np.float32),
    }


def test_tiny_generate_end_to_end_action_and_reasoning(tiny_dir):
    action = TransformersReasoner(TransformersConfig(str(tiny_dir)), ReasonerConfig(n_actions=8))
    res = action.reason(observation())
    assert res.backend == "transformers" and res.plan.raw == res.raw_text
    assert res.prompt_tokens > 50 and 0 < res.completion_tokens <= 64
    assert action.last_image_grid_thw == [1, 8, 8]  # 96x96 upscaled to 128x128: 8x8 patches -> 16 tokens
    assert action.reason(observation()).raw_text == res.raw_text  # greedy: deterministic
    reasoning = TransformersReasoner(
        TransformersConfig(str(tiny_dir), max_new_tokens=12), ReasonerConfig(mode=Mode.REASONING)
    )
    assert reasoning.reason(observation()).completion_tokens == 12
    assert res.plan.status in set(PlanStatus)


def test_saved_processor_reloads_with_image_only_class(tiny_dir):
    from huma.reasoning.qwen import load_processor

    proc = load_processor(tiny_dir)
    assert not hasattr(proc, "video_processor")
    assert json.loads((tiny_dir / "processor_config.json").read_text())["processor_class"] == "Qwen3VLImageOnlyProcessor"


def test_missing_model_dir_and_model_without_vision(tmp_path):
    with pytest.raises(ReasonerError, match="not a directory"):
        TransformersReasoner(TransformersConfig(str(tmp_path / "nope")))
    with pytest.raises(ReasonerError, match="not found locally"):
        TransformersReasoner(TransformersConfig("Nobody/not-a-cached-model"))
    (tmp_path / "config.json").write_text(json.dumps({"model_type": "qwen3", "hidden_size": 8}))
    (tmp_path / "tokenizer.json").write_text("{}")
    with pytest.raises(ReasonerError, match="not a Qwen3-VL"):
        TransformersReasoner(TransformersConfig(str(tmp_path)))


def test_import_huma_reasoning_does_not_import_transformers():
    code = "import sys, huma.reasoning, huma.reasoning.plan; print('transformers' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "False"


def test_autoprocessor_gets_the_image_only_processor_and_the_in_process_inputs(tiny_dir, tmp_path, monkeypatch):
    """What ``transformers serve DIR --trust-remote-code`` does with a saved directory: ``AutoProcessor``
    loads huma's processor (not a bare tokenizer, which drops the image), and the chat template
    applied to an OpenAI-style image part gives the in-process token ids and pixels."""
    import torch
    from transformers import AutoProcessor, dynamic_module_utils

    from huma.reasoning.backends.openai_backend import png_data_url
    from huma.reasoning.qwen import serving_problems

    monkeypatch.setattr(dynamic_module_utils, "HF_MODULES_CACHE", str(tmp_path / "modules"))
    monkeypatch.setattr(sys, "path", list(sys.path))
    assert serving_problems(tiny_dir) == []
    with pytest.raises(ValueError, match="trust_remote_code"):
        AutoProcessor.from_pretrained(tiny_dir, trust_remote_code=False)
    served = AutoProcessor.from_pretrained(tiny_dir, trust_remote_code=True)
    assert type(served).__name__ == "Qwen3VLImageOnlyProcessor" and served.image_processor is not None
    reasoner = TransformersReasoner(TransformersConfig(str(tiny_dir)))
    for seed in (0, 1):
        image, prompt = reasoner.build_inputs(observation(seed))
        image = image[: 60 + 100 * seed]  # 60x96 and 96x96 px: both scaled up into the pixel budget
        expected = reasoner.processor_inputs(image, prompt)
        messages = [{"role": "system", "content": [{"type": "text", "text": prompt.system}]},
                    {"role": "user", "content": [{"type": "image", "url": png_data_url(image)},
                                                 {"type": "text", "text": prompt.user}]}]
        got = served.apply_chat_template(messages, add_generation_prompt=True, tokenize=True, return_dict=True,
                                         return_tensors="pt")
        assert torch.equal(got["input_ids"], expected["input_ids"])
        assert torch.equal(got["image_grid_thw"], expected["image_grid_thw"])
        assert torch.equal(got["pixel_values"], expected["pixel_values"])


def test_the_shipped_reasoners_are_servable():
    from pathlib import Path

    from huma.hybrid.reasoners import SHIPPED_REASONERS, shipped_reasoner_dir
    from huma.reasoning import image_only_processor
    from huma.reasoning.qwen import SERVED_PROCESSOR, serving_problems

    source = Path(image_only_processor.__file__).read_text()
    for policy in SHIPPED_REASONERS:
        directory = shipped_reasoner_dir(policy)
        assert serving_problems(directory) == []
        assert (directory / f"{SERVED_PROCESSOR}.py").read_text() == source  # the copy is not stale


def test_serving_problems_name_what_a_server_would_show_differently(tmp_path):
    from huma.reasoning.qwen import make_servable, serving_problems

    with pytest.raises(FileNotFoundError, match="no processor config"):
        make_servable(tmp_path)
    stock = {"image_processor": {"size": {"shortest_edge": 65536, "longest_edge": 16777216}},
             "processor_class": "Qwen3VLImageOnlyProcessor"}  # as huma saved models before make_servable
    (tmp_path / "processor_config.json").write_text(json.dumps(stock))
    problems = serving_problems(tmp_path)
    assert len(problems) == 2 and "drops the image" in problems[0] and "resizes images to" in problems[1]
    make_servable(tmp_path)
    assert serving_problems(tmp_path) == [] and (tmp_path / "image_only_processor.py").is_file()
