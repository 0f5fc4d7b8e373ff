"""What the sockets of ``huma ros run`` with the default DDS configuration are bound to (read from /proc)."""

import os
import random
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("cyclonedds")

from huma.ros.dds import DdsSettings, cyclonedds_config  # noqa: E402
from tests.proc_sockets import is_loopback, sockets  # noqa: E402

HERE = Path(__file__).resolve().parent
SRC = str(HERE.parents[1] / "src")


@pytest.fixture(scope="module")
def node():
    """(domain, sockets) of a running ``huma ros run`` node (the policy of ``test_ros_cli``)."""
    domain = random.randint(100, 230)
    proc = subprocess.Popen(
        [sys.executable, "-m", "huma.cli", "ros", "run", "--policy", "test_ros_cli:Forward", "--domain-id",
         str(domain), "--no-humans"], env=dict(os.environ, PYTHONPATH=os.pathsep.join([SRC, str(HERE)])),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with selectors.DefaultSelector() as selector:  # the banner comes once its DDS participant exists
            selector.register(proc.stdout, selectors.EVENT_READ)
            assert selector.select(timeout=60), "no banner from huma ros run"
        assert proc.stdout.readline().startswith("huma ros run:"), proc.stderr.read()
        time.sleep(0.5)
        found = sockets(proc.pid)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return domain, found


def test_the_default_configuration_asks_for_packet_info():
    # without IP_PKTINFO, Cyclone would accept discovery from any interface; with true it fails at startup
    assert "<ExtendedPacketInfo>true</ExtendedPacketInfo>" in cyclonedds_config(DdsSettings())


def test_the_node_sends_from_loopback_only_and_uses_no_multicast(node):
    domain, found = node
    bound = [s for s in found if not s.address.is_unspecified]
    assert bound and all(is_loopback(s.address) for s in bound)  # the socket it sends from: 127.0.0.1
    # Cyclone's fixed exception (docs/guarantees.md): its unicast discovery and data receive sockets,
    # on 0.0.0.0 at 7400 + 250 d + 10 + 2 i and the next port; multicast would be at 7400 + 250 d and + 1
    wildcard = sorted(s.port for s in found if s.address.is_unspecified)
    base = 7400 + 250 * domain
    assert all(s.protocol == "udp" for s in found if s.address.is_unspecified)
    assert len(wildcard) == 2 and wildcard[1] == wildcard[0] + 1
    assert (wildcard[0] - base - 10) % 2 == 0 and 0 <= (wildcard[0] - base - 10) // 2 <= 20
    assert not {base, base + 1} & {s.port for s in found}


@pytest.mark.xfail(strict=True, reason="Cyclone DDS 11.0.1 binds its unicast receive sockets to INADDR_ANY "
                                       "whatever the configuration; see docs/guarantees.md")
def test_every_socket_of_the_node_is_bound_to_loopback(node):
    _, found = node
    assert all(is_loopback(s.address) for s in found)
