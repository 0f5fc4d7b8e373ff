"""The hybrid in async timing on the node over real DDS (loopback): a request in flight never stops the commands."""

import json
import random
import threading
import time

import numpy as np
import pytest

pytest.importorskip("cyclonedds")

from huma.actions import Action  # noqa: E402
from huma.hybrid.controller import HumaPolicy  # noqa: E402
from huma.hybrid.settings import HumaConfig  # noqa: E402
from huma.hybrid.thinking import ThinkingConfig  # noqa: E402
from huma.hybrid.timing import LatencyModel, TimingMode  # noqa: E402
from huma.policies.goal_seeker import GoalSeekerPolicy  # noqa: E402
from huma.reasoning.plan import Plan, PlanStatus  # noqa: E402
from huma.reasoning.reasoner import Reasoner, ReasonerConfig, ReasonerResult  # noqa: E402
from huma.ros import compose  # noqa: E402
from huma.ros.dds import DdsBus, DdsSettings  # noqa: E402
from huma.ros.msgs import Image, Odometry, PoseArray, PoseStamped, String, Twist  # noqa: E402
from huma.ros.node import NavigationNode, NodeRunner  # noqa: E402
from huma.ros.settings import NodeConfig  # noqa: E402


class SlowReasoner(Reasoner):
    """A reasoner that thinks until released (at most 10 s), then answers LEFT LEFT."""

    name = "slow"

    def __init__(self, release: threading.Event):
        super().__init__(ReasonerConfig(n_actions=2))
        self.release, self.started = release, threading.Event()

    def reason(self, obs, info=None):
        self.started.set()
        self.release.wait(10.0)
        actions = (Action.LEFT, Action.LEFT)
        return ReasonerResult(plan=Plan(actions, PlanStatus.COMPLETE, "", 2), raw_text="", latency_s=0.0,
                              prompt_tokens=0, completion_tokens=0, explanation=None, backend=self.name)


def test_the_node_keeps_driving_while_the_reasoner_thinks():
    release = threading.Event()
    reasoner = SlowReasoner(release)
    config = HumaConfig(timing=TimingMode.ASYNC, latency=LatencyModel(fixed_s=0.0),
                        thinking=ThinkingConfig(expiry_s=30.0))
    settings = DdsSettings(domain_id=random.randint(100, 230))
    topics = NodeConfig().topics
    runner = NodeRunner(NavigationNode(HumaPolicy(GoalSeekerPolicy(), reasoner, config, threaded=True)),
                        DdsBus(settings))
    bus = DdsBus(settings)
    commands, statuses = [], []
    bus.subscribe(topics.cmd_vel, Twist, lambda m: commands.append((time.monotonic(), m.linear.x)))
    bus.subscribe(topics.status, String, lambda m: statuses.append((time.monotonic(), json.loads(m.data))))
    writers = {name: bus.publisher(getattr(topics, name), kind) for name, kind in
               (("depth", Image), ("odom", Odometry), ("goal", PoseStamped), ("humans", PoseArray))}
    stop = threading.Event()
    thread = threading.Thread(target=runner.run, args=(stop,), daemon=True)
    thread.start()
    try:
        x, goal_sent, deadline = 0.0, False, time.monotonic() + 8.0
        while time.monotonic() < deadline and not enough(commands, statuses):
            t = time.time_ns()
            writers["odom"].write(compose.odometry(x, 0.0, 0.0, t))
            writers["humans"].write(compose.pose_array(np.array([[x - 0.8, 0.0]]), t))  # a person close behind
            if not goal_sent:
                writers["goal"].write(compose.pose_stamped(20.0, 0.0, t))
                goal_sent = True
            writers["depth"].write(compose.depth_image(np.full((128, 128), 5.0), t))
            time.sleep(0.1)
            x += 0.02
        assert reasoner.started.is_set(), "the hybrid never asked the reasoner"
        assert enough(commands, statuses) and not release.is_set()  # driving on while the answer is still out
        thinking = [s for _, s in list(statuses) if s.get("thinking")]
        assert thinking[-1]["request_age_s"] > thinking[0]["request_age_s"] >= 0
    finally:
        release.set()
        stop.set()
        thread.join(timeout=3.0)
        bus.close()


def enough(commands, statuses) -> bool:
    """Two status messages that say thinking, and five forward commands sent after the first."""
    thinking = [when for when, s in list(statuses) if s.get("thinking")]
    return len(thinking) >= 2 and sum(1 for when, v in list(commands) if when > thinking[0] and v > 0) >= 5
