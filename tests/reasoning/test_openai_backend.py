import base64
import json
import socket
import threading
import time
import warnings
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2
import numpy as np
import pytest

from huma.reasoning import Mode, PlanStatus, ReasonerConfig, ReasonerError
from huma.reasoning.card import write_prompt_card
from huma.reasoning.reasoner import ReasonerWarning
from huma.reasoning.backends.openai_backend import OpenAIConfig, OpenAIReasoner

OBS = {
    "depth": np.full((32, 32, 1), 0.5, np.float32),
    "pointgoal": np.array([2.0, -0.3], np.float32),
    "closest_human": np.array([0.7], np.float32),
}


class FakeServer:
    """A minimal OpenAI-compatible chat-completions server on 127.0.0.1 (ephemeral port)."""

    def __init__(self):
        self.behaviour = "ok"
        self.message = {"role": "assistant", "content": "[PAUSE] [LEFT] [FORWARD]"}
        self.requests: list[dict] = []
        self.headers: list[dict] = []
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_POST(self):
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                fake.requests.append(body)
                fake.headers.append(dict(self.headers))
                if fake.behaviour == "slow":
                    time.sleep(0.6)
                status, payload = 200, {
                    "object": "chat.completion",
                    "choices": [{"index": 0, "message": fake.message}],
                    "usage": {"prompt_tokens": 90, "completion_tokens": 7},
                }
                if fake.behaviour.startswith("http"):
                    status, payload = int(fake.behaviour[4:]), {"error": "nope"}
                if fake.behaviour == "flaky" and len(fake.requests) == 1:
                    status, payload = 503, {"error": "busy"}
                data = json.dumps(payload).encode()
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    self.end_headers()
                    self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):
                    pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/v1"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self):
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def server():
    s = FakeServer()
    yield s
    s.close()


def reasoner(url, config=ReasonerConfig(n_actions=3), **kw):
    cfg = dict(base_url=url, model="qwen3-vl:2b", timeout_s=0.3, retries=1, backoff_s=0.01)
    cfg.update(kw)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "served model .* no huma_prompt.json", ReasonerWarning)
        return OpenAIReasoner(OpenAIConfig(**cfg), config)


def test_round_trip_sends_image_key_and_parses(server, monkeypatch):
    monkeypatch.setenv("HUMA_TEST_KEY", "sk-secret-123")
    res = reasoner(server.url, api_key_env="HUMA_TEST_KEY").reason(OBS)
    assert res.plan.status is PlanStatus.COMPLETE and [a.name for a in res.plan.actions] == ["PAUSE", "LEFT", "FORWARD"]
    assert (res.prompt_tokens, res.completion_tokens) == (90, 7)
    body = server.requests[0]
    assert body["model"] == "qwen3-vl:2b" and body["temperature"] == 0.0 and body["max_tokens"] == 24
    assert body["seed"] == 0  # greedy, and reproducible on a server that samples anyway
    url = body["messages"][1]["content"][0]["image_url"]["url"]
    assert url.startswith("data:image/png;base64,")
    png = cv2.imdecode(np.frombuffer(base64.b64decode(url.split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR)
    assert png.shape == (32, 32, 3)
    assert "2.00 m" in body["messages"][1]["content"][1]["text"]
    assert server.headers[0]["Authorization"] == "Bearer sk-secret-123"


def test_reasoning_mode_returns_explanation(server):
    with pytest.warns(ReasonerWarning, match="not the five parts Perception:"):
        res = reasoner(server.url, ReasonerConfig(mode=Mode.REASONING, n_actions=3), model="m").reason(OBS)
    assert server.requests[0]["max_tokens"] == 512 and "Explanation:" in server.requests[0]["messages"][1]["content"][1]["text"]
    assert res.explanation is None  # the fake answers without an Explanation part


def test_timeout_gives_clear_error_not_hang(server):
    server.behaviour = "slow"
    start = time.perf_counter()
    with pytest.raises(ReasonerError, match="no answer within 0.3 s"):
        reasoner(server.url).reason(OBS)
    assert time.perf_counter() - start < 2.0
    assert len(server.requests) == 2  # one retry


def test_http_errors_retry_only_when_retryable(server, monkeypatch):
    monkeypatch.setenv("HUMA_TEST_KEY", "sk-secret-123")
    server.behaviour = "http401"
    with pytest.raises(ReasonerError, match="HTTP 401") as err:
        reasoner(server.url, api_key_env="HUMA_TEST_KEY").reason(OBS)
    assert "sk-secret" not in str(err.value) and len(server.requests) == 1
    server.behaviour, server.requests[:] = "http500", []
    with pytest.raises(ReasonerError, match="HTTP 500"):
        reasoner(server.url).reason(OBS)
    assert len(server.requests) == 2
    server.behaviour, server.requests[:] = "flaky", []
    assert reasoner(server.url).reason(OBS).plan.complete


def test_unreachable_server_and_bad_url():
    import socket

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()  # nothing listens there now
    with pytest.raises(ReasonerError, match="unreachable"):
        reasoner(f"http://127.0.0.1:{port}/v1", retries=0).reason(OBS)
    with pytest.raises(ReasonerError, match="base_url"):
        reasoner("127.0.0.1:8000")


PLAN_REPLY = json.dumps({"choices": [{"message": {"content": "[STOP] [STOP] [STOP]"}}]}).encode()


class ScriptedServer:
    """A raw HTTP server on 127.0.0.1: reads one request, then sends ``answer(conn)``; stops by itself."""

    def __init__(self, answer, lifetime_s=8.0):
        self.answer, self.requests, self.sent, self.answered = answer, [], 0, threading.Event()
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(lifetime_s)
        self.port = self.sock.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}/v1"
        self.end = time.monotonic() + lifetime_s
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        while time.monotonic() < self.end:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            with conn:
                conn.settimeout(max(self.end - time.monotonic(), 0.1))
                try:
                    self.requests.append(self._read_request(conn))
                    self.answer(self, conn)
                except OSError:  # the client gave up, or the lifetime is over
                    pass
                self.answered.set()

    @staticmethod
    def _read_request(conn):
        data = b""
        while b"\r\n\r\n" not in data:
            data += conn.recv(65536)
        head, body = data.split(b"\r\n\r\n", 1)
        headers = dict(line.split(": ", 1) for line in head.decode().split("\r\n")[1:])
        while len(body) < int(headers.get("Content-Length", 0)):
            body += conn.recv(65536)
        return headers

    def drip(self, conn, data, every_s=0.3):
        for byte in data:
            if time.monotonic() > self.end:
                return
            conn.sendall(bytes([byte]))
            self.sent += 1
            time.sleep(every_s)

    def close(self):
        self.end = 0.0
        self.sock.shutdown(socket.SHUT_RDWR)  # wakes the accept
        self.thread.join(timeout=10)
        self.sock.close()


def ok_head(length=None):
    head = "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nConnection: close\r\n"
    if length is not None:
        head += f"Content-Length: {length}\r\n"
    return (head + "\r\n").encode()


@pytest.mark.parametrize("where", ["headers", "body"])
def test_a_dripping_server_cannot_hold_a_call_past_its_deadline(where):
    def answer(server, conn):
        if where == "headers":
            server.drip(conn, ok_head(len(PLAN_REPLY)) + PLAN_REPLY)
        else:
            conn.sendall(ok_head(len(PLAN_REPLY)))
            server.drip(conn, PLAN_REPLY)

    server = ScriptedServer(answer)
    try:
        start = time.monotonic()
        with pytest.raises(ReasonerError, match="no complete answer within the 1 s deadline"):
            reasoner(server.url, timeout_s=5.0, deadline_s=1.0, retries=2).reason(OBS)
        assert time.monotonic() - start < 2.0
        assert len(server.requests) == 1  # the deadline covers the retries too
    finally:
        server.close()


def test_a_tls_handshake_that_never_ends_cannot_hold_a_call_past_its_deadline():
    with socket.create_server(("127.0.0.1", 0)) as silent:  # the kernel accepts; nobody ever answers
        start = time.monotonic()
        with pytest.raises(ReasonerError, match="no complete answer within the 1 s deadline"):
            reasoner(f"https://127.0.0.1:{silent.getsockname()[1]}/v1", timeout_s=5.0, deadline_s=1.0).reason(OBS)
        assert time.monotonic() - start < 2.0


@pytest.mark.parametrize("declared", [True, False])
def test_an_oversized_answer_is_refused_without_reading_it_all(declared):
    size = 30_000_000
    reply = PLAN_REPLY[:-1] + b" " * (size - len(PLAN_REPLY)) + b"}"

    def answer(server, conn):
        conn.sendall(ok_head(size if declared else None))
        for k in range(0, size, 1 << 16):
            conn.sendall(reply[k:k + (1 << 16)])
            server.sent = k + (1 << 16)

    server = ScriptedServer(answer)
    try:
        with pytest.raises(ReasonerError, match="over the 1048576-byte cap"):
            reasoner(server.url, timeout_s=5.0, retries=0).reason(OBS)
        assert server.answered.wait(timeout=10)
        assert server.sent < size // 2  # the client hung up long before the end
    finally:
        server.close()


def test_a_redirect_is_refused_and_the_key_stays_home(server, monkeypatch):
    monkeypatch.setenv("HUMA_TEST_KEY", "sk-secret-123")
    elsewhere = []

    class Elsewhere(BaseHTTPRequestHandler):
        """Another port: answers every method with a plan and records what it was sent."""

        def log_message(self, *args):
            pass

        def do_GET(self):
            elsewhere.append(dict(self.headers))
            self.send_response(200)
            self.send_header("Content-Length", str(len(PLAN_REPLY)))
            self.end_headers()
            self.wfile.write(PLAN_REPLY)

        do_POST = do_GET

    other = ThreadingHTTPServer(("127.0.0.1", 0), Elsewhere)
    threading.Thread(target=other.serve_forever, daemon=True).start()
    target = f"http://127.0.0.1:{other.server_address[1]}/v1/chat/completions"

    def answer(scripted, conn):
        conn.sendall(f"HTTP/1.1 302 Found\r\nLocation: {target}\r\nContent-Length: 0\r\n\r\n".encode())

    redirecting = ScriptedServer(answer)
    try:
        with pytest.raises(ReasonerError, match="HTTP 302.*redirects are not followed"):
            reasoner(redirecting.url, api_key_env="HUMA_TEST_KEY").reason(OBS)
        assert redirecting.requests[0]["Authorization"] == "Bearer sk-secret-123"
        assert elsewhere == []  # neither the key nor the request went to the other server
    finally:
        redirecting.close()
        other.shutdown()
        other.server_close()


def test_url_credentials_are_refused_and_never_shown():
    from huma.reasoning.backends.bounded_http import redact_credentials

    assert redact_credentials("--base-url https://ann:pw@example.org:8000/v1 x") == "--base-url https://***@example.org:8000/v1 x"
    for url in ("ftp://ann:pw@127.0.0.1/v1", "http://ann:pw@127.0.0.1:9/v1"):
        with pytest.raises(ReasonerError) as err:  # before any request: the host would be looked up with "ann:pw@"
            reasoner(url)
        assert "pw" not in str(err.value) and "***@127.0.0.1" in str(err.value)


def test_a_missed_deadline_is_a_counted_fallback_of_the_hybrid():
    from huma.actions import Action
    from huma.hybrid.controller import HumaConfig, HumaPolicy

    from tests.conftest import ForwardPolicy as Forward

    server = ScriptedServer(lambda s, conn: s.drip(conn, ok_head(len(PLAN_REPLY)) + PLAN_REPLY))
    try:
        policy = HumaPolicy(Forward(), reasoner(server.url, timeout_s=5.0, deadline_s=1.0), HumaConfig())
        policy.reset({})
        close = {**OBS, "closest_human": np.array([0.3], np.float32)}
        start = time.monotonic()
        actions = [policy.act(close, {}) for _ in range(3)]
        assert time.monotonic() - start < 2.0
    finally:
        server.close()
    stats = policy.episode_stats()
    assert actions == [Action.FORWARD] * 3  # the RL policy kept driving
    assert stats["vlm_calls"] == 1 and stats["vlm_fallbacks"] == 1
    assert "deadline" in stats["vlm_errors"][0]


def test_the_served_prompt_follows_the_card_of_the_served_directory(server, tmp_path):
    """``transformers serve DIR`` names the model by its path: the client reads DIR's card, asks for
    its plan length and cuts the answer where the in-process model stops."""
    model = tmp_path / "model"
    model.mkdir()
    write_prompt_card(model, {"max_actions": 2, "path_line": True, "people_line": True})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the default n = 8 is capped quietly
        served = reasoner(server.url, ReasonerConfig(), model=str(model))
    assert (served.config.n_actions, served.config.people_line) == (2, True)
    res = served.reason({**OBS, "people": np.array([[1.0, 0.0, 0.0, 0.0]])})
    user = server.requests[0]["messages"][1]["content"][1]["text"]
    assert "Actions wanted: 2." in user and "People: 1.00 m at +0.00 rad (ahead), standing." in user
    assert server.requests[0]["max_tokens"] == 16 and server.requests[0]["model"] == str(model)
    assert res.raw_text == "[PAUSE] [LEFT]" and res.plan.complete  # the server wrote three tokens
    with pytest.warns(ReasonerWarning, match=r"huma_prompt.json: the prompt card overrides the asked n_actions 3 -> 2"):
        assert reasoner(server.url, model=str(model)).config.n_actions == 2
    other = tmp_path / "served-as-qwen"
    other.mkdir()
    assert reasoner(server.url, ReasonerConfig(), model="qwen", card=str(model / "huma_prompt.json")).config.people_line
    with pytest.raises(ReasonerError, match=f"prompt card {other}: no huma_prompt.json there"):
        reasoner(server.url, model="qwen", card=str(other))
    (model / "huma_prompt.json").write_text('{"max_actions": "two"}')
    with pytest.raises(ReasonerError, match="huma_prompt.json: expected an object"):
        reasoner(server.url, model=str(model))


def test_a_missing_card_is_a_one_line_warning(server, tmp_path):
    with pytest.warns(ReasonerWarning, match=r"^served model qwen3-vl:2b: no huma_prompt.json here \(name the served "
                                             r"directory as the model, or give its card\); the prompt follows the "
                                             r"caller's settings \(path_line True, people_line False, n 3\)"):
        OpenAIReasoner(OpenAIConfig(server.url, "qwen3-vl:2b"), ReasonerConfig(n_actions=3))
    with pytest.warns(ReasonerWarning, match="its directory has no huma_prompt.json"):
        OpenAIReasoner(OpenAIConfig(server.url, str(tmp_path)))


def test_an_answer_in_another_format_is_warned_about_or_refused(server):
    served = reasoner(server.url)
    server.message = {"role": "assistant", "content": "Sure! I would go [LEFT] [LEFT] [PAUSE]."}
    with pytest.warns(ReasonerWarning, match=r"served model qwen3-vl:2b answered 'Sure! I would go \[LEFT\] \[LEFT\] "
                                             r"\[PAUSE\]', not action tokens only"):
        res = served.reason(OBS)
    assert res.plan.complete and res.raw_text == "Sure! I would go [LEFT] [LEFT] [PAUSE]"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once; the rest are counted
        served.reason(OBS)
    assert served.off_format_answers == 2
    server.message = {"role": "assistant", "content": None, "reasoning_content": "[LEFT] [LEFT] [LEFT]"}
    with pytest.raises(ReasonerError, match="content is NoneType, not text \\(its text is in reasoning_content"):
        served.reason(OBS)
    server.message = {"role": "assistant", "content": [{"type": "text", "text": "[LEFT]"}]}
    with pytest.raises(ReasonerError, match="content is list, not text$"):
        served.reason(OBS)


def test_an_http_error_shows_the_server_s_reason(server):
    server.behaviour = "http404"
    with pytest.raises(ReasonerError, match="HTTP 404 Not Found: nope$"):
        reasoner(server.url).reason(OBS)
