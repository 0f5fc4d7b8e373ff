"""Reasoners by name: the registry rejects an unknown name in one line."""

import pytest

from huma.errors import HumaError
from huma.hybrid.reasoners import REASONER_NAMES, REASONERS, make_reasoner
from huma.reasoning.backends.teacher_backend import TeacherReasoner


def test_unknown_reasoner_is_a_one_line_error():
    assert REASONER_NAMES == tuple(REASONERS) == ("teacher", "transformers", "openai", "shipped")
    with pytest.raises(HumaError) as err:
        make_reasoner("oracle")
    assert str(err.value) == "--reasoner must be one of teacher, transformers, openai, shipped, got 'oracle'"


def test_the_registry_builds_the_named_reasoner():
    reasoner = make_reasoner("teacher", plan_length=3)
    assert isinstance(reasoner, TeacherReasoner) and reasoner.config.n_actions == 3


def test_served_reasoner_options_are_refused_where_they_do_nothing(tmp_path):
    from huma.reasoning.card import write_prompt_card

    with pytest.raises(HumaError, match="--adapter applies to in-process reasoners; serve the model with its adapter merged"):
        make_reasoner("openai", model="m", base_url="http://127.0.0.1:9/v1", adapter="lora/")
    with pytest.raises(HumaError, match="prompt_card applies to --reasoner openai; teacher reads"):
        make_reasoner("teacher", prompt_card=str(tmp_path))
    write_prompt_card(tmp_path, {"max_actions": 1, "people_line": True})
    served = make_reasoner("openai", model="m", base_url="http://127.0.0.1:9/v1", prompt_card=str(tmp_path))
    assert (served.config.n_actions, served.config.people_line) == (1, True)
