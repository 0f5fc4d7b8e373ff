"""Qwen3-VL through transformers, from a local directory (or the local HF cache), offline.

Greedy decoding, an explicit pixel budget, the image-only processor, bf16 on CUDA. In
action-only mode generation stops as soon as n action tokens have been written (or at
``max_new_tokens``); in reasoning mode it runs to ``<|im_end|>``. An optional PEFT LoRA
adapter is applied on top, merged into the weights or kept separate.

The prompt lines follow the model's card (``huma.reasoning.card``): the model directory's, then
the adapter's, over the caller's ``ReasonerConfig``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from huma.reasoning import qwen
from huma.reasoning.card import PromptCardError, apply_card, card_file, prompt_card
from huma.reasoning.plan import parse_plan
from huma.reasoning.prompt import Prompt, Task
from huma.reasoning.reasoner import Completion, ImagePromptReasoner, ReasonerConfig, ReasonerError


@dataclass(frozen=True)
class TransformersConfig:
    model: str
    adapter: str | None = None
    merge_adapter: bool = True
    device: str = "auto"  # "cuda" when available, else "cpu"
    dtype: str = "auto"  # bfloat16 on CUDA, float32 on CPU
    min_pixels: int = qwen.DEFAULT_MIN_PIXELS
    max_pixels: int = qwen.DEFAULT_MAX_PIXELS
    max_new_tokens: int | None = None  # default: 8 per action (action-only) or 512 (other tasks)


def _resolve_device(device: str) -> str:
    import torch

    return ("cuda" if torch.cuda.is_available() else "cpu") if device == "auto" else device


def _plan_length_stop(tokenizer, prompt_length: int, n_actions: int):
    """A stopping criterion: stop once the new text holds ``n_actions`` parseable tokens."""
    import torch
    from transformers import StoppingCriteria

    class PlanComplete(StoppingCriteria):
        def __call__(self, input_ids, scores, **kwargs):
            done = [
                parse_plan(tokenizer.decode(row[prompt_length:], skip_special_tokens=True), n_actions).complete
                for row in input_ids
            ]
            return torch.tensor(done, dtype=torch.bool, device=input_ids.device)

    return PlanComplete()


class TransformersReasoner(ImagePromptReasoner):
    name = "transformers"

    def __init__(self, backend: TransformersConfig, config: ReasonerConfig = ReasonerConfig()):
        self.backend = backend
        self.device = _resolve_device(backend.device)
        model_dir: Path = qwen.resolve_model_dir(backend.model)
        try:
            card = {**prompt_card(model_dir), **prompt_card(backend.adapter)}
        except PromptCardError as exc:
            raise ReasonerError(str(exc)) from None
        source = card_file(backend.adapter) or card_file(model_dir) or model_dir
        super().__init__(apply_card(config, card, str(source)))
        self.model_dir = model_dir
        self.processor = qwen.load_processor(model_dir)
        model = qwen.load_model(model_dir, self.device, backend.dtype)
        if backend.adapter:
            model = qwen.attach_adapter(model, backend.adapter, merge=backend.merge_adapter)
        self.model = model.eval()
        self.image_kwargs = qwen.image_size_kwargs(backend.min_pixels, backend.max_pixels)
        self.last_image_grid_thw: list[int] | None = None

    def processor_inputs(self, image: np.ndarray, prompt: Prompt):
        from PIL import Image

        text = self.processor.apply_chat_template(qwen.chat_messages(prompt), add_generation_prompt=True, tokenize=False)
        inputs = self.processor(
            images=[Image.fromarray(image)], text=[text], return_tensors="pt", images_kwargs=self.image_kwargs
        )
        return inputs.to(self.device)

    def complete(self, image: np.ndarray, prompt: Prompt, task: Task | None = None) -> Completion:
        import torch

        inputs = self.processor_inputs(image, prompt)
        self.last_image_grid_thw = inputs["image_grid_thw"][0].tolist()
        prompt_length = inputs["input_ids"].shape[1]
        n = self.config.n_actions
        action_mode = (task or self.config.mode.task) is Task.ACTION
        max_new = self.backend.max_new_tokens or (8 * n if action_mode else 512)
        tokenizer = self.processor.tokenizer
        stopping = [_plan_length_stop(tokenizer, prompt_length, n)] if action_mode else None
        with torch.inference_mode():
            out = self.model.generate(
                **inputs,
                max_new_tokens=max_new,
                do_sample=False,
                temperature=None,
                top_p=None,
                top_k=None,
                stopping_criteria=stopping,
                pad_token_id=tokenizer.pad_token_id,
                eos_token_id=tokenizer.eos_token_id,
            )
        new_tokens = out[0, prompt_length:]
        return Completion(
            text=tokenizer.decode(new_tokens, skip_special_tokens=True),
            prompt_tokens=int(prompt_length),
            completion_tokens=int(new_tokens.shape[0]),
        )

    def close(self) -> None:
        self.model = None
