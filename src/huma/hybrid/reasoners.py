"""Reasoners by name: everything the hybrid (and the ``vlm`` policy) can consult.

``make_reasoner`` builds one from the registry ``REASONERS`` (name -> factory):

* ``teacher`` — the privileged planner behind the ``Reasoner`` interface
  (``huma.reasoning.backends.teacher_backend``): the oracle that bounds what a perfect VLM could
  add (it reads ``info["world"]``);
* ``transformers`` — a local Qwen3-VL directory (``--model DIR [--adapter DIR]``);
* ``openai`` — any OpenAI-compatible server (``--base-url URL --model NAME``), each call within
  a wall-clock deadline (``--reasoner-deadline SECONDS``, default 30); its prompt follows the
  served model's prompt card, read from ``NAME`` when it is the directory the server loaded,
  else from ``prompt_card`` (docs/vlm.md, *Serving the reasoner*);
* ``shipped`` — the small reasoner that ships with huma (``huma/assets/reasoner``), run through
  the transformers backend.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from huma.errors import HumaError
from huma.reasoning.fuse import FuseConfig, Modality
from huma.reasoning.plan import DEFAULT_PLAN_LENGTH
from huma.reasoning.reasoner import Reasoner, ReasonerConfig, ReasonerError

# the shipped small reasoners (saved Qwen3-VL model directories), by the policy that asks them
SHIPPED_REASONERS = {"vlm": "reasoner", "huma": "hybrid_reasoner"}


def shipped_reasoner_dir(policy: str = "vlm") -> Path:
    """Where the shipped small reasoner for ``policy`` lives.

    Two are shipped because the 4.9 M-parameter model cannot serve both moment distributions
    (docs/vlm.md, *The hybrid's reasoner*): ``reasoner`` is trained on teacher-driven moments,
    answers plans of n actions and has the reasoning mode (``--policy vlm``, ``huma vlm``);
    ``hybrid_reasoner`` is trained on the moments the hybrid itself asks about (DAgger), reads
    the tracked-people line and answers one action at a time, its card capping n to 1
    (``--policy huma``, the demo, the ROS node).
    """
    if policy not in SHIPPED_REASONERS:
        raise HumaError(f"no shipped reasoner for policy {policy!r}; expected one of {', '.join(SHIPPED_REASONERS)}")
    return Path(__file__).resolve().parents[1] / "assets" / SHIPPED_REASONERS[policy]


def parse_modality(modality: str | None) -> Modality:
    if modality is None:
        return FuseConfig().modality
    try:
        return Modality(modality)
    except ValueError:
        raise HumaError(
            f"--modality must be one of {', '.join(m.value for m in Modality)}, got {modality!r}"
        ) from None


def _teacher(config: ReasonerConfig, *, model, adapter, base_url, policy, deadline_s, prompt_card) -> Reasoner:
    from huma.reasoning.backends.teacher_backend import TeacherReasoner

    return TeacherReasoner(config)


def _openai(config: ReasonerConfig, *, model, adapter, base_url, policy, deadline_s, prompt_card) -> Reasoner:
    from huma.reasoning.backends.openai_backend import OpenAIConfig, OpenAIReasoner

    if not base_url or not model:
        raise HumaError("--reasoner openai needs --base-url URL and --model NAME")
    if adapter is not None:
        raise HumaError("--adapter applies to in-process reasoners; serve the model with its adapter merged "
                        "(docs/vlm.md, Serving the reasoner)")
    deadline = {} if deadline_s is None else {"deadline_s": float(deadline_s)}
    return OpenAIReasoner(OpenAIConfig(base_url=base_url, model=model, card=prompt_card, **deadline), config)


def _transformers(config: ReasonerConfig, *, model, adapter, base_url, policy, deadline_s, prompt_card) -> Reasoner:
    from huma.reasoning.backends.transformers_backend import TransformersConfig, TransformersReasoner

    if not model:
        raise HumaError("--reasoner transformers needs --model DIR")
    return TransformersReasoner(TransformersConfig(model=model, adapter=adapter), config)


def _shipped(config: ReasonerConfig, *, model, adapter, base_url, policy, deadline_s, prompt_card) -> Reasoner:
    from huma.reasoning.backends.transformers_backend import TransformersConfig, TransformersReasoner

    if model is not None:
        raise HumaError("--reasoner shipped takes no --model; use --reasoner transformers --model DIR")
    model = str(shipped_reasoner_dir(policy))
    if not Path(model).is_dir():
        raise HumaError(
            f"the shipped reasoner is missing ({model}); use --reasoner teacher, "
            "or --reasoner transformers --model DIR"
        )
    return TransformersReasoner(TransformersConfig(model=model, adapter=adapter), config)


# name -> factory(config, *, model, adapter, base_url, policy, deadline_s, prompt_card), in the order the error
# message lists them
REASONERS: dict[str, Callable[..., Reasoner]] = {
    "teacher": _teacher,
    "transformers": _transformers,
    "openai": _openai,
    "shipped": _shipped,
}
REASONER_NAMES = tuple(REASONERS)


def make_reasoner(
    name: str = "shipped",
    model: str | None = None,
    adapter: str | None = None,
    base_url: str | None = None,
    plan_length: int = DEFAULT_PLAN_LENGTH,
    modality: str | None = None,
    policy: str = "vlm",
    deadline_s: float | None = None,
    prompt_card: str | None = None,
) -> Reasoner:
    """Build a reasoner by name (``shipped``: the one shipped for ``policy``); a missing model or
    server address is a one-line ``HumaError``. ``deadline_s`` bounds each call of a served
    (``openai``) reasoner; None keeps the backend's default. ``prompt_card`` is the served
    model's card (a directory or its ``huma_prompt.json``) where ``model`` is not that directory."""
    if name not in REASONERS:
        raise HumaError(f"--reasoner must be one of {', '.join(REASONER_NAMES)}, got {name!r}")
    if deadline_s is not None and name != "openai":
        raise HumaError(f"--reasoner-deadline applies to --reasoner openai; {name} runs in-process and is not cut short")
    if prompt_card is not None and name != "openai":
        raise HumaError(f"prompt_card applies to --reasoner openai; {name} reads its model directory's own card")
    if plan_length < 1:
        raise HumaError(f"--plan-length must be >= 1, got {plan_length}")
    config = ReasonerConfig(n_actions=plan_length, fuse=FuseConfig(modality=parse_modality(modality)))
    try:
        return REASONERS[name](config, model=model, adapter=adapter, base_url=base_url, policy=policy,
                              deadline_s=deadline_s, prompt_card=prompt_card)
    except (ReasonerError, ImportError, OSError) as exc:
        raise HumaError(f"reasoner {name}: {exc}") from None
