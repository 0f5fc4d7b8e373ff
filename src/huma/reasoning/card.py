"""The prompt card of a model directory: which telemetry lines and plan length it was trained with.

A model directory (or LoRA adapter directory) may hold ``huma_prompt.json``, e.g.
``{"path_line": true, "people_line": false, "max_actions": 8}``. ``huma vlm train`` writes it
from its training data, and both VLM backends follow it, so a model is never shown a
prompt line it has not learnt (and always gets the lines it has), and never asked for a longer
plan than its training answers had (``max_actions``: the hybrid's n is capped to it, so a model
trained on one-action answers is asked for one action and asked again at the next step). A
directory without a card gets the caller's ``ReasonerConfig``.

``apply_card`` is how both VLM backends follow a card: the in-process one reads its model
directory's, the OpenAI-compatible one the card of the directory the server was started on
(a server cannot say which lines its model learnt, so the client writes the prompt by the
card; docs/vlm.md, *Serving the reasoner*). Where the caller changed a setting from its
default and the card says otherwise, the card wins and a ``ReasonerWarning`` says so in one
line.
"""

from __future__ import annotations

import json
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import fields, replace
from pathlib import Path

from huma.errors import HumaError
from huma.reasoning.reasoner import ReasonerConfig, ReasonerWarning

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


def card_file(location: str | Path | None) -> Path | None:
    """The card of ``location`` (a model directory, or the card file itself), or None without one."""
    if location is None:
        return None
    path = Path(location).expanduser()
    path = path if path.is_file() else path / PROMPT_CARD
    return path if path.is_file() else None


def prompt_card(directory: str | Path | None) -> dict[str, bool | int]:
    """What a directory (or a card file) declares (empty without a card, or for None)."""
    path = card_file(directory)
    if path is None:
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


# the ReasonerConfig fields a card sets, with their defaults (a default is not "asked for")
_DEFAULTS = {f.name: f.default for f in fields(ReasonerConfig) if f.name in (*LINE_MARKERS, "n_actions")}


def apply_card(config: ReasonerConfig, card: Mapping[str, bool | int], source: str,
               stacklevel: int = 3) -> ReasonerConfig:
    """``config`` with the card's lines, and its plan length capped to the card's ``max_actions``.

    A setting the caller changed from its default (``--plan-length 4``, ``path_line=False``)
    that the card overrides gets a one-line ``ReasonerWarning`` naming ``source``; the
    documented defaults (n = 8 capped, the default lines replaced) pass quietly. ``stacklevel``
    points the warning at the backend's caller.
    """
    changes: dict[str, bool | int] = {k: v for k, v in card.items() if k in LINE_MARKERS}
    if MAX_ACTIONS in card and config.n_actions > card[MAX_ACTIONS]:
        changes["n_actions"] = card[MAX_ACTIONS]
    overridden = [f"{name} {getattr(config, name)} -> {value}" for name, value in changes.items()
                  if getattr(config, name) != value and getattr(config, name) != _DEFAULTS[name]]
    if overridden:
        warnings.warn(f"{source}: the prompt card overrides the asked {', '.join(overridden)}: the model was "
                      "trained so", ReasonerWarning, stacklevel=stacklevel)
    return replace(config, **changes)
