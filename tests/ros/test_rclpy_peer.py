"""Optional interop check against a real ROS 2 stack: rclpy on rmw_fastrtps_cpp, loopback only.

Skipped unless ``HUMA_RCLPY_PYTHON`` names a Python that imports rclpy, e.g. an isolated venv with
``pip install "ros-jazzy-rclpy[fastrtps]" ros-jazzy-geometry-msgs ros-jazzy-sensor-msgs
ros-jazzy-std-msgs ros-jazzy-nav-msgs`` (never huma's own environment: those wheels install a
``.pth`` that re-executes every Python process; docs/ros.md). The rclpy robot
publishes depth, odometry, people (base frame), a goal and a latched map; huma's node, started as
``python -m huma.cli ros run --use-map``, must drive it and be seen as a ROS 2 ``Twist`` publisher.
"""

import json
import os
import random
import signal
import subprocess
import sys
from pathlib import Path

import pytest

RCLPY_PYTHON = os.environ.get("HUMA_RCLPY_PYTHON")
pytestmark = pytest.mark.skipif(not RCLPY_PYTHON, reason="set HUMA_RCLPY_PYTHON to a Python with rclpy (Jazzy)")

HERE = Path(__file__).resolve().parent
SRC = str(HERE.parents[1] / "src")

FASTDDS_LOOPBACK = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_lo</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="lo_only" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>udp_lo</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <metatrafficUnicastLocatorList><locator><udpv4><address>127.0.0.1</address></udpv4></locator></metatrafficUnicastLocatorList>
        <initialPeersList><locator><udpv4><address>127.0.0.1</address></udpv4></locator></initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""

ROBOT = """'''A real rclpy (Jazzy, rmw_fastrtps_cpp) robot: publishes depth/odom/humans/goal/map, listens to /cmd_vel and /huma/status.'''
import json, sys, time
import numpy as np
import rclpy
from rclpy.qos import qos_profile_sensor_data, QoSProfile, DurabilityPolicy, ReliabilityPolicy
from sensor_msgs.msg import Image
from nav_msgs.msg import Odometry, OccupancyGrid
from geometry_msgs.msg import PoseStamped, PoseArray, Pose, Twist
from std_msgs.msg import String

rclpy.init()
node = rclpy.create_node("fake_robot")
pub_depth = node.create_publisher(Image, "/camera/depth/image_raw", qos_profile_sensor_data)
pub_odom = node.create_publisher(Odometry, "/odom", qos_profile_sensor_data)
pub_humans = node.create_publisher(PoseArray, "/humans", qos_profile_sensor_data)
pub_goal = node.create_publisher(PoseStamped, "/goal_pose", 10)
pub_map = node.create_publisher(OccupancyGrid, "/map", QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE))
cmds, statuses = [], []
node.create_subscription(Twist, "/cmd_vel", lambda m: cmds.append((m.linear.x, m.angular.z)), 10)
node.create_subscription(String, "/huma/status", lambda m: statuses.append(json.loads(m.data)), 10)

grid = OccupancyGrid()
grid.header.frame_id = "odom"
grid.info.resolution = 0.05
grid.info.width, grid.info.height = 60, 40
grid.info.origin.position.x, grid.info.origin.position.y = -1.0, -1.0
cells = np.zeros((40, 60), np.int8); cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
grid.data = cells.ravel().tolist()
pub_map.publish(grid)

def spin(seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)

spin(2.0)  # discovery
goal_sent = False
t_end = time.monotonic() + 4.0
k = 0
while time.monotonic() < t_end:
    now = node.get_clock().now().to_msg()
    if not goal_sent and k == 5:
        g = PoseStamped(); g.header.stamp = now; g.header.frame_id = "odom"; g.pose.position.x = 1.5; g.pose.position.y = 0.5
        pub_goal.publish(g); goal_sent = True
    o = Odometry(); o.header.stamp = now; o.header.frame_id = "odom"; o.child_frame_id = "base_link"; o.pose.pose.orientation.w = 1.0
    pub_odom.publish(o)
    h = PoseArray(); h.header.stamp = now; h.header.frame_id = "base_link"
    p = Pose(); p.position.x = 2.0; p.orientation.w = 1.0; h.poses.append(p)
    pub_humans.publish(h)
    d = np.full((48, 64), 3.0, np.float32)
    im = Image(); im.header.stamp = now; im.header.frame_id = "camera_depth_optical_frame"; im.height, im.width = 48, 64
    im.encoding = "32FC1"; im.step = 64 * 4; im.data = d.tobytes()
    pub_depth.publish(im)
    k += 1
    spin(0.1)
spin(0.5)
moving = [c for c in cmds if c != (0.0, 0.0)]
print(json.dumps({"cmds": len(cmds), "moving": len(moving), "first_moving": moving[:1], "statuses": len(statuses),
                  "last_status": statuses[-1] if statuses else None,
                  "cmd_vel_publishers": [(i.node_name, str(i.topic_type), str(i.qos_profile.reliability)) for i in node.get_publishers_info_by_topic("/cmd_vel")]}))
node.destroy_node(); rclpy.shutdown()
"""


def test_rclpy_robot_is_driven_by_the_huma_node(tmp_path):
    domain = str(random.randint(100, 230))
    profile = tmp_path / "fastdds_loopback.xml"
    profile.write_text(FASTDDS_LOOPBACK)
    node = subprocess.Popen([sys.executable, "-m", "huma.cli", "ros", "run", "--policy", "test_ros_cli:Forward", "--use-map"],
                            env=dict(os.environ, PYTHONPATH=os.pathsep.join([SRC, str(HERE)]), ROS_DOMAIN_ID=domain),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        robot = subprocess.run([RCLPY_PYTHON, "-c", ROBOT], capture_output=True, text=True, timeout=60,
                               env=dict(os.environ, ROS_DOMAIN_ID=domain, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile),
                                        RMW_IMPLEMENTATION="rmw_fastrtps_cpp"))
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(timeout=10)
    assert robot.returncode == 0, robot.stderr[-2000:]
    report = json.loads(robot.stdout.strip().splitlines()[-1])
    assert report["moving"] > 5 and report["first_moving"] == [[1.0, 0.0]]
    assert report["last_status"]["goal"] == [1.5, 0.5] and report["last_status"]["decisions"] > 2
    assert report["cmd_vel_publishers"] == [["_CREATED_BY_BARE_DDS_APP_", "geometry_msgs/msg/Twist", "1"]]
