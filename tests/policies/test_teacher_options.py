"""``huma eval --teacher FIELD=VALUE``: a labelling variant of the teacher from the command line."""

import pytest

from huma.actions import Action
from huma.cli.main import build_parser, policy_spec_from_args
from huma.errors import HumaError
from huma.policies.teacher import parse_teacher_overrides


def spec(*argv):
    return policy_spec_from_args(build_parser().parse_args(["eval", "--out", "unused", *argv]))


def test_values_take_the_fields_types():
    assert parse_teacher_overrides(["w_ps=3", "memory_steps=100", "actions=rl", "people=seen"]) == {
        "w_ps": 3.0, "memory_steps": 100, "actions": "rl", "people": "seen"}


def test_the_four_action_teacher_never_pauses_or_backs_off():
    teacher = spec("--policy", "teacher", "--teacher", "actions=rl", "--teacher", "w_ps=3").build()
    assert teacher.config.actions == "rl" and teacher.config.w_ps == 3.0
    assert not {int(Action.PAUSE), int(Action.BACKWARD)} & set(teacher.seqs.ravel().tolist())
    six = spec("--policy", "teacher").build()
    assert {int(Action.PAUSE), int(Action.BACKWARD)} <= set(six.seqs.ravel().tolist())


def test_the_explorer_keeps_its_own_default_beside_an_override():
    explorer = spec("--policy", "explorer", "--teacher", "w_ps=2").build()
    assert explorer.config.w_ps == 2.0 and explorer.config.w_arrive == 0.5


@pytest.mark.parametrize("pair, words", [
    ("w_ps", "expected FIELD=VALUE"),
    ("wps=3", "unknown TeacherConfig field 'wps'"),
    ("memory_steps=1.5", "memory_steps takes an integer, got '1.5'"),
])
def test_bad_pairs_get_one_line_errors(pair, words):
    with pytest.raises(HumaError, match=words):
        parse_teacher_overrides([pair])


def test_other_policies_refuse_teacher_fields():
    with pytest.raises(HumaError, match="--teacher applies to --policy teacher or explorer, not 'astar'"):
        spec("--policy", "astar", "--teacher", "w_ps=3")


def test_an_unknown_action_set_is_refused():
    with pytest.raises(HumaError, match="TeacherConfig.actions must be 'all' or 'rl'"):
        spec("--policy", "teacher", "--teacher", "actions=six").build()
