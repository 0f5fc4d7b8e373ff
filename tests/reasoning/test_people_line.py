"""The tracked-people line of the prompt and the prompt card of a model directory."""

import math

import numpy as np
import pytest

from huma.reasoning import Telemetry, build_prompt
from huma.reasoning.prompt import TrackedPerson, people_text
from huma.reasoning.reasoner import ReasonerError, tracked_people


@pytest.mark.parametrize(
    "person, words",
    [
        (TrackedPerson(2.0, 0.0, -0.5, 0.0), "approaching"),
        (TrackedPerson(2.0, 0.0, 0.5, 0.0), "moving away"),
        (TrackedPerson(2.0, 0.0, 0.0, 0.5), "passing, moving left"),
        (TrackedPerson(2.0, 2.0, -0.4, -0.4), "approaching, moving right"),
        (TrackedPerson(2.0, 0.0, 0.05, -0.05), "standing"),
    ],
)
def test_motion_words(person, words):
    assert person.motion() == words


def test_people_text_lists_the_two_nearest_within_range():
    assert people_text(None) == "People: not tracked."
    assert people_text(()) == "People: none within 6 m."
    assert people_text((TrackedPerson(7.0, 0.0, 0.0, 0.0),)) == "People: none within 6 m."
    far, near, middle = TrackedPerson(5.0, 0.0, 0, 0), TrackedPerson(0.0, 1.2, 0, 0), TrackedPerson(-2.0, 0.0, 0, 0)
    text = people_text((far, near, middle))
    assert text == ("People: 1.20 m at +1.57 rad (left), standing; "
                    "2.00 m at +3.14 rad (behind left), standing.")


def test_prompt_has_the_people_line_when_asked():
    tel = Telemetry(3.0, 0.1, 1.5, people=(TrackedPerson(1.5, 0.0, -0.4, 0.0),))
    assert "People: 1.50 m at +0.00 rad (ahead), approaching." in build_prompt(tel, 8, people_line=True).user
    assert "People:" not in build_prompt(tel, 8).user
    paper = build_prompt(tel, 8, path_line=False).user
    assert paper.startswith("Goal: 3.00 m away at +0.10 rad (left). Closest human: 1.50 m. Actions wanted: 8.")


def test_people_come_from_the_tracker_fields_in_the_robot_frame():
    # robot at (1, 1) facing +y; a person 2 m ahead of it walking towards it
    info = {"robot_position": np.array([1.0, 1.0]), "robot_yaw": math.pi / 2,
            "human_positions": np.array([[1.0, 3.0]]), "human_velocities": np.array([[0.0, -0.5]])}
    (person,) = tracked_people({}, info)
    assert (person.x, person.y, person.vx, person.vy) == pytest.approx((2.0, 0.0, -0.5, 0.0))
    assert person.motion() == "approaching"
    assert tracked_people({}, {"robot_position": np.zeros(2)}) is None
    assert tracked_people({}, None) is None


def test_people_from_the_observation_win_and_bad_shapes_are_named():
    info = {"robot_position": np.zeros(2), "robot_yaw": 0.0,
            "human_positions": np.array([[5.0, 0.0]]), "human_velocities": np.zeros((1, 2))}
    (person,) = tracked_people({"people": [[1.0, -1.0, 0.0, 0.3]]}, info)
    assert (person.x, person.y) == (1.0, -1.0)
    assert tracked_people({"people": np.zeros((0, 4))}, info) == ()
    with pytest.raises(ReasonerError, match=r"observation\['people'\]: expected \(K, 4\)"):
        tracked_people({"people": [[1.0, 2.0]]}, info)


def test_prompt_card_sets_the_lines_a_model_was_trained_with(tmp_path, tiny_dir):
    import shutil

    from huma.reasoning.backends.transformers_backend import TransformersConfig, TransformersReasoner
    from huma.reasoning.card import PromptCardError, card_from_user_texts, prompt_card, write_prompt_card

    assert prompt_card(tmp_path) == {} and prompt_card(None) == {}
    model = tmp_path / "model"
    shutil.copytree(tiny_dir, model)
    write_prompt_card(model, {"people_line": True, "path_line": False})
    reasoner = TransformersReasoner(TransformersConfig(str(model)))
    assert reasoner.config.people_line is True and reasoner.config.path_line is False
    _, prompt = reasoner.build_inputs({"pointgoal": [2.0, 0.0], "depth": np.ones((32, 32, 1), np.float32)},
                                      {"robot_position": np.zeros(2), "robot_yaw": 0.0,
                                       "human_positions": np.array([[1.0, 0.0]]), "human_velocities": np.zeros((1, 2))})
    assert "People: 1.00 m at +0.00 rad (ahead), standing." in prompt.user and "Path:" not in prompt.user
    assert card_from_user_texts(["Goal: x. Path: y. Last action: none. People: z. Actions wanted: 1.",
                                 "Goal: x. Path: y. Actions wanted: 8."]) == \
        {"path_line": True, "people_line": False, "max_actions": 8}
    for bad in ('{"people_line": "yes"}', '{"max_actions": 0}', '{"max_actions": true}', '{"n": 1}'):
        (model / "huma_prompt.json").write_text(bad)
        with pytest.raises(PromptCardError, match="huma_prompt.json: expected an object with boolean keys"):
            prompt_card(model)
    with pytest.raises(ReasonerError, match="huma_prompt.json"):
        TransformersReasoner(TransformersConfig(str(model)))
    (model / "huma_prompt.json").write_text("{")
    with pytest.raises(PromptCardError, match="huma_prompt.json: not valid JSON"):
        prompt_card(model)


def test_a_model_is_never_asked_for_a_longer_plan_than_it_was_trained_on(tmp_path, tiny_dir):
    import shutil

    from huma.reasoning.backends.transformers_backend import TransformersConfig, TransformersReasoner
    from huma.reasoning.card import write_prompt_card
    from huma.reasoning.reasoner import ReasonerConfig

    model = tmp_path / "model"
    shutil.copytree(tiny_dir, model)
    write_prompt_card(model, {"max_actions": 1})
    obs = {"pointgoal": [2.0, 0.0], "depth": np.ones((32, 32, 1), np.float32)}
    reasoner = TransformersReasoner(TransformersConfig(str(model)), ReasonerConfig(n_actions=8))
    assert reasoner.config.n_actions == 1
    assert "Actions wanted: 1." in reasoner.build_inputs(obs, {})[1].user
    write_prompt_card(model, {"max_actions": 8})
    assert TransformersReasoner(TransformersConfig(str(model)), ReasonerConfig(n_actions=4)).config.n_actions == 4


def test_a_card_over_a_setting_the_caller_changed_is_a_one_line_warning():
    import warnings

    from huma.reasoning.card import apply_card
    from huma.reasoning.reasoner import ReasonerConfig, ReasonerWarning

    card = {"max_actions": 1, "path_line": True, "people_line": True}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the documented defaults follow the card quietly
        config = apply_card(ReasonerConfig(), card, "model/huma_prompt.json")
        assert (config.n_actions, config.path_line, config.people_line) == (1, True, True)
        assert apply_card(ReasonerConfig(n_actions=1), card, "c").n_actions == 1
        assert apply_card(ReasonerConfig(n_actions=4), {"max_actions": 8}, "c").n_actions == 4
    with pytest.warns(ReasonerWarning, match=r"^model/huma_prompt.json: the prompt card overrides the asked "
                                             r"path_line False -> True, n_actions 4 -> 1: the model was trained so$"):
        config = apply_card(ReasonerConfig(n_actions=4, path_line=False), card, "model/huma_prompt.json")
    assert (config.n_actions, config.path_line) == (1, True)
