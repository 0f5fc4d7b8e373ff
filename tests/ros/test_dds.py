"""Real DDS on loopback: two processes, the node's command stream and watchdog, configuration."""

import json
import os
import random
import subprocess
import sys
import textwrap
from pathlib import Path
import threading
import time

import numpy as np
import pytest

pytest.importorskip("cyclonedds")

from huma.actions import Action  # noqa: E402
from huma.ros import compose  # noqa: E402
from huma.ros.dds import INSTALL_HINT, SENSOR_QOS, DdsBus, DdsSettings, cyclonedds_config, domain_id_from_env  # noqa: E402
from huma.ros.msgs import Image, Odometry, PoseArray, PoseStamped, String, Twist  # noqa: E402
from tests.conftest import ForwardPolicy  # noqa: E402
from huma.ros.node import NavigationNode, NodeRunner  # noqa: E402
from huma.ros.settings import NodeConfig  # noqa: E402
from huma.ros.twist import ActionMap  # noqa: E402

SRC = str(Path(__file__).resolve().parents[2] / "src")


def free_domain() -> int:
    return random.randint(100, 230)


def wait_for(predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


PUBLISHER = textwrap.dedent("""
    import sys, time
    import numpy as np
    from huma.ros import compose
    from huma.ros.dds import DdsBus, DdsSettings, SENSOR_QOS
    from huma.ros.msgs import Image, Twist, Vector3
    bus = DdsBus(DdsSettings(domain_id=int(sys.argv[1])))
    cmd = bus.publisher("/cmd_vel", Twist)
    depth = bus.publisher("/camera/depth/image_raw", Image, SENSOR_QOS)
    deadline = time.monotonic() + 5.0
    while (bus.matched(cmd) == 0 or bus.matched(depth) == 0) and time.monotonic() < deadline:
        time.sleep(0.01)
    for i in range(20):
        cmd.write(Twist(linear=Vector3(x=0.25), angular=Vector3(z=float(i))))
        depth.write(compose.depth_image(np.full((48, 64), 1.0 + i, np.float32), i * 10**8))
        time.sleep(0.02)
    time.sleep(0.3)
""")


def test_two_processes_exchange_twist_and_depth_on_loopback():
    domain = free_domain()
    bus = DdsBus(DdsSettings(domain_id=domain))
    twists, images = [], []
    bus.subscribe("/cmd_vel", Twist, twists.append)
    bus.subscribe("/camera/depth/image_raw", Image, images.append, SENSOR_QOS)
    env = dict(os.environ, PYTHONPATH=SRC)
    proc = subprocess.run([sys.executable, "-c", PUBLISHER, str(domain)], env=env, timeout=30,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert wait_for(lambda: len(twists) >= 20, 2.0), len(twists)
    assert [t.angular.z for t in twists[:20]] == [float(i) for i in range(20)]
    assert len(images) >= 15  # best effort may drop a few
    last = images[-1]
    assert last.data.view("<f4").reshape(48, 64)[0, 0] == pytest.approx(1.0 + last.header.stamp.to_ns() / 1e8)


def publish_inputs(robot: DdsBus, until: float, period_s: float = 0.05) -> None:
    odom = robot.publisher("/odom", Odometry, SENSOR_QOS)
    humans = robot.publisher("/humans", PoseArray, SENSOR_QOS)
    goal = robot.publisher("/goal_pose", PoseStamped)
    depth = robot.publisher("/camera/depth/image_raw", Image, SENSOR_QOS)
    wait_for(lambda: robot.matched(depth) and robot.matched(goal), 3.0)
    goal.write(compose.pose_stamped(5.0, 0.0, time.time_ns()))
    while time.monotonic() < until:
        t = time.time_ns()
        odom.write(compose.odometry(0.0, 0.0, 0.0, t))
        humans.write(compose.pose_array(np.array([[3.0, 0.0]]), t))
        depth.write(compose.depth_image(np.full((32, 32), 3.0, np.float32), t))
        time.sleep(period_s)


def test_node_over_dds_drives_then_watchdog_stops_within_the_timeout():
    domain = free_domain()
    settings = DdsSettings(domain_id=domain)
    config = NodeConfig(actions=ActionMap(forward_mps=0.2, forward_m=1.0), stale_timeout_s=0.3)  # 5 s holds
    node = NavigationNode(ForwardPolicy(), config)
    runner = NodeRunner(node, DdsBus(settings))
    robot = DdsBus(settings)
    received: list[tuple[float, Twist]] = []
    statuses: list[dict] = []
    robot.subscribe("/cmd_vel", Twist, lambda m: received.append((time.monotonic(), m)))
    robot.subscribe("/huma/status", String, lambda m: statuses.append(json.loads(m.data)))
    stop = threading.Event()
    thread = threading.Thread(target=runner.run, args=(stop,), daemon=True)
    thread.start()
    try:
        publish_inputs(robot, until=time.monotonic() + 1.0)
        last_input = time.monotonic()
        time.sleep(0.6)
    finally:
        stop.set()
        thread.join(timeout=3.0)
    moving = [t for t, m in received if m.linear.x > 0]
    assert moving, "the node never drove forward"
    assert all(m.linear.x == pytest.approx(0.2) and m.angular.z == 0.0 for t, m in received if m.linear.x > 0)
    # inputs stopped at last_input; zero must follow within the timeout plus one command period
    assert max(moving) < last_input + 0.3 + 0.05 + 0.02
    after = [m for t, m in received if t > last_input + 0.4]
    assert after and all(m.linear.x == 0.0 for m in after)
    # commands kept flowing at >= 10 Hz while driving
    gaps = np.diff([t for t, _ in received if t < last_input])
    assert gaps.size > 5 and np.percentile(gaps, 90) < 0.1
    assert any(s["state"].startswith("stale") for s in statuses)
    assert received[-1][1].linear.x == 0.0  # shutdown sends zero


def test_slow_policy_never_blocks_the_command_stream():
    class Slow(ForwardPolicy):
        def act(self, obs, info):
            time.sleep(0.8)
            return Action.FORWARD

    settings = DdsSettings(domain_id=free_domain())
    runner = NodeRunner(NavigationNode(Slow(), NodeConfig(stale_timeout_s=2.0)), DdsBus(settings))
    robot = DdsBus(settings)
    received = []
    robot.subscribe("/cmd_vel", Twist, lambda m: received.append(time.monotonic()))
    stop = threading.Event()
    thread = threading.Thread(target=runner.run, args=(stop,), daemon=True)
    thread.start()
    try:
        publish_inputs(robot, until=time.monotonic() + 1.2)
    finally:
        stop.set()
        stopped_at = time.monotonic()
        thread.join(timeout=3.0)
    gaps = np.diff([t for t in received if t < stopped_at])
    assert len(gaps) > 15 and gaps.max() < 0.15, gaps.max()
    time.sleep(0.1)
    assert max(received) < stopped_at + 0.2  # nothing after the shutdown zeros, not even the late decision


def test_missing_cyclonedds_gives_the_install_hint():
    code = textwrap.dedent("""
        import sys
        sys.modules["cyclonedds"] = None  # as if it were not installed
        try:
            import huma.ros.node
        except ImportError as error:
            print(error)
        from huma.cli.main import main
        sys.exit(main(["ros", "run", "--policy", "rl"]))
    """)
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=SRC), timeout=60,
                         capture_output=True, text=True)
    assert INSTALL_HINT in out.stdout, out.stderr
    assert out.returncode == 2 and out.stderr.strip() == f"huma: error: {INSTALL_HINT}"  # one line, no traceback


def test_loopback_is_the_default_and_a_real_interface_is_opt_in():
    xml = cyclonedds_config(DdsSettings())
    assert '<NetworkInterface name="lo"/>' in xml and "<AllowMulticast>false</AllowMulticast>" in xml
    assert '<Peer address="127.0.0.1"/>' in xml
    eth = cyclonedds_config(DdsSettings(interface="eth0"))
    assert '<NetworkInterface name="eth0"/>' in eth and "AllowMulticast" not in eth
    peers = cyclonedds_config(DdsSettings(interface="eth0", peers=("10.0.0.2",)))
    assert '<Peer address="10.0.0.2"/>' in peers and "<AllowMulticast>false" in peers
    with pytest.raises(ValueError, match="interface"):
        cyclonedds_config(DdsSettings(interface="eth0/><x"))


def test_ros_domain_id_is_honoured():
    assert domain_id_from_env({}) == 0
    assert domain_id_from_env({"ROS_DOMAIN_ID": "42"}) == 42
    assert DdsSettings(domain_id=None).resolved_domain_id() == domain_id_from_env()
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID"):
        domain_id_from_env({"ROS_DOMAIN_ID": "abc"})
