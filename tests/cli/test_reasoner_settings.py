"""The served reasoner's settings on the command line: its deadline, and no URL credentials in what is written."""

import pytest

from huma.bench.paper import Run
from huma.bench.runner import PolicySpec
from huma.cli.bench import command_line, settings_from_args
from huma.cli.main import build_parser, policy_spec_from_args
from huma.errors import HumaError

URL = "http://127.0.0.1:9/v1"  # nothing is sent: building a reasoner makes no request


def parse(*argv):
    return build_parser().parse_args(list(argv))


def test_reasoner_deadline_reaches_the_served_reasoner_from_eval_bench_and_ros_run(tmp_path):
    served = ("--reasoner", "openai", "--base-url", URL, "--model", "m")
    spec = policy_spec_from_args(parse("eval", "--out", "unused", "--policy", "vlm", *served, "--reasoner-deadline", "2.5"))
    assert spec.build().reasoner.backend.deadline_s == 2.5
    assert policy_spec_from_args(parse("eval", "--out", "unused", "--policy", "vlm", *served)).build() \
        .reasoner.backend.deadline_s == 30.0  # the default

    settings = settings_from_args(parse("bench", "--no-maps", *served, "--reasoner-deadline", "4"), tmp_path)
    assert settings.reasoner["reasoner_deadline"] == 4.0

    from huma.cli.ros import _policy

    args = parse("ros", "run", "--policy", "huma", *(f"--policy-arg={kv}" for kv in (
        "fast_policy=astar", "reasoner=openai", f"base_url={URL}", "model=m", "reasoner_deadline=3")))
    assert _policy(args).reasoner.backend.deadline_s == 3.0

    with pytest.raises(HumaError, match="--reasoner-deadline applies to --reasoner openai"):
        policy_spec_from_args(parse("eval", "--out", "unused", "--policy", "vlm", "--reasoner", "teacher",
                                    "--reasoner-deadline", "2")).build()


def test_prompt_card_flag_reaches_the_served_reasoner(tmp_path):
    (tmp_path / "huma_prompt.json").write_text('{"path_line": true, "people_line": false, "max_actions": 1}')
    served = ("--reasoner", "openai", "--base-url", URL, "--model", "m")
    spec = policy_spec_from_args(parse("eval", "--out", "unused", "--policy", "vlm", *served, "--prompt-card", str(tmp_path)))
    assert spec.kwargs["prompt_card"] == str(tmp_path)
    reasoner = spec.build().reasoner
    assert reasoner.backend.card == str(tmp_path) and reasoner.config.n_actions == 1  # the card caps the plan
    with pytest.raises(HumaError, match="prompt_card applies to --reasoner openai"):
        policy_spec_from_args(parse("eval", "--out", "unused", "--policy", "vlm", "--reasoner", "teacher",
                                    "--prompt-card", str(tmp_path))).build()


def test_bench_writes_no_url_credentials():
    argv = ["bench", "--reasoner", "openai", "--base-url", "https://ann:pw@example.org/v1", "--model", "m"]
    assert command_line(argv) == "huma bench --reasoner openai --base-url https://***@example.org/v1 --model m"

    def run(url):
        return Run(PolicySpec("vlm", {"reasoner": "openai", "base_url": url, "model": "m"}), "val")

    # the run folder's name is a digest of the recipe: the password is not in it
    assert run("https://ann:pw@example.org/v1").key == run("https://ann:other@example.org/v1").key
    assert run("https://ann:pw@example.org/v1").key != run("https://example.org/v1").key
