"""The prompt card of a model directory: which telemetry lines and plan length it was trained with.

A model directory (or LoRA adapter directory) may hold ``huma_prompt.json``, e.g.
``{"path_line": true, "people_line": false, "max_actions": 8}``. ``huma vlm train`` writes it
from its training data, and the transformers backend follows it, so a model is never shown a
prompt line it has not learnt (and always gets the lines it has), and never asked for a longer
plan than its training answers had (``max_actions``: the hybrid's n is capped to it, so a model
trained on one-action answers is asked for one action and asked again at the next step). A
directory without a card gets the caller's ``ReasonerConfig``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from pathlib import Path

from huma.errors import HumaError

PROMPT_CARD = "huma_prompt.json"
# card key -> the text that line starts with in a user message (``prompt.Telemetry.text``)
LINE_MARKERS = {"path_line": " Path: ", "people_line": " People: "}
MAX_ACTIONS = "max_actions"  # card key: the longest plan the training prompts asked for
_ACTIONS_WANTED = re.compile(r"Actions wanted: (\d+)\.")  # ``prompt.build_prompt``'s request


class PromptCardError(HumaError, ValueError):
    """A ``huma_prompt.json`` that is not an object of known keys with values of the right type."""


def _valid(key: str, value) -> bool:
    if key in LINE_MARKERS:
        return isinstance(value, bool)
    return key == MAX_ACTIONS and type(value) is int and value >= 1


def prompt_card(directory: str | Path | None) -> dict[str, bool | int]:
    """What a directory declares (empty without a card, or for None)."""
    if directory is None:
        return {}
    path = Path(directory) / PROMPT_CARD
    if not path.is_file():
        return {}
    try:
        card = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PromptCardError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(card, dict) or not all(_valid(k, v) for k, v in card.items()):
        raise PromptCardError(f"{path}: expected an object with boolean keys among {', '.join(LINE_MARKERS)} "
                              f"and an integer {MAX_ACTIONS} >= 1, got {card!r}")
    return card


def card_from_user_texts(texts: Sequence[str]) -> dict[str, bool | int]:
    """A line is on when most training prompts carry it; ``max_actions`` is the longest plan asked for."""
    if not texts:
        return {}
    card: dict[str, bool | int] = {key: 2 * sum(marker in t for t in texts) > len(texts)
                                   for key, marker in LINE_MARKERS.items()}
    wanted = [int(m.group(1)) for t in texts if (m := _ACTIONS_WANTED.search(t))]
    if wanted:
        card[MAX_ACTIONS] = max(wanted)
    return card


def write_prompt_card(directory: str | Path, card: dict[str, bool | int]) -> None:
    Path(directory, PROMPT_CARD).write_text(json.dumps(card, sort_keys=True) + "\n")
