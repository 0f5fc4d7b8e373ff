"""Supervised fine-tuning of Qwen3-VL on reasoner data: LoRA (paper defaults) or full.

Paper defaults (HUMA, section 4): LoRA r = 16, alpha = 32, dropout 0.05, no bias, on the
attention and feed-forward projections q/k/v/o/gate/up/down (LLM only; the suffixes do not
match the vision tower), per-device batch 1, gradient accumulation 8, warm-up ratio 0.1. The
learning rate and epochs are not stated; ``TrainConfig`` holds every hyper-parameter.

Loss is completion-only: the labels are -100 over the prompt (system + image tokens + user +
``<|im_start|>assistant\\n``, with any earlier turns of the sample's history between them) and
over padding, so the loss covers exactly the answer and the closing ``<|im_end|>\\n``. The
loop is a plain AdamW loop with a linear warm-up / linear decay schedule:

    lr(t) = lr * t / w              for t < w = ceil(warmup_ratio * T)
    lr(t) = lr * (T - t) / (T - w)  otherwise

Checkpoints (``OUT/checkpoint-<step>``: trainable weights in safetensors, optimizer, scheduler
and RNG state loaded with ``weights_only=True``, ``state.json``) are written every
``save_every`` optimizer steps and at the end; the last two are kept, and a rerun with the same
OUT resumes from the newest. The data order is a seeded permutation per epoch and the RNG state
is restored, so a resumed run ends with the same weights as an uninterrupted one.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from huma.reasoning import qwen
from huma.reasoning.card import card_from_user_texts, write_prompt_card
from huma.reasoning.sft.data import Sample
from huma.reasoning.prompt import Prompt

LORA_TARGETS = ("q_proj", "k_proj", "v_proj", "o_proj", "gate_proj", "up_proj", "down_proj")


@dataclass(frozen=True)
class LoraSettings:
    r: int = 16
    alpha: int = 32
    dropout: float = 0.05
    bias: str = "none"
    target_modules: tuple[str, ...] = LORA_TARGETS

    def peft_config(self):
        peft = qwen.import_peft()
        return peft.LoraConfig(
            r=self.r,
            lora_alpha=self.alpha,
            lora_dropout=self.dropout,
            bias=self.bias,
            target_modules=list(self.target_modules),
            task_type="CAUSAL_LM",
        )


@dataclass(frozen=True)
class TrainConfig:
    model: str
    out: str
    full_finetune: bool = False
    lora: LoraSettings = field(default_factory=LoraSettings)
    learning_rate: float = 2e-4
    epochs: float = 1.0
    max_steps: int | None = None  # optimizer steps; overrides epochs
    batch_size: int = 1  # per device
    grad_accum: int = 8
    warmup_ratio: float = 0.1
    weight_decay: float = 0.0
    max_grad_norm: float = 1.0
    save_every: int = 50
    log_every: int = 10
    seed: int = 0
    min_pixels: int = qwen.DEFAULT_MIN_PIXELS
    max_pixels: int = qwen.DEFAULT_MAX_PIXELS
    device: str = "auto"
    save_dtype: str = "float32"  # dtype of a saved full model (bfloat16 halves the file)


def chat_messages(sample: Sample, with_answer: bool) -> list[dict[str, Any]]:
    """The sample's dialogue: its history (the image in the first user turn), then its question
    and, ``with_answer``, its answer (the only turn the loss covers)."""
    turns = [*sample.history, (sample.user, sample.answer if with_answer else None)]
    messages = qwen.chat_messages(Prompt(sample.system, turns[0][0]), turns[0][1])
    for user, answer in turns[1:]:
        messages.append({"role": "user", "content": [{"type": "text", "text": user}]})
        if answer is not None:
            messages.append({"role": "assistant", "content": [{"type": "text", "text": answer}]})
    return messages


def _chat(processor, sample: Sample, with_answer: bool) -> str:
    messages = chat_messages(sample, with_answer)
    return processor.apply_chat_template(messages, add_generation_prompt=not with_answer, tokenize=False)


def collate(processor, samples: list[Sample], image_kwargs: dict[str, Any], images: list | None = None):
    """Batch samples for SFT: right-padded ids, the processor's vision tensors, masked labels."""
    from PIL import Image

    pil = images or [Image.fromarray(s.load_image()) for s in samples]
    prompts = [_chat(processor, s, with_answer=False) for s in samples]
    fulls = [_chat(processor, s, with_answer=True) for s in samples]
    for s, p, f in zip(samples, prompts, fulls):
        if not f.startswith(p):
            raise ValueError(f"sample {s.id}: the chat template does not render the prompt as a prefix of the dialogue")
    processor.tokenizer.padding_side = "right"
    batch = processor(images=pil, text=fulls, return_tensors="pt", padding=True, images_kwargs=image_kwargs)
    labels = batch["input_ids"].clone()
    for i, (img, prompt) in enumerate(zip(pil, prompts)):
        prompt_len = processor(images=[img], text=[prompt], return_tensors="pt", images_kwargs=image_kwargs)[
            "input_ids"
        ].shape[1]
        labels[i, :prompt_len] = -100
    labels[batch["attention_mask"] == 0] = -100
    batch["labels"] = labels
    return batch


def load_for_training(config: TrainConfig):
    """Base model (+ fresh LoRA unless full fine-tuning), processor, device."""
    import torch

    device = ("cuda" if torch.cuda.is_available() else "cpu") if config.device == "auto" else config.device
    model_dir = qwen.resolve_model_dir(config.model)
    processor = qwen.load_processor(model_dir)
    model = qwen.load_model(model_dir, device, "float32")
    if config.full_finetune:
        model.requires_grad_(True)
    else:
        model = qwen.import_peft().get_peft_model(model, config.lora.peft_config())
    return model.train(), processor, device


def trainable_state(model) -> dict:
    return {n: p.detach().contiguous().cpu() for n, p in model.named_parameters() if p.requires_grad}


def _schedule(total: int, warmup_ratio: float):
    warmup = max(1, math.ceil(warmup_ratio * total)) if warmup_ratio > 0 else 0

    def factor(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        return max(0.0, (total - step) / max(1, total - warmup))

    return factor


KEEP_CHECKPOINTS = 2


def checkpoints(out: Path) -> list[Path]:
    """Complete checkpoints in ``out``, oldest first."""
    found = [p for p in out.glob("checkpoint-*") if (p / "state.json").is_file() and p.name[11:].isdigit()]
    return sorted(found, key=lambda p: int(p.name[11:]))


def _save_checkpoint(out: Path, model, optimizer, scheduler, step: int, config: TrainConfig) -> None:
    import shutil

    import torch
    from safetensors.torch import save_file

    ckpt = out / f"checkpoint-{step}"
    shutil.rmtree(ckpt, ignore_errors=True)
    ckpt.mkdir(parents=True)
    save_file(trainable_state(model), str(ckpt / "trainable.safetensors"))
    torch.save(
        {"optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(), "rng": torch.get_rng_state()},
        ckpt / "optimizer.pt",
    )
    (ckpt / "state.json").write_text(json.dumps({"step": step, "config": asdict(config)}, indent=1))  # written last
    for old in checkpoints(out)[:-KEEP_CHECKPOINTS]:
        shutil.rmtree(old)


def _load_checkpoint(ckpt: Path, model, optimizer, scheduler) -> int:
    import torch
    from safetensors.torch import load_file

    state = load_file(str(ckpt / "trainable.safetensors"))
    missing = set(trainable_state(model)) - set(state)
    if missing:
        raise ValueError(f"{ckpt}: checkpoint lacks {len(missing)} trainable tensors (e.g. {sorted(missing)[0]})")
    model.load_state_dict(state, strict=False)
    opt = torch.load(ckpt / "optimizer.pt", weights_only=True)
    optimizer.load_state_dict(opt["optimizer"])
    scheduler.load_state_dict(opt["scheduler"])
    torch.set_rng_state(opt["rng"])
    return int(json.loads((ckpt / "state.json").read_text())["step"])


@dataclass
class TrainResult:
    summary: dict[str, Any]
    model: Any  # the trained model (PEFT-wrapped for LoRA), in eval mode


def train(config: TrainConfig, samples: list[Sample], progress: bool = True) -> TrainResult:
    """Fine-tune and save ``OUT/adapter`` (LoRA) or ``OUT/model`` (full)."""
    import torch
    from tqdm import tqdm

    if not samples:
        raise ValueError("train: the dataset is empty")
    torch.manual_seed(config.seed)
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    model, processor, device = load_for_training(config)
    image_kwargs = qwen.image_size_kwargs(config.min_pixels, config.max_pixels)
    params = [p for p in model.parameters() if p.requires_grad]
    trainable = sum(p.numel() for p in params)
    per_step = config.batch_size * config.grad_accum
    total = config.max_steps or max(1, math.ceil(config.epochs * len(samples) / per_step))
    optimizer = torch.optim.AdamW(params, lr=config.learning_rate, weight_decay=config.weight_decay)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, _schedule(total, config.warmup_ratio))
    found = checkpoints(out)
    start = _load_checkpoint(found[-1], model, optimizer, scheduler) if found else 0

    def sample_at(index: int) -> Sample:
        epoch, offset = divmod(index, len(samples))
        order = torch.randperm(len(samples), generator=torch.Generator().manual_seed(config.seed + epoch))
        return samples[int(order[offset])]

    losses: list[float] = []
    began = time.perf_counter()
    bar = tqdm(range(start, total), initial=start, total=total, desc="train", disable=not progress)
    for step in bar:
        step_loss = 0.0
        for micro in range(config.grad_accum):
            first = (step * config.grad_accum + micro) * config.batch_size
            batch = collate(processor, [sample_at(first + k) for k in range(config.batch_size)], image_kwargs).to(device)
            loss = model(**batch).loss / config.grad_accum
            loss.backward()
            step_loss += float(loss.detach())
        torch.nn.utils.clip_grad_norm_(params, config.max_grad_norm)
        optimizer.step()
        scheduler.step()
        optimizer.zero_grad(set_to_none=True)
        losses.append(step_loss)
        bar.set_postfix(loss=f"{step_loss:.4f}")
        if (step + 1) % config.save_every == 0 or step + 1 == total:
            _save_checkpoint(out, model, optimizer, scheduler, step + 1, config)
    model.eval()
    saved = save_result(model, processor, out, config)
    write_prompt_card(saved, card_from_user_texts([s.user for s in samples]))
    summary = {"steps": total, "resumed_from": start, "trainable_params": trainable, "first_loss": losses[0] if losses else None,
               "last_loss": losses[-1] if losses else None, "seconds": time.perf_counter() - began, "saved": str(saved)}  # fmt: skip
    (out / "train_summary.json").write_text(json.dumps(summary, indent=1))
    return TrainResult(summary=summary, model=model)


def save_result(model, processor, out: Path, config: TrainConfig) -> Path:
    """LoRA: the adapter directory; full fine-tune: a complete model + processor directory."""
    import torch

    if config.full_finetune:
        target = out / "model"
        dtype = getattr(torch, config.save_dtype)
        if dtype != torch.float32:
            import copy

            model = copy.deepcopy(model).to(dtype)
        model.save_pretrained(target)
        processor.save_pretrained(target)
        qwen.make_servable(target, config.min_pixels, config.max_pixels)
    else:
        target = out / "adapter"
        model.save_pretrained(target)
    return target


def with_overrides(config: TrainConfig, **changes: Any) -> TrainConfig:
    return replace(config, **{k: v for k, v in changes.items() if v is not None})
