"""Build a small random Qwen3-VL fully offline: config, tokenizer, chat template, processor.

Same topology as Qwen3-VL-2B (vision tower with deepstack mergers, interleaved M-RoPE text
model, tied embeddings), tiny widths. Tests and CPU demos use it; the shipped reasoner is the
``small`` preset trained on simulator data.

- Tokenizer: a byte-level BPE trained here with ``tokenizers`` using Qwen2's pre-tokeniser
  pipeline (NFC -> regex split -> byte level), on huma's own prompts and answers, plus the
  Qwen chat/vision special tokens. Ids differ from the real model's; the config reads them
  from the tokenizer.
- Chat template: huma's own ChatML template (``<|im_start|>role\\n ... <|im_end|>\\n``; an image
  part renders as ``<|vision_start|><|image_pad|><|vision_end|>``, which the processor expands).
- Initialisation: ``initializer_range`` 0.3 and embeddings drawn with std 0.5. With the usual
  0.02 the tied embeddings bound the logits to about +-1.3 and a LoRA on a frozen tiny model
  cannot fit (docs/vlm.md, "Tiny models"); the real model does not need this.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from huma.actions import Action
from huma.reasoning.qwen import image_only_processor_class, import_transformers, make_servable, pil_image_processor

PRETOKENIZE_REGEX = (
    r"(?i:'s|'t|'re|'ve|'m|'ll|'d)|[^\r\n\p{L}\p{N}]?\p{L}+|\p{N}| ?[^\s\p{L}\p{N}]+[\r\n]*|\s*[\r\n]+|\s+(?!\S)|\s+"
)
SPECIAL_TOKENS = [
    "<|endoftext|>", "<|im_start|>", "<|im_end|>", "<|object_ref_start|>", "<|object_ref_end|>",
    "<|box_start|>", "<|box_end|>", "<|quad_start|>", "<|quad_end|>", "<|vision_start|>",
    "<|vision_end|>", "<|vision_pad|>", "<|image_pad|>", "<|video_pad|>",
]  # fmt: skip

CHAT_TEMPLATE = (
    r"{% for message in messages %}{{ '<|im_start|>' + message['role'] + '\n' }}"
    r"{% if message['content'] is string %}{{ message['content'] }}"
    r"{% else %}{% for part in message['content'] %}"
    r"{% if part['type'] in ['image', 'image_url'] %}{{ '<|vision_start|><|image_pad|><|vision_end|>' }}"
    r"{% elif part['type'] == 'text' %}{{ part['text'] }}{% endif %}"
    r"{% endfor %}{% endif %}{{ '<|im_end|>\n' }}{% endfor %}"
    r"{% if add_generation_prompt %}{{ '<|im_start|>assistant\n' }}{% endif %}"
)


@dataclass(frozen=True)
class TinySpec:
    """Widths of the random model; every other setting follows the real 2B."""

    hidden: int = 64
    intermediate: int = 128
    layers: int = 2
    heads: int = 4
    kv_heads: int = 2
    vision_hidden: int = 32
    vision_intermediate: int = 64
    vision_depth: int = 2
    vision_heads: int = 2
    vocab_size: int = 400
    initializer_range: float = 0.3
    embedding_std: float = 0.5

    @property
    def head_dim(self) -> int:
        return self.hidden // self.heads


PRESETS = {
    "tiny": TinySpec(),
    "small": TinySpec(hidden=256, intermediate=512, layers=4, heads=4, kv_heads=2,
                      vision_hidden=128, vision_intermediate=256, vision_depth=4, vision_heads=4,
                      vocab_size=1024, initializer_range=0.02, embedding_std=0.02),
}  # fmt: skip


def tokenizer_corpus(seed: int = 0, samples: int = 400) -> list[str]:
    """huma's own prompts and plans in varied telemetry, the text the reasoner will read and write."""
    from huma.reasoning.prompt import Task, Telemetry, build_prompt
    from huma.reasoning.templates import full_answer_examples

    rng = np.random.default_rng(seed)
    texts = []
    for i, task in zip(range(samples), itertools.cycle(list(Task))):
        tel = Telemetry(float(rng.uniform(0, 12)), float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(0.2, 6)))
        prompt = build_prompt(tel, int(rng.integers(1, 9)), task)
        plan = " ".join(Action(int(a)).token for a in rng.integers(0, len(Action), 8))
        texts += [prompt.system if i % 50 == 0 else "", prompt.user, plan]
    return [t for t in texts if t] + full_answer_examples(seed)


def train_tokenizer(vocab_size: int, corpus: list[str]):
    """Byte-level BPE with Qwen2's pre-tokeniser, wrapped as a transformers tokenizer."""
    transformers = import_transformers()
    from tokenizers import Regex, Tokenizer, decoders, models, normalizers, pre_tokenizers, trainers

    bpe = Tokenizer(models.BPE(unk_token=None, byte_fallback=False))
    bpe.normalizer = normalizers.NFC()
    bpe.pre_tokenizer = pre_tokenizers.Sequence(
        [
            pre_tokenizers.Split(Regex(PRETOKENIZE_REGEX), behavior="isolated"),
            pre_tokenizers.ByteLevel(add_prefix_space=False, use_regex=False),
        ]
    )
    bpe.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=vocab_size,
        special_tokens=["<|endoftext|>"],
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
        show_progress=False,
    )
    bpe.train_from_iterator(corpus, trainer)
    bpe.add_special_tokens(SPECIAL_TOKENS)
    return transformers.PreTrainedTokenizerFast(
        tokenizer_object=bpe,
        eos_token="<|im_end|>",
        pad_token="<|endoftext|>",
        clean_up_tokenization_spaces=False,
        model_max_length=32768,
    )


def tiny_config(spec: TinySpec, tokenizer):
    """A ``Qwen3VLConfig`` with ``spec``'s widths; the token ids come from ``tokenizer``."""
    transformers = import_transformers()
    half = spec.head_dim // 2  # sum(mrope_section) must equal head_dim / 2
    mrope = [half - 2 * (half // 4), half // 4, half // 4]
    ids = {name: tokenizer.convert_tokens_to_ids(tok) for name, tok in [
        ("image_token_id", "<|image_pad|>"), ("video_token_id", "<|video_pad|>"),
        ("vision_start_token_id", "<|vision_start|>"), ("vision_end_token_id", "<|vision_end|>"),
    ]}  # fmt: skip
    text = dict(
        vocab_size=len(tokenizer),
        hidden_size=spec.hidden,
        intermediate_size=spec.intermediate,
        num_hidden_layers=spec.layers,
        num_attention_heads=spec.heads,
        num_key_value_heads=spec.kv_heads,
        head_dim=spec.head_dim,
        max_position_embeddings=4096,
        initializer_range=spec.initializer_range,
        tie_word_embeddings=True,
        rope_parameters={"rope_type": "default", "rope_theta": 5e6, "mrope_section": mrope, "mrope_interleaved": True},
        eos_token_id=tokenizer.eos_token_id,
        pad_token_id=tokenizer.pad_token_id,
    )
    vision = dict(
        depth=spec.vision_depth,
        hidden_size=spec.vision_hidden,
        intermediate_size=spec.vision_intermediate,
        num_heads=spec.vision_heads,
        patch_size=16,
        spatial_merge_size=2,
        temporal_patch_size=2,
        out_hidden_size=spec.hidden,
        num_position_embeddings=64,
        deepstack_visual_indexes=list(range(min(spec.layers, spec.vision_depth)))[:3],
        initializer_range=spec.initializer_range,
    )
    return transformers.Qwen3VLConfig(text_config=text, vision_config=vision, tie_word_embeddings=True, **ids)


def build_tiny(out_dir: str | Path, preset: str | TinySpec = "tiny", seed: int = 0) -> Path:
    """Write a random Qwen3-VL + tokenizer + image-only processor to ``out_dir`` (safetensors), servable
    by ``transformers serve`` (``qwen.make_servable``)."""
    import torch

    transformers = import_transformers()
    if not isinstance(preset, TinySpec) and preset not in PRESETS:
        raise ValueError(f"preset: expected one of {sorted(PRESETS)}, got {preset!r}")
    spec = preset if isinstance(preset, TinySpec) else PRESETS[preset]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tokenizer = train_tokenizer(spec.vocab_size, tokenizer_corpus(seed))
    tokenizer.chat_template = CHAT_TEMPLATE
    torch.manual_seed(seed)
    model = transformers.Qwen3VLForConditionalGeneration(tiny_config(spec, tokenizer))
    with torch.no_grad():
        model.get_input_embeddings().weight.normal_(0.0, spec.embedding_std)
    model.generation_config.eos_token_id = tokenizer.eos_token_id
    model.generation_config.pad_token_id = tokenizer.pad_token_id
    model.generation_config.do_sample = False
    model.save_pretrained(out)
    image_processor = pil_image_processor(
        size={"shortest_edge": 65536, "longest_edge": 16777216},
        patch_size=16,
        temporal_patch_size=2,
        merge_size=2,
        image_mean=[0.5, 0.5, 0.5],
        image_std=[0.5, 0.5, 0.5],
    )
    processor = image_only_processor_class()(image_processor=image_processor, tokenizer=tokenizer, chat_template=CHAT_TEMPLATE)
    processor.save_pretrained(out)
    make_servable(out)
    return out
