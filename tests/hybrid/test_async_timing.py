"""``async`` timing: forecast trigger, anticipation, arrival checks, the guard, answers in flight, faults."""

import math
import threading
import time

import numpy as np
import pytest

from huma.actions import Action
from huma.errors import HumaError
from huma.hybrid.anticipate import anticipate
from huma.hybrid.controller import HumaPolicy
from huma.hybrid.forecast import OdometryMotion, closest_approach
from huma.hybrid.settings import HumaConfig
from huma.hybrid.switch import PscWindowSwitch
from huma.hybrid.thinking import ArrivalOutcome, AsyncThinking, ThinkingConfig, check_arrival, guarded_action
from huma.hybrid.timing import LatencyModel, TimingMode, fit_lognormal
from huma.policies import make_policy
from huma.reasoning.plan import Plan, PlanStatus
from huma.reasoning.reasoner import Reasoner, ReasonerConfig, ReasonerResult
from huma.sim.config import StepConfig
from huma.sim.env import SocialNavEnv, run_episode
from huma.sim.sets import load_episode_set
from tests.plan_server import serve_plans

STEP = StepConfig()
DT = STEP.dt


class ScriptedReasoner(Reasoner):
    """Answers a fixed plan; ``fail`` calls raise first; ``block`` waits on an event (a dead server)."""

    name = "scripted"

    def __init__(self, actions=(Action.LEFT,) * 4, fail: int = 0, block: threading.Event | None = None):
        super().__init__(ReasonerConfig(n_actions=len(actions)))
        self.actions, self.fail, self.block, self.calls = tuple(actions), fail, block, 0

    def reason(self, obs, info=None):
        self.calls += 1
        if self.block is not None:
            self.block.wait(5.0)
        if self.fail:
            self.fail -= 1
            raise ConnectionError("server unreachable")
        n = len(self.actions)
        return ReasonerResult(plan=Plan(self.actions, PlanStatus.COMPLETE, "", n), raw_text="", latency_s=0.0,
                              prompt_tokens=0, completion_tokens=0, explanation=None, backend=self.name)


def scene_info(person_xy, person_v, robot_xy=(0.0, 0.0), yaw=0.0):
    return {"robot_position": np.array(robot_xy, float), "robot_yaw": yaw,
            "human_positions": np.array([person_xy], float), "human_velocities": np.array([person_v], float)}


def scene_obs(goal=(5.0, 0.0), closest=100.0):
    return {"pointgoal": np.array(goal, np.float32), "closest_human": np.array([closest], np.float32),
            "depth": np.ones((32, 32, 1), np.float32)}


def test_forecast_trigger_fires_before_the_psc_w_switch_on_a_scripted_approach():
    thinking = AsyncThinking(ScriptedReasoner(), ThinkingConfig(), LatencyModel(fixed_s=2.425), 1.0)
    switch = PscWindowSwitch()
    first_forecast = first_switch = None
    for k in range(40):  # a person walks head-on at 1 m/s from 8 m; the robot stands
        x = 8.0 - 1.0 * DT * k
        thinking.observe(scene_obs(closest=x), scene_info((x, 0.0), (-1.0, 0.0)), ())
        if first_forecast is None and thinking.forecast_fires:
            first_forecast = k
        if first_switch is None and switch.update(x):
            first_switch = k
    assert first_forecast is not None and first_switch is not None
    # asked when the person is about (2.425 s latency + 0.5 s lead) · 1 m/s + r away, ~12 steps earlier
    assert first_switch - first_forecast >= 10
    assert 8.0 - DT * first_forecast == pytest.approx(1.0 + 3.0, abs=0.3)


def test_odometry_motion_and_closest_approach():
    motion = OdometryMotion(DT)
    for k in range(5):
        motion.observe((0.25 * k, 0.0), 0.0)
    assert motion.speed == pytest.approx(1.0) and motion.turn_rate == pytest.approx(0.0)
    track = motion.track(4)
    assert track[-1, 0] == pytest.approx(1.0)
    people = np.array([[3.0, 0.0, -1.0, 0.0]])  # closing at 2 m/s: 1 m apart after 1 s = 4 steps
    approach = closest_approach(people, track, DT, 1.1)
    assert approach.intrusion_step == 4 and approach.distance == pytest.approx(1.0)
    assert closest_approach(np.zeros((0, 4)), track, DT, 1.0).intrusion_step is None


def test_anticipate_moves_the_goal_and_the_people_to_the_arrival_step():
    track = np.zeros((5, 3))
    track[:, 0] = np.linspace(0.0, 1.0, 5)  # four FORWARD steps
    obs, info = anticipate(scene_obs(goal=(3.0, 0.0)), scene_info((4.0, 1.0), (0.0, -1.0)), track, DT)
    assert obs["pointgoal"][0] == pytest.approx(2.0, abs=1e-5) and obs["pointgoal"][1] == pytest.approx(0.0, abs=1e-5)
    assert np.allclose(info["robot_position"], (1.0, 0.0))
    assert np.allclose(info["human_positions"], [[4.0, 0.0]])  # 1 s at 1 m/s
    assert obs["closest_human"][0] == pytest.approx(3.0, abs=1e-5)


def test_arrival_check_drops_an_unsafe_plan_and_keeps_a_safe_one():
    cfg = ThinkingConfig()
    head_on = np.array([[0.8, 0.0, -0.5, 0.0]])  # 0.8 m ahead, coming closer
    near = closest_approach(head_on, np.zeros((9, 3)), DT, 1.0)
    fwd = (Action.FORWARD,) * 4
    assert check_arrival(fwd, 0, head_on, near, True, cfg, STEP, DT)[:2] == (ArrivalOutcome.DROPPED, "unsafe")
    outcome, reason, kept = check_arrival((Action.FORWARD, Action.LEFT, Action.LEFT), 0, head_on, near, True, cfg,
                                          STEP, DT)
    assert (outcome, reason, kept) == (ArrivalOutcome.TRIMMED, "unsafe", (Action.LEFT, Action.LEFT))
    aside = np.array([[1.2, 1.2, 0.0, 0.0]])
    assert check_arrival(fwd, 0, aside, closest_approach(aside, np.zeros((9, 3)), DT, 1.0), True, cfg, STEP,
                         DT) == (ArrivalOutcome.EXECUTED, "", fwd)
    far = np.array([[6.0, 0.0, 0.0, 0.0]])
    gone = closest_approach(far, np.zeros((9, 3)), DT, 1.0)
    assert check_arrival(fwd, 0, far, gone, True, cfg, STEP, DT)[:2] == (ArrivalOutcome.DROPPED, "over")
    assert check_arrival(fwd, 0, far, gone, False, cfg, STEP, DT)[0] is ArrivalOutcome.EXECUTED  # stuck: no person
    late = check_arrival(fwd, 3, aside, closest_approach(aside, np.zeros((9, 3)), DT, 1.0), True, cfg, STEP, DT)
    assert late == (ArrivalOutcome.TRIMMED, "late", fwd[3:])
    assert check_arrival(fwd, 4, aside, gone, True, cfg, STEP, DT)[:2] == (ArrivalOutcome.DROPPED, "late")


def test_the_guard_steps_away_from_a_person_walking_into_the_robot():
    head_on = np.array([[0.9, 0.0, -1.0, 0.0]])
    assert guarded_action(Action.FORWARD, head_on, STEP, DT, 0.65, True) == Action.BACKWARD
    assert guarded_action(Action.FORWARD, np.zeros((0, 4)), STEP, DT, 0.65, True) == Action.FORWARD
    aside = np.array([[3.0, 2.0, 0.0, 0.0]])
    assert guarded_action(Action.FORWARD, aside, STEP, DT, 0.65, True) == Action.FORWARD


def test_a_running_plan_that_would_pause_into_an_approaching_walker_is_dropped():
    thinking = AsyncThinking(ScriptedReasoner(), ThinkingConfig(), LatencyModel(fixed_s=2.425), 1.0)
    walker = np.array([[1.35, 0.0, -0.5, 0.0]])  # robot-blind, 1.35 m ahead, coming at 0.5 m/s
    pauses = (Action.PAUSE,) * 7
    assert thinking.plan_runs_into(pauses, walker)  # within 0.65 m in under 2 s: stale advice
    assert not thinking.plan_runs_into(pauses[:2], walker)  # two pauses end 1.10 m apart
    assert not thinking.plan_runs_into(pauses, np.array([[1.35, 2.0, -0.5, 0.0]]))  # passes beside
    assert thinking.rollout_drops == 1
    off = AsyncThinking(ScriptedReasoner(), ThinkingConfig(rollout_check=False), LatencyModel(fixed_s=2.425), 1.0)
    assert not off.plan_runs_into(pauses, walker)


def test_answers_for_old_requests_duplicates_and_old_episodes_are_counted_and_ignored():
    thinking = AsyncThinking(ScriptedReasoner(), ThinkingConfig(), LatencyModel(fixed_s=0.5), 1.0)
    thinking.ask(scene_obs(), scene_info((3.0, 0.0), (0.0, 0.0)), 0, (), True, False, time.monotonic())
    request = thinking.in_flight
    thinking.calls.submit(request, scene_obs(), {})  # the same request answered twice
    assert thinking.collect(1) == []  # 0.5 s = 2 steps
    answers = thinking.collect(2)
    assert len(answers) == 1 and thinking.ignored == {"duplicate": 1}
    thinking.ask(scene_obs(), {}, 3, (), True, False, time.monotonic())
    stale = thinking.in_flight
    thinking.in_flight = None  # given up (e.g. expired)
    assert thinking.collect(10) == [] and thinking.ignored["old_request"] == 1
    thinking.calls._due.append((11, answers[0].__class__(stale, answers[0].result)))
    thinking.reset(None, 0)  # the episode ended; its answer lands in the next one
    thinking.calls._due.append((0, answers[0].__class__(stale, answers[0].result)))
    assert thinking.collect(0) == [] and thinking.ignored == {"old_episode": 1}


def test_threaded_calls_never_block_the_command_stream_and_expire():
    block = threading.Event()
    config = HumaConfig(timing=TimingMode.ASYNC, latency=LatencyModel(fixed_s=0.0),
                        thinking=ThinkingConfig(expiry_s=0.2))
    policy = HumaPolicy(make_policy("astar"), ScriptedReasoner(block=block), config, threaded=True)
    env = SocialNavEnv(load_episode_set("smoke", limit=1))
    obs, info = env.reset(options={"episode_index": 0})
    policy.reset({"episode": env.world.episode, "config": env.config})
    info = env.policy_info(info)
    obs = {**obs, "closest_human": np.array([0.5], np.float32)}  # the switch fires: a request goes out
    started = time.monotonic()
    for _ in range(3):
        policy.act(obs, info)
    assert time.monotonic() - started < 1.0  # the reasoner is blocked, the decisions are not
    assert policy.status()["thinking"]
    time.sleep(0.25)
    policy.act(obs, info)
    assert policy.thinking.expired == 1 and policy.fallbacks == 1
    block.set()


def test_an_unreachable_server_degrades_to_the_fast_policy_and_recovers():
    config = HumaConfig(timing=TimingMode.ASYNC, latency=LatencyModel(fixed_s=0.0), plan_length=2)
    policy = HumaPolicy(make_policy("astar"), ScriptedReasoner((Action.LEFT, Action.LEFT), fail=1), config)
    env = SocialNavEnv(load_episode_set("smoke", limit=1))
    obs, info = env.reset(options={"episode_index": 0})
    policy.reset({"episode": env.world.episode, "config": env.config})
    obs = {**obs, "closest_human": np.array([0.5], np.float32)}
    policy.act(obs, env.policy_info(info))
    assert policy.status()["degraded"] and policy.fallbacks == 1 and policy.control == "rl"
    for _ in range(config.plan_length + 1):  # the cooldown, then a call that succeeds
        policy.act(obs, env.policy_info(info))
    assert not policy.status()["degraded"] and policy.calls == 2 and sum(policy.thinking.arrivals.values()) == 1


def test_lognormal_latency_is_seeded_and_fits_measured_calls():
    model = LatencyModel.parse("lognormal:2.0:0.5", "teacher")
    draws = [model.seconds(0.0, np.random.default_rng(7)) for _ in range(2)]
    assert draws[0] == draws[1] and model.expected_s([]) == 2.0
    samples = np.random.default_rng(0).lognormal(math.log(1.5), 0.3, 4000)
    fitted = fit_lognormal(samples)
    assert fitted.median_s == pytest.approx(1.5, rel=0.03) and fitted.sigma == pytest.approx(0.3, rel=0.05)
    assert LatencyModel().expected_s([0.2, 0.4, 3.0]) == 0.4  # measured: the median of the calls so far
    for bad in ("lognormal:2", "lognormal:0:1", "lognormal:x:1", "lognormal:1:-1"):
        with pytest.raises(HumaError):
            LatencyModel.parse(bad, "teacher")
    with pytest.raises(HumaError):
        fit_lognormal([1.0])
    assert LatencyModel.parse("served", "openai") == LatencyModel()  # the real round trip
    with pytest.raises(HumaError, match="served"):
        LatencyModel.parse("served", "teacher")


def test_async_runs_whole_episodes_reproducibly_with_its_counters(room_set):
    rows = []
    for _ in range(2):
        env = SocialNavEnv(load_episode_set(str(room_set[1])))
        policy = make_policy("huma", reasoner="teacher", fast_policy="astar", trigger="distance", trigger_radius=3.0,
                             timing="async", latency="lognormal:1.0:0.5")
        rows.append(run_episode(env, policy, 0))
    assert rows[0]["steps"] == rows[1]["steps"] and rows[0]["plan_arrivals"] == rows[1]["plan_arrivals"]
    assert rows[0]["vlm_calls"] >= 1 and sum(rows[0]["plan_arrivals"].values()) >= 1
    for key in ("vlm_early_calls", "answers_ignored", "vlm_expired", "think_holds", "guard_overrides"):
        assert key in rows[0]


def test_the_wall_clock_is_a_setting_and_a_bad_clock_or_flag_is_one_line():
    policy = make_policy("huma", reasoner="teacher", fast_policy="astar", timing="async", clock="wall",
                         anticipate="false")
    assert policy.thinking.calls.__class__.__name__ == "ThreadedCalls" and not policy.thinking.config.anticipate
    with pytest.raises(HumaError, match="clock"):
        make_policy("huma", reasoner="teacher", fast_policy="astar", timing="async", clock="sundial")
    with pytest.raises(HumaError, match="anticipate"):
        make_policy("huma", reasoner="teacher", fast_policy="astar", timing="async", anticipate="maybe")


def test_a_served_model_that_goes_away_mid_episode_degrades_and_recovers():
    """A real OpenAI-compatible server on 127.0.0.1 is stopped and started again on the same port."""
    server = serve_plans("[LEFT] [LEFT]")
    port = server.server_address[1]
    policy = make_policy("huma", reasoner="openai", base_url=f"http://127.0.0.1:{port}/v1", model="fake",
                         fast_policy="astar", timing="async", latency="served", plan_length=2,
                         reasoner_deadline=0.3)
    env = SocialNavEnv(load_episode_set("smoke", limit=1))
    obs, info = env.reset(options={"episode_index": 0})
    policy.reset({"episode": env.world.episode, "config": env.config})
    near = {**obs, "closest_human": np.array([0.5], np.float32)}
    try:
        policy.act(near, env.policy_info(info))
        assert policy.calls == 1 and policy.fallbacks == 0 and not policy.status()["degraded"]
        server.shutdown()
        server.server_close()
        for _ in range(3):  # the answered plan's arrival, then a call to a closed port
            policy.act(near, env.policy_info(info))
        assert policy.status()["degraded"] and policy.fallbacks == 1 and policy.control == "rl"
        server = serve_plans("[LEFT] [LEFT]", port)
        for _ in range(policy.config.plan_length + 1):  # the rest after a fallback, then a call that succeeds
            policy.act(near, env.policy_info(info))
        assert not policy.status()["degraded"] and policy.fallbacks == 1 and policy.calls >= 3
    finally:
        server.shutdown()
        server.server_close()
