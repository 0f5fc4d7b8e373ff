"""Parse a VLM answer into an n-action plan; never raises on model output.

The answer may be a bare token list (action-only mode) or the five-part reasoning answer, in
which case the tokens are read from the ``Action:`` part first, so that action tokens quoted
in the explanation are not mistaken for the plan. Tokens are matched case-insensitively and
tolerate inner spaces (``[ forward ]``); anything else is ignored. The paper's deployment
fills a short plan from the RL policy; that fallback belongs to the hybrid, which reads
``Plan.status``.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass
from enum import Enum

from huma.actions import Action

_TOKEN = re.compile(r"\[\s*(" + "|".join(a.name for a in Action) + r")\s*\]", re.IGNORECASE)
# "Action:" at the start of a line (optionally bulleted / bold), up to the next "Word:" header.
_ACTION_PART = re.compile(
    r"^[\s>*#\-]*actions?\s*\**\s*:(.*?)(?=^[\s>*#\-]*[A-Za-z]+\s*\**\s*:|\Z)",
    re.IGNORECASE | re.MULTILINE | re.DOTALL,
)
MAX_PARSE_CHARS = 100_000  # bound the regex work on runaway generations
DEFAULT_PLAN_LENGTH = 8  # HUMA's n: the actions a reasoner is asked for per plan


class PlanStatus(str, Enum):
    COMPLETE = "complete"  # at least n tokens found; the first n are kept
    TRUNCATED = "truncated"  # 1 .. n-1 tokens found
    UNPARSEABLE = "unparseable"  # no token found (or the output was not text)


@dataclass(frozen=True)
class Plan:
    actions: tuple[Action, ...]
    status: PlanStatus
    raw: str
    requested: int

    @property
    def complete(self) -> bool:
        return self.status is PlanStatus.COMPLETE

    def text(self) -> str:
        return " ".join(a.token for a in self.actions)


def _as_text(output: object) -> str:
    if isinstance(output, str):
        return output
    if isinstance(output, (bytes, bytearray)):
        return bytes(output).decode("utf-8", errors="replace")
    return ""


def parse_plan(output: object, n: int) -> Plan:
    """Extract up to ``n`` action tokens from ``output`` (any object; non-text is unparseable)."""
    if n < 1:
        raise ValueError(f"n: expected a plan length >= 1, got {n}")
    raw = _as_text(output)
    text = raw[:MAX_PARSE_CHARS]
    names: list[str] = []
    for part in _ACTION_PART.finditer(text):
        names = _TOKEN.findall(part.group(1))
        if names:
            break
    if not names:
        names = _TOKEN.findall(text)
    actions = tuple(Action[name.upper()] for name in names[:n])
    if not actions:
        status = PlanStatus.UNPARSEABLE
    elif len(actions) < n:
        status = PlanStatus.TRUNCATED
    else:
        status = PlanStatus.COMPLETE
    return Plan(actions=actions, status=status, raw=raw, requested=n)


def plan_prefix(text: str, n: int) -> str:
    """``text`` up to the end of the token that completes its ``n``-action plan, where in-process
    generation stops (``transformers_backend``); all of ``text`` when it holds no complete plan.

    A served model is not stopped there, so its answer is cut here to read as the in-process one.
    """
    text = text[:MAX_PARSE_CHARS]
    for match in itertools.islice(_TOKEN.finditer(text), n - 1, None):
        if parse_plan(text[: match.end()], n).complete:
            return text[: match.end()]
    return text


_TOKEN_LIST = re.compile(r"\s*(?:" + _TOKEN.pattern + r"\s*)+", re.IGNORECASE)


def is_token_list(text: str) -> bool:
    """Whether ``text`` is action tokens and white space only: the answer of the action-only mode."""
    return _TOKEN_LIST.fullmatch(text[:MAX_PARSE_CHARS]) is not None


def format_plan(actions: list[Action] | tuple[Action, ...]) -> str:
    """The canonical answer text for a plan: tokens separated by single spaces."""
    return " ".join(Action(a).token for a in actions)
