"""The served reasoner's settings on the command line."""

import pytest

from huma.cli.bench import settings_from_args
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

