"""Loading Qwen3-VL pieces from local files only, without torchvision.

transformers is imported lazily (``import_transformers``) so that ``huma.reasoning`` works
without the ``[vlm]`` extra. ``HF_HUB_OFFLINE=1`` is set before the first import: no code path
may fetch weights from a hub; a repo id is accepted only if it is already in the local cache.

The stock ``Qwen3VLProcessor`` insists on a video processor, which needs torchvision, and
torchvision does not work beside huma's CPU torch. ``image_only_processor_class()`` returns a
subclass without the video processor; saved processors name it, so huma loads them with it,
never with ``AutoProcessor``. ``make_servable`` puts a copy of it in a model directory, for
servers that do use ``AutoProcessor`` (``transformers serve``).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from types import ModuleType
from typing import Any

INSTALL_HINT = "the VLM backends need the [vlm] extra: pip install 'huma[vlm]' (transformers, peft, tokenizers)"
DEFAULT_MIN_PIXELS = 128 * 128
DEFAULT_MAX_PIXELS = 256 * 256  # a 224x224 fused image becomes 256x256 = 64 image tokens


def import_transformers() -> ModuleType:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("TRANSFORMERS_NO_ADVISORY_WARNINGS", "1")
    try:
        import transformers
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError(INSTALL_HINT) from exc
    return transformers


def import_peft() -> ModuleType:
    try:
        import peft
    except ImportError as exc:  # pragma: no cover
        raise ImportError(INSTALL_HINT) from exc
    return peft


def image_only_processor_class() -> type:
    """``Qwen3VLProcessor`` minus the video processor (``huma.reasoning.image_only_processor``)."""
    import_transformers()
    from huma.reasoning.image_only_processor import Qwen3VLImageOnlyProcessor

    return Qwen3VLImageOnlyProcessor


def pil_image_processor(**kwargs: Any):
    """Qwen2-VL's image processor with the PIL backend (v5 name first, then the 4.57 name)."""
    transformers = import_transformers()
    cls = getattr(transformers, "Qwen2VLImageProcessorPil", None) or transformers.Qwen2VLImageProcessor
    return cls(**kwargs)


def resolve_model_dir(model: str | Path) -> Path:
    """A local Qwen3-VL directory, or a repo id already in the local HF cache; a clear error otherwise."""
    from huma.reasoning.reasoner import ReasonerError

    path = Path(model).expanduser()
    if path.is_dir():
        if not (path / "config.json").is_file():
            raise ReasonerError(f"model directory {path}: no config.json (expected a saved Qwen3-VL model)")
        check_vision_config(path)
        return path
    if path.exists() or str(model).startswith((".", "/", "~")) or str(model).count("/") != 1:
        raise ReasonerError(f"model {model}: not a directory with a saved Qwen3-VL model")
    import_transformers()
    from huggingface_hub import snapshot_download

    try:
        path = Path(snapshot_download(str(model), local_files_only=True))
    except Exception as exc:
        raise ReasonerError(
            f"model {model}: not found locally (huma never downloads); fetch it on a connected machine with "
            f"`hf download {model} --local-dir DIR` and pass --model DIR"
        ) from exc
    check_vision_config(path)
    return path


def load_processor(model_dir: str | Path):
    """The image-only processor from a saved directory (its own files, or the model's tokenizer)."""
    transformers = import_transformers()
    model_dir = Path(model_dir)
    cls = image_only_processor_class()
    tokenizer = transformers.AutoTokenizer.from_pretrained(model_dir)
    image_processor = pil_image_processor(**_image_processor_settings(model_dir))
    template = getattr(tokenizer, "chat_template", None) or _read_chat_template(model_dir)
    return cls(image_processor=image_processor, tokenizer=tokenizer, chat_template=template)


SERVED_PROCESSOR = "image_only_processor"  # the processor's module, copied into a servable directory
PROCESSOR_CONFIG = "processor_config.json"


def make_servable(model_dir: str | Path, min_pixels: int = DEFAULT_MIN_PIXELS,
                  max_pixels: int = DEFAULT_MAX_PIXELS) -> None:
    """Let a server that loads processors with ``AutoProcessor`` load this directory's as huma does.

    Copies ``huma.reasoning.image_only_processor`` into the directory and names its class in
    ``processor_config.json``'s ``auto_map`` (read with ``trust_remote_code``), and writes the
    pixel budget the model is used with as the image processor's default ``size``: a server
    passes no per-request budget, so with the stock Qwen2-VL default (at least 65,536 pixels) a
    128x128 fused image would become 256x256, 64 image tokens instead of the 16 the model was
    trained on (docs/vlm.md, *Serving the reasoner*).
    """
    from huma.reasoning import image_only_processor

    model_dir = Path(model_dir)
    path = model_dir / PROCESSOR_CONFIG
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no processor config (save the processor first)")
    shutil.copyfile(image_only_processor.__file__, model_dir / f"{SERVED_PROCESSOR}.py")
    config = json.loads(path.read_text())
    settings = config.get("image_processor", config)
    settings["size"] = image_size_kwargs(min_pixels, max_pixels)["size"]
    config["auto_map"] = {"AutoProcessor": f"{SERVED_PROCESSOR}.Qwen3VLImageOnlyProcessor"}
    path.write_text(json.dumps(config, indent=2, sort_keys=True) + "\n")


def serving_problems(model_dir: str | Path) -> list[str]:
    """Why a server would not show this directory's model what huma's own backend does (empty: no reason).

    Reads files only (no transformers): ``processor_config.json`` must name this processor in its
    ``auto_map`` (else ``AutoProcessor`` gives a bare tokenizer and the image is dropped) and
    resize images into the in-process backend's default pixel budget.
    """
    path = Path(model_dir) / PROCESSOR_CONFIG
    if not path.is_file():
        return []
    config = json.loads(path.read_text())
    problems = []
    if "AutoProcessor" not in config.get("auto_map", {}):
        problems.append(f"{path} names no AutoProcessor class, so a server that loads it with AutoProcessor "
                        "(transformers serve) gets a bare tokenizer and drops the image; run "
                        "huma.reasoning.qwen.make_servable on the directory")
    size = config.get("image_processor", config).get("size")
    wanted = image_size_kwargs(DEFAULT_MIN_PIXELS, DEFAULT_MAX_PIXELS)["size"]
    if size != wanted:
        problems.append(f"{path} resizes images to {size}, the in-process backend to {wanted}")
    return problems


def _image_processor_settings(model_dir: Path) -> dict[str, Any]:
    for name in ("processor_config.json", "preprocessor_config.json"):
        path = model_dir / name
        if path.is_file():
            data = json.loads(path.read_text())
            data = data.get("image_processor", data)
            keys = ("patch_size", "temporal_patch_size", "merge_size", "image_mean", "image_std", "size")
            return {k: data[k] for k in keys if k in data}
    return {}


def _read_chat_template(model_dir: Path) -> str | None:
    path = model_dir / "chat_template.jinja"
    return path.read_text() if path.is_file() else None


def chat_messages(prompt, answer: str | None = None) -> list[dict[str, Any]]:
    """System rules, then the image and the telemetry as the user turn, then the answer if given.

    Content is always a list of parts (transformers 4.57 crashes on string content); an empty
    system text means no system turn.
    """
    messages: list[dict[str, Any]] = [{"role": "system", "content": [{"type": "text", "text": prompt.system}]}]
    messages = messages if prompt.system else []
    messages.append({"role": "user", "content": [{"type": "image"}, {"type": "text", "text": prompt.user}]})
    if answer is not None:
        messages.append({"role": "assistant", "content": [{"type": "text", "text": answer}]})
    return messages


def image_size_kwargs(min_pixels: int, max_pixels: int) -> dict[str, Any]:
    """The explicit pixel budget: tokens = (H'/32)(W'/32) after resizing into [min, max] pixels."""
    if not 0 < min_pixels <= max_pixels:
        raise ValueError(f"pixel budget: expected 0 < min_pixels <= max_pixels, got {min_pixels}, {max_pixels}")
    return {"size": {"shortest_edge": int(min_pixels), "longest_edge": int(max_pixels)}}


def check_vision_config(model_dir: Path) -> None:
    """Refuse a directory whose config is not a Qwen3-VL with a vision tower."""
    from huma.reasoning.reasoner import ReasonerError

    config = json.loads((model_dir / "config.json").read_text())
    if config.get("model_type") != "qwen3_vl" or "vision_config" not in config:
        raise ReasonerError(
            f"model {model_dir}: model_type {config.get('model_type')!r} is not a Qwen3-VL vision-language model "
            "(expected model_type 'qwen3_vl' with a vision_config)"
        )


def load_model(model_dir: Path, device: str, dtype_name: str = "auto"):
    """``Qwen3VLForConditionalGeneration`` in eval mode; bf16 on CUDA and fp32 on CPU by default."""
    import torch

    transformers = import_transformers()
    dtypes = {"auto": torch.bfloat16 if device.startswith("cuda") else torch.float32,
              "bfloat16": torch.bfloat16, "float16": torch.float16, "float32": torch.float32}  # fmt: skip
    if dtype_name not in dtypes:
        raise ValueError(f"dtype: expected one of {sorted(dtypes)}, got {dtype_name!r}")
    model = transformers.Qwen3VLForConditionalGeneration.from_pretrained(model_dir, dtype=dtypes[dtype_name])
    return model.to(device).eval()


def attach_adapter(model, adapter: str | Path, merge: bool, trainable: bool = False):
    """Load a PEFT LoRA adapter onto ``model``; optionally merge it into the weights."""
    from huma.reasoning.reasoner import ReasonerError

    peft = import_peft()
    path = Path(adapter).expanduser()
    if not (path / "adapter_config.json").is_file():
        raise ReasonerError(f"adapter {path}: no adapter_config.json (expected a PEFT LoRA directory)")
    try:
        model = peft.PeftModel.from_pretrained(model, path, is_trainable=trainable)
    except (RuntimeError, ValueError, KeyError) as exc:
        first_line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ReasonerError(f"adapter {path} does not fit this base model: {first_line[:300]}") from exc
    return model.merge_and_unload() if merge else model
