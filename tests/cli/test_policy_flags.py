"""The hybrid's ``huma eval`` flags set ``HybridSettings`` fields and show their defaults, so none can drift."""

import argparse
import re

from huma.cli.main import add_policy_arguments, hybrid_flag_keys, policy_spec_from_args
from huma.hybrid.settings import FIELDS, HybridSettings


def eval_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    add_policy_arguments(parser)
    return parser


def test_every_hybrid_flag_is_a_settings_field_and_shows_its_default():
    actions = {a.option_strings[0]: a for a in eval_parser()._actions if a.option_strings}
    shown = 0
    for key, f in FIELDS.items():
        flag = f.metadata["flag"]
        if flag is None:
            continue
        action = actions[flag]
        assert action.default in (None, False), flag  # omitted, the setting keeps its default
        assert action.dest == key or flag == "--sample", flag
        quoted = re.search(r"\(default ([^;)]+)", action.help)  # a value, not "(default: ...)"
        if quoted:
            assert quoted.group(1) == str(getattr(HybridSettings, key)), flag
            shown += 1
    assert shown >= 7  # reasoner, timing, theta, window, plan length and both stuck counts


def test_omitted_flags_pass_no_setting():
    for policy in ("huma", "vlm"):
        assert policy_spec_from_args(eval_parser().parse_args(["--policy", policy])).kwargs == {}


def test_each_same_named_flag_reaches_its_setting():
    keys = hybrid_flag_keys()
    assert keys == ("checkpoint", "reasoner", "model", "adapter", "base_url", "timing", "latency", "lead",
                    "think_clearance", "theta", "window", "plan_length", "modality", "stuck_turns", "stuck_steps",
                    "reasoner_deadline", "prompt_card")
    numeric = ("lead", "think_clearance", "theta", "window", "plan_length", "reasoner_deadline")
    args = ["--policy", "huma", "--sample"]
    for key in keys:
        args += [f"--{key.replace('_', '-')}", "7" if key in numeric else "x"]
    kwargs = policy_spec_from_args(eval_parser().parse_args(args)).kwargs
    assert set(kwargs) == {*keys, "deterministic"} and kwargs["deterministic"] is False
