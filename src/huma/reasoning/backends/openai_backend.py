"""Any OpenAI-compatible chat-completions server (vLLM, SGLang, Ollama's /v1, LM Studio).

The fused image goes as a base64 PNG data URL in the user turn, the rules as the system turn.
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
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from huma.reasoning.backends.bounded_http import AnswerTooLarge, DeadlinePassed, post, redact_credentials
from huma.reasoning.prompt import Prompt, Task
from huma.reasoning.reasoner import Completion, ImagePromptReasoner, ReasonerConfig, ReasonerError

RETRYABLE_STATUS = {408, 429, 500, 502, 503, 504}


@dataclass(frozen=True)
class OpenAIConfig:
    base_url: str  # e.g. http://127.0.0.1:8000/v1
    model: str
    api_key_env: str = "OPENAI_API_KEY"  # unset -> no Authorization header (local servers)
    timeout_s: float = 30.0  # per read
    deadline_s: float = 30.0  # the whole call, retries included
    max_response_bytes: int = 1 << 20
    retries: int = 2
    backoff_s: float = 0.5
    max_tokens: int | None = None  # default: 8 per action (action-only) or 512 (other tasks)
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

    def request_body(self, image: np.ndarray, prompt: Prompt, task: Task | None = None) -> dict[str, Any]:
        action_mode = (task or self.config.mode.task) is Task.ACTION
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
                last_error = f"HTTP {exc.code} {exc.reason}"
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
                return self._completion(reply)
        raise ReasonerError(f"openai backend {self.url} (model {self.backend.model}): {last_error}")

    def _completion(self, reply: dict[str, Any]) -> Completion:
        try:
            text = reply["choices"][0]["message"]["content"]
        except (KeyError, IndexError, TypeError):
            raise ReasonerError(f"openai backend {self.url}: reply has no choices[0].message.content") from None
        usage = reply.get("usage") or {}
        return Completion(
            text=text if isinstance(text, str) else "",
            prompt_tokens=int(usage.get("prompt_tokens", 0) or 0),
            completion_tokens=int(usage.get("completion_tokens", 0) or 0),
        )
