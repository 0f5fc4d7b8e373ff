"""DDS transport with ROS 2 conventions: domain from ``ROS_DOMAIN_ID``, ROS QoS, loopback by default.

ROS 2 conventions (docs/ros.md, "Topics, types and QoS" and "Network hygiene"):
- QoS as rclcpp uses it. Commands and status are RELIABLE, VOLATILE, KEEP_LAST(10); sensors
  are read BEST_EFFORT, KEEP_LAST(5), because a reliable reader does not match the best-effort
  writer of most camera drivers.
- A participant with Cyclone's default configuration multicasts discovery on an external
  interface. huma's default is the shipped ``loopback.xml`` (``lo``, unicast peer 127.0.0.1).
  A real interface is opt-in (``DdsSettings.interface``).

``DdsBus`` is the small publish/subscribe surface the node, the simulated robot and the tests
use. Subscriber callbacks run on a DDS receive thread, which must not write (Cyclone warns of
deadlocks): callers hand samples to their own thread (see ``huma.ros.node``).
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass, field
from importlib import resources
from typing import Any, Callable, Optional

from huma.errors import HumaError

INSTALL_HINT = ("huma.ros needs the Cyclone DDS Python binding: pip install 'huma[ros]' "
                "(or: pip install cyclonedds rosbags mcap)")


class RosDependencyMissing(HumaError, ImportError):
    """An ``[ros]`` extra is not installed; the message says what to install (one line in the CLI)."""


def require_cyclonedds() -> None:
    """Fail with an install hint, not a bare ImportError, when cyclonedds is missing."""
    try:
        import cyclonedds  # noqa: F401
    except ImportError:
        raise RosDependencyMissing(INSTALL_HINT) from None


require_cyclonedds()

from cyclonedds.core import Listener, Qos, Policy  # noqa: E402
from cyclonedds.domain import Domain, DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

RELIABLE_QOS = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
                   Policy.History.KeepLast(10))
"""rclcpp's default profile (``rmw_qos_profile_default``)."""

SENSOR_QOS = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(5))
"""``qos_profile_sensor_data``."""

MAP_QOS = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.TransientLocal,
              Policy.History.KeepLast(1))
"""map_server's latched map: a late subscriber still gets the last one."""

QOS_PROFILES = {"reliable": RELIABLE_QOS, "sensor": SENSOR_QOS}


def ros_topic_to_dds(topic: str) -> str:
    """ROS 2 topic ``/ns/cmd_vel`` → DDS topic ``rt/ns/cmd_vel`` (design article 140)."""
    name = topic.strip()
    if not name or name == "/" or " " in name:
        raise ValueError(f"ROS topic name {topic!r}: expected a name like /cmd_vel")
    return "rt/" + name.lstrip("/")


def domain_id_from_env(environ: Optional[dict] = None) -> int:
    """``ROS_DOMAIN_ID`` (0 when unset), validated to ROS 2's range 0-232."""
    raw = (os.environ if environ is None else environ).get("ROS_DOMAIN_ID", "").strip()
    if not raw:
        return 0
    if not raw.isdigit() or not 0 <= int(raw) <= 232:
        raise ValueError(f"ROS_DOMAIN_ID={raw!r}: expected an integer from 0 to 232")
    return int(raw)


@dataclass(frozen=True)
class DdsSettings:
    """Where the participant talks."""

    domain_id: Optional[int] = None
    """DDS domain; None reads ``ROS_DOMAIN_ID`` (default 0)."""
    interface: str = "lo"
    """Network interface. ``lo`` (default) uses the shipped loopback-only file. Any other name
    (e.g. ``eth0``) is the opt-in to a real network, with multicast discovery unless ``peers``."""
    peers: tuple[str, ...] = ()
    """Unicast discovery peers (addresses) on a real interface; disables multicast."""

    def resolved_domain_id(self) -> int:
        return domain_id_from_env() if self.domain_id is None else self.domain_id


def loopback_config() -> str:
    """The shipped loopback-only Cyclone DDS configuration (XML text)."""
    return resources.files("huma.ros").joinpath("loopback.xml").read_text()


def cyclonedds_config(settings: DdsSettings) -> str:
    """Cyclone DDS XML for ``settings``: the loopback file, or an explicit real interface."""
    if settings.interface == "lo":
        if settings.peers:
            raise ValueError("DdsSettings.peers: only meaningful with a real interface (interface != 'lo')")
        return loopback_config()
    if not settings.interface.replace("-", "").replace(".", "").replace("_", "").isalnum():
        raise ValueError(f"DdsSettings.interface={settings.interface!r}: expected an interface name like eth0")
    discovery = ""
    multicast = ""
    if settings.peers:
        multicast = "<AllowMulticast>false</AllowMulticast>"
        peers = "".join(f'<Peer address="{p}"/>' for p in settings.peers)
        discovery = f"<Discovery><ParticipantIndex>auto</ParticipantIndex><Peers>{peers}</Peers></Discovery>"
    return ('<CycloneDDS xmlns="https://cdds.io/config"><Domain Id="any"><General><Interfaces>'
            f'<NetworkInterface name="{settings.interface}"/></Interfaces>{multicast}</General>'
            f'{discovery}</Domain></CycloneDDS>')


_domains: dict[int, tuple[str, Domain]] = {}
_domains_lock = threading.Lock()


def _open_domain(domain_id: int, config: str) -> Domain:
    """One configured ``Domain`` per id and process (Cyclone keeps the first configuration)."""
    with _domains_lock:
        if domain_id in _domains:
            known_config, domain = _domains[domain_id]
            if known_config != config:
                raise ValueError(f"DDS domain {domain_id} is already open in this process with another "
                                 "configuration; use one DdsSettings per domain")
            return domain
        domain = Domain(domain_id, config)
        _domains[domain_id] = (config, domain)
        return domain


@dataclass
class DdsBus:
    """One DDS participant with ROS 2 naming: ``publisher("/cmd_vel", Twist)``, ``subscribe(...)``."""

    settings: DdsSettings = field(default_factory=DdsSettings)

    def __post_init__(self) -> None:
        domain_id = self.settings.resolved_domain_id()
        self._domain = _open_domain(domain_id, cyclonedds_config(self.settings))
        self.participant = DomainParticipant(domain_id)
        self._topics: dict[str, Topic] = {}
        self._entities: list[Any] = []

    def _topic(self, ros_topic: str, msg_type: type) -> Topic:
        name = ros_topic_to_dds(ros_topic)
        topic = self._topics.get(name)
        if topic is None:
            topic = Topic(self.participant, name, msg_type)
            self._topics[name] = topic
        elif topic.data_type is not msg_type:
            raise ValueError(f"topic {ros_topic}: already used with {topic.data_type.__name__}, "
                             f"not {msg_type.__name__}")
        return topic

    def publisher(self, ros_topic: str, msg_type: type, qos: Qos = RELIABLE_QOS) -> DataWriter:
        """A writer on ``rt/<topic>``; ``.write(msg)`` sends one message."""
        writer = DataWriter(self.participant, self._topic(ros_topic, msg_type), qos=qos)
        self._entities.append(writer)
        return writer

    def subscribe(self, ros_topic: str, msg_type: type, callback: Callable[[Any], None],
                  qos: Qos = RELIABLE_QOS, on_error: Optional[Callable[[str], None]] = None) -> DataReader:
        """Call ``callback(msg)`` (on a DDS thread) for every message; undecodable data goes to ``on_error``."""

        def on_data_available(reader: DataReader) -> None:
            try:
                samples = reader.take(N=64)
            except Exception as error:  # a malformed payload must not kill the receive thread
                if on_error is not None:
                    on_error(f"{ros_topic}: undecodable {msg_type.__name__} message ({error})")
                return
            for sample in samples:
                if isinstance(sample, msg_type):
                    callback(sample)

        reader = DataReader(self.participant, self._topic(ros_topic, msg_type), qos=qos,
                            listener=Listener(on_data_available=on_data_available))
        self._entities.append(reader)
        return reader

    def matched(self, endpoint: Any) -> int:
        """How many remote endpoints a reader or writer is matched with (discovery done)."""
        if isinstance(endpoint, DataWriter):
            return len(endpoint.get_matched_subscriptions())
        return len(endpoint.get_matched_publications())

    def close(self) -> None:
        """Delete this bus's DDS entities now, readers' listeners first.

        Left to the garbage collector, a reader is deleted at some arbitrary later moment, possibly
        while Cyclone's receive thread is inside its Python listener, which can crash the process.
        """
        for entity in self._entities:
            if isinstance(entity, DataReader):
                entity.set_listener(None)
        for entity in [*reversed(self._entities), *self._topics.values(), self.participant]:
            if entity is not None:
                entity.__del__()  # idempotent: the later garbage collection then does nothing
        self._entities.clear()
        self._topics.clear()
        self.participant = None
