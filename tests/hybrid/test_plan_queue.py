import numpy as np
import pytest

from huma.actions import Action
from huma.errors import HumaError
from huma.hybrid.plan_queue import PlanQueue, QueueConfig, forward_clearance

F, L, R, S, P = Action.FORWARD, Action.LEFT, Action.RIGHT, Action.STOP, Action.PAUSE


def obs(goal_m=5.0, ahead_m=10.0):
    depth = np.ones((16, 16, 1), np.float32)
    depth[:, 6:10] = ahead_m / 10.0
    return {"depth": depth, "pointgoal": np.array([goal_m, 0.0], np.float32)}


def test_plan_runs_in_order_then_is_exhausted():
    q = PlanQueue(QueueConfig(recover_steps=None))
    q.load([L, F, R])
    assert [q.next_action(obs(), True) for _ in range(4)] == [L, F, R, None]
    assert q.drops == {"exhausted": 1}


def test_dropped_once_the_switch_stays_off_for_k_steps():
    q = PlanQueue(QueueConfig(recover_steps=2))
    q.load([L] * 8)
    # on, off, on (streak resets), off, off -> dropped at the second consecutive off step
    got = [q.next_action(obs(), on) for on in (True, False, True, False, False)]
    assert got == [L, L, L, L, None]
    assert len(q) == 0 and q.drops == {"recovered": 1}


def test_unsafe_forward_drops_the_plan_but_turns_still_run():
    q = PlanQueue(QueueConfig(recover_steps=None, unsafe_clearance=0.5))
    q.load([L, F, F])
    assert q.next_action(obs(ahead_m=0.3), True) == L  # turning is safe
    assert q.next_action(obs(ahead_m=0.3), True) is None  # FORWARD into 0.3 m of free space
    assert q.drops == {"unsafe": 1}
    q.load([F])
    assert q.next_action(obs(ahead_m=0.6), True) == F


def test_stop_away_from_the_goal_becomes_pause_and_the_plan_goes_on():
    q = PlanQueue(QueueConfig(recover_steps=None))
    q.load([S, F])
    assert q.next_action(obs(goal_m=3.0), True) == P
    assert q.next_action(obs(goal_m=3.0), True) == F
    assert q.stops_replaced == 1


def test_stop_near_the_goal_is_kept():
    q = PlanQueue()
    q.load([S] * 8)
    assert q.next_action(obs(goal_m=0.1), True) == S


def test_load_replaces_and_clear_forgets_plan_and_counters():
    q = PlanQueue(QueueConfig(recover_steps=None))
    q.load([L, L])
    q.load([R])
    assert list(q.actions) == [R]
    assert q.next_action(obs(), True) == R and q.drops == {"exhausted": 1}
    q.load([L])
    q.clear()
    assert q.next_action(obs(), True) is None and not q.drops


def test_forward_clearance_reads_the_central_columns():
    d = obs(ahead_m=2.0)["depth"]
    d[:, 0] = 0.01  # an obstacle at the image edge is outside the swept band
    assert forward_clearance(d, 10.0) == pytest.approx(2.0)


def test_bad_queue_settings():
    with pytest.raises(HumaError):
        QueueConfig(recover_steps=0)
    with pytest.raises(HumaError):
        QueueConfig(unsafe_clearance=-1)
    with pytest.raises(HumaError, match="max_turns_in_place"):
        QueueConfig(max_turns_in_place=0)


def test_a_plan_that_would_spin_past_a_full_circle_is_dropped():
    q = PlanQueue(QueueConfig(recover_steps=None, max_turns_in_place=4))
    for a in (R, R, F, R, R, R):  # a forward step resets the count of turns in place
        q.executed(a)
    q.load([R, R, F])
    assert q.next_action(obs(), True) == R
    q.executed(R)  # the fourth turn in a row
    assert q.next_action(obs(), True) is None and q.spun and q.drops == {"spinning": 1}
    q.clear()
    assert q.turns_in_place == 0 and not q.spun


def test_the_hybrid_hands_a_spinning_plan_back_to_rl_for_n_steps():
    from huma.hybrid.controller import HumaConfig, HumaPolicy
    from huma.reasoning.plan import format_plan, parse_plan
    from huma.reasoning.reasoner import Reasoner, ReasonerResult

    class Spinner(Reasoner):
        name = "spinner"

        def reason(self, obs, info=None):
            text = format_plan([R] * 8)
            return ReasonerResult(parse_plan(text, 8), text, 0.0, 0, 0, None, self.name)

    class Forward:
        def reset(self, env_info):
            pass

        def act(self, obs, info):
            return F

    near = {**obs(), "closest_human": np.array([0.4], np.float32)}
    p = HumaPolicy(Forward(), Spinner(), HumaConfig(queue=QueueConfig(recover_steps=None, max_turns_in_place=10)))
    p.reset({})
    got = [p.act(near, {}) for _ in range(20)]
    # dropped at the 11th turn: RL drives that step and the n = 8 cooldown steps after it
    assert got[:10] == [R] * 10 and got[10:19] == [F] * 9
    assert got[19] == R and p.queue.drops["spinning"] == 1  # then the reasoner is asked again
