"""The prompt card of a model directory: which telemetry lines the model was trained with.

A model directory (or LoRA adapter directory) may hold ``huma_prompt.json``, e.g.
``{"path_line": true, "people_line": false}``. ``huma vlm train`` writes it from its training
data, and the transformers backend follows it, so a model is never shown a prompt line it has
not learnt (and always gets the lines it has). A directory without a card gets the caller's
``ReasonerConfig``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from huma.errors import HumaError

PROMPT_CARD = "huma_prompt.json"
# card key -> the text that line starts with in a user message (``prompt.Telemetry.text``)
LINE_MARKERS = {"path_line": " Path: ", "people_line": " People: "}


class PromptCardError(HumaError, ValueError):
    """A ``huma_prompt.json`` that is not an object of known boolean keys."""


def prompt_card(directory: str | Path | None) -> dict[str, bool]:
    """The lines a directory declares (empty without a card, or for None)."""
    if directory is None:
        return {}
    path = Path(directory) / PROMPT_CARD
    if not path.is_file():
        return {}
    try:
        card = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PromptCardError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(card, dict) or any(k not in LINE_MARKERS or not isinstance(v, bool) for k, v in card.items()):
        raise PromptCardError(f"{path}: expected an object with boolean keys among {', '.join(LINE_MARKERS)}, got {card!r}")
    return card


def card_from_user_texts(texts: Sequence[str]) -> dict[str, bool]:
    """A line is on when most training prompts carry it."""
    if not texts:
        return {}
    return {key: 2 * sum(marker in t for t in texts) > len(texts) for key, marker in LINE_MARKERS.items()}


def write_prompt_card(directory: str | Path, card: dict[str, bool]) -> None:
    Path(directory, PROMPT_CARD).write_text(json.dumps(card, sort_keys=True) + "\n")
