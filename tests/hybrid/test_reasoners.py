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
