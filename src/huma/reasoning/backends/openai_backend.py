"""Any OpenAI-compatible chat-completions server (vLLM, SGLang, ``transformers serve``, Ollama's /v1, LM Studio).

The fused image goes as a base64 PNG data URL in the user turn (lossless, RGB), the rules as the
system turn. A server cannot say which prompt lines and plan length its model learnt, so the
client reads the served model's prompt card (``huma.reasoning.card``: ``OpenAIConfig.card``, or
``model`` itself when it is the local directory the server was started on, as ``transformers
serve DIR`` and vLLM name a model) and writes the prompt by it, as the in-process backend does;
without a card, or with a card over the caller's settings, a ``ReasonerWarning`` says so. The
decoding is the in-process one: greedy (``temperature`` 0, a fixed ``seed``), at most 8 new
tokens per action, and the answer is cut after the token that completes the plan, where
in-process generation stops. An answer that is not in the format the model was trained to write
(bare action tokens; the five parts in reasoning mode) gets a ``ReasonerWarning``, a reply
without text content a ``ReasonerError`` (docs/vlm.md, *Serving the reasoner*).
The API key is read from an environment variable (never from a flag, never logged), and goes
only to ``base_url``: redirects are refused, and a ``user:password@`` in ``base_url`` is an
error (shown redacted). Each read has a timeout and the whole call, retries included, a
wall-clock deadline; an answer over the size cap is refused unread. Connection errors, read
timeouts, 429 and 5xx are retried with exponential back-off while the deadline allows; other
HTTP errors fail at once. Plain ``urllib`` (``huma.reasoning.backends.bounded_http``): no
client library needed.
"""

from __future__ import annotations

import base64
import json
import os
import socket
import time
import urllib.error
import urllib.parse
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from huma.reasoning import qwen
from huma.reasoning.backends.bounded_http import AnswerTooLarge, DeadlinePassed, post, redact_credentials
from huma.reasoning.card import PROMPT_CARD, PromptCardError, apply_card, card_file, prompt_card
from huma.reasoning.plan import is_token_list, parse_plan, plan_prefix
from huma.reasoning.prompt import FULL_ANSWER_PARTS, Prompt, Task
from huma.reasoning.reasoner import (
    Completion,
    ImagePromptReasoner,
    ReasonerConfig,
    ReasonerError,
    ReasonerWarning,
)

RETRYABLE_STATUS = {408, 429, 500, 502, 503, 504}


@dataclass(frozen=True)
class OpenAIConfig:
    base_url: str  # e.g. http://127.0.0.1:8000/v1
    model: str  # the served model's name: the directory the server loaded, for transformers serve
    card: str | None = None  # its prompt card: a model directory or a huma_prompt.json (None: ``model``'s)
    api_key_env: str = "OPENAI_API_KEY"  # unset -> no Authorization header (local servers)
    timeout_s: float = 30.0  # per read
    deadline_s: float = 30.0  # the whole call, retries included
    max_response_bytes: int = 1 << 20
    retries: int = 2
    backoff_s: float = 0.5
    max_tokens: int | None = None  # default: 8 per action (action-only) or 512 (other tasks), as in-process
    seed: int | None = 0  # sent beside temperature 0: greedy, and reproducible on a server that samples anyway
    extra_body: dict[str, Any] = field(default_factory=dict)  # server-specific fields


def png_data_url(image: np.ndarray) -> str:
    ok, png = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ReasonerError("could not PNG-encode the fused image")
    return "data:image/png;base64," + base64.b64encode(png.tobytes()).decode("ascii")


class OpenAIReasoner(ImagePromptReasoner):
    name = "openai"

    def __init__(self, backend: OpenAIConfig, config: ReasonerConfig = ReasonerConfig()):
        super().__init__(config)
        shown = redact_credentials(backend.base_url)
        if not backend.base_url.startswith(("http://", "https://")):
            raise ReasonerError(f"base_url: expected http(s)://host:port/v1, got {shown!r}")
        if "@" in urllib.parse.urlsplit(backend.base_url).netloc:
            raise ReasonerError(f"base_url {shown}: a user:password@ in the URL is not sent as credentials (it would "
                                f"be looked up as part of the host name); put the key in ${backend.api_key_env}")
        if not backend.deadline_s > 0:
            raise ReasonerError(f"deadline: expected a positive number of seconds, got {backend.deadline_s}")
        self.backend = backend
        self.url = backend.base_url.rstrip("/") + "/chat/completions"
        self.config = self._follow_card(backend, config)
        self.model_dir = _local_model_dir(backend)
        self.special_tokens = _special_tokens(self.model_dir)
        for problem in qwen.serving_problems(self.model_dir) if self.model_dir else ():
            warnings.warn(f"served model {backend.model}: {problem}", ReasonerWarning, stacklevel=2)
        self.off_format_answers = 0  # answers not in the trained format (the first one is warned about)

    @staticmethod
    def _follow_card(backend: OpenAIConfig, config: ReasonerConfig) -> ReasonerConfig:
        """``config`` by the served model's prompt card; a warning where there is none."""
        if backend.card is not None and card_file(backend.card) is None:
            raise ReasonerError(f"prompt card {backend.card}: no {PROMPT_CARD} there (expected the served model's "
                                f"directory or its {PROMPT_CARD})")
        location = backend.card if backend.card is not None else backend.model
        path = card_file(location)
        if path is None:
            local = Path(backend.model).expanduser().is_dir()
            where = f"its directory has no {PROMPT_CARD}" if local else \
                f"no {PROMPT_CARD} here (name the served directory as the model, or give its card)"
            warnings.warn(f"served model {backend.model}: {where}; the prompt follows the caller's settings "
                          f"(path_line {config.path_line}, people_line {config.people_line}, n {config.n_actions}), "
                          "maybe not those it was trained with", ReasonerWarning, stacklevel=3)
            return config
        try:
            return apply_card(config, prompt_card(path), str(path), stacklevel=4)
        except PromptCardError as exc:
            raise ReasonerError(str(exc)) from None

    def request_body(self, image: np.ndarray, prompt: Prompt, task: Task | None = None) -> dict[str, Any]:
        action_mode = (task or self.config.mode.task) is Task.ACTION
        seed = {} if self.backend.seed is None else {"seed": self.backend.seed}
        return {
            "model": self.backend.model,
            "messages": [
                {"role": "system", "content": prompt.system},
                {
                    "role": "user",
                    "content": [
                        {"type": "image_url", "image_url": {"url": png_data_url(image)}},
                        {"type": "text", "text": prompt.user},
                    ],
                },
            ],
            "max_tokens": self.backend.max_tokens or (8 * self.config.n_actions if action_mode else 512),
            "temperature": 0.0,
            **seed,
            **self.backend.extra_body,
        }

    def _headers(self) -> dict[str, str]:
        headers = {"Content-Type": "application/json"}
        key = os.environ.get(self.backend.api_key_env)
        if key:
            headers["Authorization"] = f"Bearer {key}"
        return headers

    def complete(self, image: np.ndarray, prompt: Prompt, task: Task | None = None) -> Completion:
        data = json.dumps(self.request_body(image, prompt, task)).encode("utf-8")
        deadline = time.monotonic() + self.backend.deadline_s
        last_error = ""
        for attempt in range(self.backend.retries + 1):
            if attempt:
                time.sleep(min(self.backend.backoff_s * 2 ** (attempt - 1), max(deadline - time.monotonic(), 0.0)))
            try:
                body = post(self.url, data, self._headers(), self.backend.timeout_s, deadline,
                            self.backend.max_response_bytes)
                reply = json.loads(body.decode("utf-8"))
            except DeadlinePassed:
                last_error = f"no complete answer within the {self.backend.deadline_s:g} s deadline"
                break
            except AnswerTooLarge as exc:
                last_error = str(exc)
                break
            except urllib.error.HTTPError as exc:
                last_error = f"HTTP {exc.code} {exc.reason}{_error_detail(exc)}"
                if 300 <= exc.code < 400:
                    last_error += " (redirects are not followed: the API key goes to base_url only)"
                if exc.code not in RETRYABLE_STATUS:
                    break
            except (TimeoutError, socket.timeout):
                last_error = f"no answer within {self.backend.timeout_s:g} s"
            except urllib.error.URLError as exc:
                last_error = f"unreachable ({exc.reason})"
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                last_error = f"reply is not JSON ({exc})"
                break
            else:
                return self._completion(reply, task or self.config.mode.task)
        raise ReasonerError(f"openai backend {self.url} (model {self.backend.model}): {last_error}")

    def _completion(self, reply: dict[str, Any], task: Task) -> Completion:
        try:
            message = reply["choices"][0]["message"]
            text = message["content"]
        except (KeyError, IndexError, TypeError):
            raise ReasonerError(f"openai backend {self.url}: reply has no choices[0].message.content") from None
        if not isinstance(text, str):
            hint = " (its text is in reasoning_content: a thinking model?)" if isinstance(message, dict) and \
                message.get("reasoning_content") else ""
            raise ReasonerError(f"openai backend {self.url}: choices[0].message.content is "
                                f"{type(text).__name__}, not text{hint}")
        for token in self.special_tokens:  # in-process decoding skips them; servers may keep them
            text = text.replace(token, "")
        if task is Task.ACTION:
            text = plan_prefix(text, self.config.n_actions)  # where in-process generation stops
        self._check_format(text, task)
        usage = reply.get("usage") or {}
        return Completion(
            text=text,
            prompt_tokens=int(usage.get("prompt_tokens", 0) or 0),
            completion_tokens=int(usage.get("completion_tokens", 0) or 0),
        )

    def _check_format(self, text: str, task: Task) -> None:
        """Warn once about an answer not in the trained format: bare tokens, or the five parts."""
        if task is Task.ACTION:
            expected = "action tokens only"
            ok = is_token_list(text)
        elif task is Task.FULL:
            expected = "the five parts " + ", ".join(f"{p}:" for p in FULL_ANSWER_PARTS)
            ok = all(f"{p.lower()}:" in text.lower() for p in FULL_ANSWER_PARTS) and parse_plan(text, 1).actions != ()
        else:
            return
        if ok:
            return
        self.off_format_answers += 1
        if self.off_format_answers == 1:
            warnings.warn(f"served model {self.backend.model} answered {text[:80]!r}, not {expected} as it was "
                          "trained to: is the server running that model, with its image? (later such answers are "
                          "counted in off_format_answers)", ReasonerWarning, stacklevel=4)


def _local_model_dir(backend: OpenAIConfig) -> Path | None:
    """The served model's directory on this machine: the card's, else ``model`` when it is one."""
    for location in (backend.card, backend.model):
        if location is None:
            continue
        path = Path(location).expanduser()
        if path.is_file():
            path = path.parent
        if path.is_dir() and (path / "config.json").is_file():
            return path
    return None


def _special_tokens(model_dir: Path | None) -> tuple[str, ...]:
    """The texts of the tokenizer's special tokens (``tokenizer.json``), which in-process decoding skips."""
    path = model_dir / "tokenizer.json" if model_dir else None
    if path is None or not path.is_file():
        return ()
    try:
        added = json.loads(path.read_text()).get("added_tokens", [])
    except (json.JSONDecodeError, AttributeError):
        return ()
    return tuple(t["content"] for t in added if isinstance(t, dict) and t.get("special") and t.get("content"))


def _error_detail(exc: urllib.error.HTTPError) -> str:
    """The first line of an error answer's body (a server's reason, e.g. the model it is pinned to)."""
    try:
        body = exc.read(2000).decode("utf-8", errors="replace")
    except Exception:
        return ""
    try:
        detail = json.loads(body)
        detail = detail.get("detail") or detail.get("error") or detail if isinstance(detail, dict) else detail
    except json.JSONDecodeError:
        detail = body
    line = str(detail).strip().splitlines()[0] if str(detail).strip() else ""
    return f": {redact_credentials(line[:200])}" if line else ""
