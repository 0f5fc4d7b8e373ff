"""Each hybrid setting is defined once: the key lists and the defaults come from ``HybridSettings``."""

from huma.hybrid.settings import HUMA_KEYS, HUMA_ONLY_KEYS, VLM_KEYS, HumaConfig, HybridSettings, huma_settings
from huma.reasoning.plan import DEFAULT_PLAN_LENGTH
from huma.reasoning.reasoner import ReasonerConfig


def test_key_lists_come_from_the_settings_fields():
    assert HUMA_KEYS == ("checkpoint", "reasoner", "model", "adapter", "base_url", "timing", "latency", "lead",
                         "anticipate", "arrival_check", "rollout_check", "think_clearance", "clock", "theta",
                         "window", "plan_length", "modality", "deterministic", "fast_policy", "trigger",
                         "trigger_radius", "radius", "comparison", "recover_steps", "unsafe_clearance", "timeout",
                         "stuck_turns", "stuck_steps", "reasoner_deadline", "prompt_card")
    assert VLM_KEYS == ("reasoner", "model", "adapter", "base_url", "timing", "latency", "plan_length", "modality",
                        "timeout", "reasoner_deadline", "prompt_card")
    assert HUMA_ONLY_KEYS == ("checkpoint", "lead", "think_clearance", "theta", "window", "deterministic",
                              "stuck_turns", "stuck_steps")


def test_default_settings_are_the_default_config():
    assert huma_settings({}).huma_config() == HumaConfig()
    assert HybridSettings().huma_config() == HumaConfig()
    assert HumaConfig().plan_length == ReasonerConfig().n_actions == DEFAULT_PLAN_LENGTH


def test_none_takes_the_default_except_where_it_switches_a_rule_off():
    config = huma_settings({"theta": None, "plan_length": None, "stuck_turns": None, "recover_steps": None}).huma_config()
    assert config.switch.theta == HybridSettings.theta and config.plan_length == DEFAULT_PLAN_LENGTH
    assert config.stuck_turns is None and config.queue.recover_steps is None
    assert config.stuck_steps == HumaConfig.stuck_steps

