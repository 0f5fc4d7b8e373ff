import math
import time

import numpy as np
import pytest

from huma.actions import Action
from huma.reasoning import FuseConfig, Modality, PlanStatus, Task, Telemetry, build_prompt, fuse, parse_plan
from huma.reasoning.fuse import depth_to_uint8


def synthetic_depth(h=64, w=64):
    """Far wall (0.8) with a near box (0.1) in the middle: one sharp depth edge."""
    d = np.full((h, w, 1), 0.8, np.float32)
    d[20:44, 20:44, 0] = 0.1
    return d


def synthetic_rgb(h=64, w=64, seed=0):
    return np.random.default_rng(seed).integers(0, 255, (h, w, 3), dtype=np.uint8)


GOAL_AHEAD = np.array([3.0, 0.0], np.float32)


@pytest.mark.parametrize(
    "modality, width",
    [(Modality.DEPTH_JET, 64), (Modality.DEPTH_JET_ARROW, 64), (Modality.RGB_CLAHE, 64),
     (Modality.RGB_ARROW, 64), (Modality.RGB_DEPTH, 128), (Modality.RGB_DEPTH_ARROW, 128)],
)
def test_fuse_shapes_all_modalities(modality, width):
    img = fuse(synthetic_depth(), GOAL_AHEAD, synthetic_rgb(), FuseConfig(modality=modality))
    assert img.shape == (64, width, 3) and img.dtype == np.uint8


def test_fuse_colours_near_red_far_blue_and_white_edges():
    img = fuse(synthetic_depth(), GOAL_AHEAD, config=FuseConfig(modality=Modality.DEPTH_JET))
    near = img[32, 32].astype(int)
    far = img[5, 5].astype(int)
    assert near[0] > near[2] + 100  # red dominates where the box is near
    assert far[2] > far[0] + 100  # blue dominates on the far wall
    assert (img[20:44, 19:21] == 255).all(axis=-1).any()  # Canny edge at the box border is white
    assert not (img[5:15, 5:15] == 255).all(axis=-1).any()  # no edges on the flat wall


def test_near_is_blue_when_inverted():
    img = fuse(synthetic_depth(), GOAL_AHEAD, config=FuseConfig(modality=Modality.DEPTH_JET, near_is_red=False))
    assert img[32, 32, 2] > img[32, 32, 0] + 100


def test_arrow_is_green_and_leans_toward_goal_side():
    depth = np.full((64, 64), 0.5, np.float32)  # flat: no edges, uniform colour
    left = fuse(depth, np.array([5.0, math.pi / 4]))
    right = fuse(depth, np.array([5.0, -math.pi / 4]))
    def green(img):
        return (img[:, :, 1] > 200) & (img[:, :, 0] < 80) & (img[:, :, 2] < 80)
    cols_left = np.nonzero(green(left))[1]
    cols_right = np.nonzero(green(right))[1]
    assert cols_left.size > 20 and cols_right.size > 20
    assert cols_left.mean() < 32 < cols_right.mean()


def test_depth_nan_inf_and_bad_shapes():
    d = np.array([[np.nan, np.inf], [0.5, 2.0]], np.float32)
    assert depth_to_uint8(d).tolist() == [[0, 255], [128, 255]]
    with pytest.raises(ValueError, match="depth"):
        fuse(np.zeros((4, 4, 3), np.float32), GOAL_AHEAD)
    with pytest.raises(ValueError, match="needs an rgb"):
        fuse(synthetic_depth(), GOAL_AHEAD, None, FuseConfig(modality=Modality.RGB_ARROW))
    with pytest.raises(ValueError, match="pointgoal"):
        fuse(synthetic_depth(), np.array([np.nan, 0.0]))


def test_prompt_contains_telemetry_rules_and_vocabulary():
    p = build_prompt(Telemetry(3.2, -0.4, 1.1), 8)
    assert "3.20 m" in p.user and "-0.40 rad" in p.user and "1.10 m" in p.user and "8" in p.user
    for token in ["[STOP]", "[FORWARD]", "[LEFT]", "[RIGHT]", "[BACKWARD]", "[PAUSE]"]:
        assert token in p.system
    assert "only when you have arrived at the goal" in p.system
    assert "[PAUSE] waits" in p.system
    assert "red means near" in p.system
    full = build_prompt(Telemetry(3.2, -0.4, 100.0), 4, Task.FULL)
    assert "Explanation:" in full.user and "none visible" in full.user


@pytest.mark.parametrize(
    "text, n, status, actions",
    [
        ("[FORWARD] [LEFT] [RIGHT]", 3, PlanStatus.COMPLETE, "FLR"),
        ("[FORWARD] [LEFT] [RIGHT] [STOP]", 2, PlanStatus.COMPLETE, "FL"),
        ("[forward][ Pause ]", 3, PlanStatus.TRUNCATED, "FP"),
        ("go forward then left", 3, PlanStatus.UNPARSEABLE, ""),
        ("", 1, PlanStatus.UNPARSEABLE, ""),
        ("[FORWARD", 1, PlanStatus.UNPARSEABLE, ""),
        ("[JUMP] [FLY] [BACKWARD]", 1, PlanStatus.COMPLETE, "B"),
        ("\x00\uffff[STOP]\n\n", 1, PlanStatus.COMPLETE, "S"),
        ("Perception: [STOP] a man\nAction: [LEFT] [LEFT]\nExplanation: no [STOP]", 2, PlanStatus.COMPLETE, "LL"),
        ("**Action:** [PAUSE]\n- Explanation: wait [FORWARD]", 1, PlanStatus.COMPLETE, "P"),
        ("Action: none\nExplanation: [RIGHT]", 1, PlanStatus.COMPLETE, "R"),
    ],
)
def test_parser_adversarial(text, n, status, actions):
    letters = {"F": Action.FORWARD, "L": Action.LEFT, "R": Action.RIGHT, "S": Action.STOP,
               "P": Action.PAUSE, "B": Action.BACKWARD}
    plan = parse_plan(text, n)
    assert plan.status is status
    assert plan.actions == tuple(letters[c] for c in actions)
    assert plan.raw == text


@pytest.mark.parametrize("garbage", [None, 42, b"[STOP] \xff\xfe", ["[STOP]"], object()])
def test_parser_never_raises_on_non_text(garbage):
    plan = parse_plan(garbage, 8)
    assert plan.status in (PlanStatus.UNPARSEABLE, PlanStatus.TRUNCATED)


def test_parser_is_fast_on_huge_output():
    text = ("Action: [FORWARD\n" * 20000) + "[LEFT]" * 50000
    start = time.perf_counter()
    plan = parse_plan(text, 8)
    assert time.perf_counter() - start < 1.0
    assert plan.status in (PlanStatus.COMPLETE, PlanStatus.UNPARSEABLE)


def test_plan_prefix_stops_where_in_process_generation_stops():
    from huma.reasoning.plan import is_token_list, plan_prefix

    assert plan_prefix("[LEFT] [RIGHT] [PAUSE] and more", 2) == "[LEFT] [RIGHT]"
    assert plan_prefix("[BACKWARD]<|im_end|>[LEFT]", 1) == "[BACKWARD]"
    assert plan_prefix("Action: [PAUSE]\nExplanation: not [LEFT]", 1) == "Action: [PAUSE]"
    assert plan_prefix("[LEFT] only one", 2) == "[LEFT] only one"  # no complete plan: all of it
    assert is_token_list(" [LEFT]  [ right ]\n") and not is_token_list("Sure: [LEFT]") and not is_token_list("")
