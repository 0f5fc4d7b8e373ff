"""Count trainable parameters of the paper's LoRA on real Qwen3-VL configs, on the meta device.

Nothing is downloaded or allocated: the architecture is built from the public config values
under ``torch.device("meta")``. For Qwen3-VL-2B the paper's LoRA gives 17,432,576 trainable
parameters of 2,144,964,608 (0.81 %): per LLM layer q 65,536 + k 49,152 + v 49,152 +
o 65,536 + 3 x 131,072 (gate, up, down) = 622,592, times 28 layers.
"""

from __future__ import annotations

from dataclasses import dataclass

from huma.reasoning import qwen
from huma.reasoning.sft.train import LoraSettings

# Public config.json values of Qwen/Qwen3-VL-2B-Instruct.
MODEL_CONFIGS = {
    "qwen3-vl-2b": {
        "text_config": dict(
            vocab_size=151936, hidden_size=2048, intermediate_size=6144, num_hidden_layers=28,
            num_attention_heads=16, num_key_value_heads=8, head_dim=128, max_position_embeddings=262144,
            tie_word_embeddings=True,
            rope_parameters={"rope_type": "default", "rope_theta": 5e6, "mrope_section": [24, 20, 20],
                             "mrope_interleaved": True},
        ),
        "vision_config": dict(
            depth=24, hidden_size=1024, intermediate_size=4096, num_heads=16, patch_size=16,
            spatial_merge_size=2, temporal_patch_size=2, out_hidden_size=2048, num_position_embeddings=2304,
            deepstack_visual_indexes=[5, 11, 17],
        ),
        "image_token_id": 151655, "video_token_id": 151656, "vision_start_token_id": 151652,
        "vision_end_token_id": 151653, "tie_word_embeddings": True,
    },
}  # fmt: skip


@dataclass(frozen=True)
class ParamCount:
    trainable: int
    total: int

    @property
    def percent(self) -> float:
        return 100.0 * self.trainable / self.total

    def line(self) -> str:
        return f"trainable params: {self.trainable:,} || all params: {self.total:,} || trainable%: {self.percent:.4f}"


def model_config(name: str):
    if name not in MODEL_CONFIGS:
        raise ValueError(f"model config: expected one of {sorted(MODEL_CONFIGS)}, got {name!r}")
    return qwen.import_transformers().Qwen3VLConfig(**MODEL_CONFIGS[name])


def count_parameters(model) -> ParamCount:
    params = {id(p): p for p in model.parameters()}.values()  # tied weights once
    return ParamCount(sum(p.numel() for p in params if p.requires_grad), sum(p.numel() for p in params))


def build_on_meta(config, lora: LoraSettings | None):
    """The model on the meta device (no memory), with the LoRA applied unless ``lora`` is None."""
    import torch

    transformers = qwen.import_transformers()
    with torch.device("meta"):
        model = transformers.Qwen3VLForConditionalGeneration(config)
    return model if lora is None else qwen.import_peft().get_peft_model(model, lora.peft_config())


def lora_parameter_count(name: str = "qwen3-vl-2b", lora: LoraSettings = LoraSettings()) -> ParamCount:
    return count_parameters(build_on_meta(model_config(name), lora))
