"""A real ``transformers serve`` on 127.0.0.1 gives the plans the same weights give in-process.

Optional: it needs the ``[serve]`` extra (fastapi, uvicorn, openai) beside ``[vlm]`` and is
skipped without it. The server runs the tiny random model the tests build, with a prompt card,
from its directory (``--trust-remote-code`` loads the image-only processor saved there); it is
offline (no hub, no update check), must answer ``/health`` within ``START_TIMEOUT_S`` and is
always stopped, its whole process group, also when a test fails. A random model is a strict
check: any difference in the prompt, the image tokens or the decoding changes its answer.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
import warnings

import numpy as np
import pytest

pytest.importorskip("transformers", reason="the [vlm] extra (transformers) is not installed")
for _module in ("fastapi", "uvicorn", "openai"):
    pytest.importorskip(_module, reason="the [serve] extra is not installed: pip install 'huma[serve]'")

from huma.reasoning.backends.openai_backend import OpenAIConfig, OpenAIReasoner  # noqa: E402
from huma.reasoning.backends.transformers_backend import TransformersConfig, TransformersReasoner  # noqa: E402
from huma.reasoning.card import write_prompt_card  # noqa: E402
from huma.reasoning.reasoner import ReasonerWarning  # noqa: E402

START_TIMEOUT_S = 50.0
CARD = {"max_actions": 2, "path_line": True, "people_line": True}


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def wait_until_healthy(proc: subprocess.Popen, url: str, log_path) -> None:
    """``/health`` answers once the model of the command line is loaded; a bounded wait."""
    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))  # 127.0.0.1 only, never a proxy
    deadline = time.monotonic() + START_TIMEOUT_S
    while True:
        if proc.poll() is not None:
            pytest.fail(f"transformers serve exited with {proc.returncode}: {log_path.read_text()[-2000:]}")
        try:
            with opener.open(url, timeout=1.0) as answer:
                if answer.status == 200:
                    return
        except OSError:
            pass
        if time.monotonic() > deadline:
            pytest.fail(f"transformers serve: no /health within {START_TIMEOUT_S:g} s: {log_path.read_text()[-2000:]}")
        time.sleep(0.2)


def stop(proc: subprocess.Popen) -> None:
    """SIGTERM to the server's process group (the server and its model's process), SIGKILL after 10 s."""
    for sig, wait_s in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait_s)
        except subprocess.TimeoutExpired:
            continue
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # a model's process left behind
        except ProcessLookupError:
            pass
        return


@pytest.fixture(scope="module")
def served(tiny_dir, tmp_path_factory):
    """(model directory, base URL) of a running ``transformers serve`` of a copy of the tiny model."""
    root = tmp_path_factory.mktemp("served")
    model = root / "model"
    shutil.copytree(tiny_dir, model)
    write_prompt_card(model, CARD)
    port = free_port()
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_HUB_DISABLE_UPDATE_CHECK": "1",
           "HF_MODULES_CACHE": str(root / "modules"), "OMP_NUM_THREADS": "1", "TRANSFORMERS_VERBOSITY": "error"}
    log_path = root / "serve.log"
    with open(log_path, "w") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "transformers.cli.transformers", "serve", str(model), "--host", "127.0.0.1",
             "--port", str(port), "--device", "cpu", "--dtype", "float32", "--trust-remote-code",
             "--log-level", "warning"],
            stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True,
        )
    try:
        wait_until_healthy(proc, f"http://127.0.0.1:{port}/health", log_path)
        yield model, f"http://127.0.0.1:{port}/v1"
    finally:
        stop(proc)


def observations(count: int = 4, seed: int = 0):
    """Depth frames of 96 and 224 px (scaled up into the pixel budget, and kept), people and a path."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        size = (96, 224)[k % 2]
        yield {"depth": rng.random((size, size, 1), dtype=np.float32),
               "pointgoal": np.array([rng.uniform(1, 6), rng.uniform(-2, 2)]),
               "closest_human": np.array([rng.uniform(0.5, 3)]), "path_point": np.array([1.0, rng.uniform(-1, 1)]),
               "people": rng.uniform(-2, 2, (1 + k % 2, 4))}


def test_served_plans_equal_the_in_process_plans_of_the_same_weights(served):
    model, url = served
    in_process = TransformersReasoner(TransformersConfig(str(model)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        remote = OpenAIReasoner(OpenAIConfig(base_url=url, model=str(model), timeout_s=20.0, deadline_s=30.0))
        assert remote.config == in_process.config and remote.config.n_actions == CARD["max_actions"]
        for obs in observations():
            want, got = in_process.reason(obs), remote.reason(obs)
            assert got.prompt_tokens == want.prompt_tokens  # the same chat template, text and image tokens
            assert got.raw_text == want.raw_text and got.plan == want.plan
    # the random model does not write bare tokens (a format warning), but the card and the directory are in order
    assert all("answered" in str(w.message) for w in caught if issubclass(w.category, ReasonerWarning))


def test_the_server_is_told_greedy_decoding_and_the_plan_budget(served):
    """The same request twice gives the same answer: greedy, whatever the server's generation config."""
    model, url = served
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ReasonerWarning)
        remote = OpenAIReasoner(OpenAIConfig(base_url=url, model=str(model), timeout_s=20.0, deadline_s=30.0))
        obs = next(observations(1, seed=3))
        first, second = remote.reason(obs), remote.reason(obs)
    assert first.raw_text == second.raw_text
    assert 0 < first.completion_tokens <= 8 * CARD["max_actions"]
