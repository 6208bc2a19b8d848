"""A ROS 2 node on Cyclone DDS: publishers and subscriptions with ROS 2 names and QoS.

ROS 2 is DDS with conventions, and a node that keeps them is a node to every
ROS tool (``ros2 topic``, RViz, Foxglove, rclpy, rclcpp):

- the topic ``/a/b`` is the DDS topic ``rt/a/b``; message types are named as
  in :mod:`pbd.ros2.msgs`;
- a node exists in the ROS graph when its participant publishes a
  ``rmw_dds_common/ParticipantEntitiesInfo`` on ``ros_discovery_info``
  naming the node and the GUIDs of its readers and writers (what rmw does);
- the domain is ``ROS_DOMAIN_ID``; ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
  keeps discovery on this machine (Cyclone on the loopback interface only).

A site's ``CYCLONEDDS_URI`` is honoured (:func:`cyclone_config_from`).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Mapping
from typing import Any, Generic, TypeVar

from cyclonedds.core import Listener, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from pbd.ros2 import loopback
from pbd.ros2 import qos as ros_qos
from pbd.ros2.msgs import Gid, NodeEntitiesInfo, ParticipantEntitiesInfo

M = TypeVar("M")

DISCOVERY_TOPIC = "ros_discovery_info"


class Ros2Error(RuntimeError):
    """A ROS 2 setting or name that cannot work (bad domain id, topic name, ...)."""


def dds_topic(name: str, namespace: str = "/") -> str:
    """The DDS topic of a ROS 2 topic name (``/joint_states`` -> ``rt/joint_states``)."""
    if not name or name.endswith("/") or "//" in name or " " in name:
        raise Ros2Error(f"invalid ROS 2 topic name {name!r}")
    if not name.startswith("/"):
        name = namespace.rstrip("/") + "/" + name
    return "rt" + name


def domain_id_from(env: Mapping[str, str]) -> int:
    raw = env.get("ROS_DOMAIN_ID", "0").strip() or "0"
    try:
        domain = int(raw)
    except ValueError:
        raise Ros2Error(f"ROS_DOMAIN_ID must be an integer 0-232, found {raw!r}") from None
    if not 0 <= domain <= 232:
        raise Ros2Error(f"ROS_DOMAIN_ID must be 0-232, found {domain}")
    return domain


def cyclone_config_from(env: Mapping[str, str]) -> str:
    """pbd's Cyclone settings for this environment.

    A site's ``CYCLONEDDS_URI`` is used as given (after the Fast DDS compatibility
    setting): it names the interfaces and peers. Without one,
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` puts Cyclone on the loopback only.
    """
    site = env.get("CYCLONEDDS_URI", "").strip()
    if site:
        return f"{loopback.cyclone_compatibility()},{site}"
    if env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").upper() == "LOCALHOST":
        return loopback.cyclone_config()
    return loopback.cyclone_compatibility()


class _Domains:
    """Cyclone has one domain per id in a process, configured by whoever makes it
    first; nodes of one process (a cell's and a run bridge's) share it, and the last
    to leave deletes it. This mirrors the library's process-wide state; it adds none."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._open: dict[int, tuple[Domain, int]] = {}

    def join(self, domain_id: int, config: str) -> None:
        with self._lock:
            domain, users = self._open.get(domain_id, (None, 0))
            if domain is None:
                domain = Domain(domain_id, config)
            self._open[domain_id] = (domain, users + 1)

    def leave(self, domain_id: int) -> None:
        with self._lock:
            domain, users = self._open.pop(domain_id)
            if users > 1:
                self._open[domain_id] = (domain, users - 1)
            else:
                _delete(domain)


_DOMAINS = _Domains()


def _delete(entity: Any) -> None:
    """Delete a DDS entity now (what the binding does when it is collected)."""
    ref = entity._ref
    if ref in entity._entities:
        del entity._entities[ref]
        entity._delete(ref)


def _gid(entity: Any) -> Gid:
    return Gid(entity.guid.bytes)


class Publisher(Generic[M]):
    """One ROS 2 publisher."""

    def __init__(self, writer: DataWriter, topic: str) -> None:
        self.writer = writer
        self.topic = topic

    def publish(self, message: M) -> None:
        self.writer.write(message)

    def subscribers(self) -> int:
        """How many subscriptions DDS has matched with this publisher so far (discovery
        takes a moment: what is published before a reader matches, it never sees)."""
        return self.writer.get_publication_matched_status().current_count


class Subscription(Generic[M]):
    """One ROS 2 subscription: ``callback(message)`` on DDS's receive thread."""

    def __init__(self, reader: DataReader, topic: str) -> None:
        self.reader = reader
        self.topic = topic


class Node:
    """A ROS 2 node named ``name`` in ``namespace``, on its own DDS participant."""

    def __init__(
        self,
        name: str,
        *,
        namespace: str = "/",
        domain_id: int | None = None,
        env: Mapping[str, str] | None = None,
    ) -> None:
        env = os.environ if env is None else env
        if not name or not name.replace("_", "a").isalnum() or name[0].isdigit():
            raise Ros2Error(f"invalid ROS 2 node name {name!r} (letters, digits and _)")
        self.name = name
        self.namespace = namespace if namespace.startswith("/") else "/" + namespace
        self.domain_id = domain_id_from(env) if domain_id is None else domain_id
        _DOMAINS.join(self.domain_id, cyclone_config_from(env))
        try:
            self.participant = DomainParticipant(self.domain_id)
        except BaseException:
            _DOMAINS.leave(self.domain_id)
            raise
        self._lock = threading.Lock()
        self._readers: list[Gid] = []
        self._writers: list[Gid] = []
        self._topics: dict[str, Topic] = {}
        self._entities: list[Any] = []
        graph_topic = Topic(self.participant, DISCOVERY_TOPIC, ParticipantEntitiesInfo)
        self._graph = DataWriter(self.participant, graph_topic, ros_qos.latched(1))
        self._announce()
        self.closed = False

    # -- endpoints ------------------------------------------------------------------
    def _topic(self, name: str, msg_type: type) -> tuple[Topic, str]:
        dds = dds_topic(name, self.namespace)
        with self._lock:
            topic = self._topics.get(dds)
            if topic is None:
                topic = self._topics[dds] = Topic(self.participant, dds, msg_type)
        return topic, dds[2:]

    def publisher(self, topic: str, msg_type: type[M], qos: Qos | None = None) -> Publisher[M]:
        t, ros_name = self._topic(topic, msg_type)
        writer = DataWriter(self.participant, t, qos or ros_qos.default())
        with self._lock:
            self._writers.append(_gid(writer))
            self._entities.append(writer)
        self._announce()
        return Publisher(writer, ros_name)

    def subscription(
        self,
        topic: str,
        msg_type: type[M],
        callback: Callable[[M], None],
        qos: Qos | None = None,
        *,
        latest_only: bool = False,
    ) -> Subscription[M]:
        """Call ``callback`` with every sample that arrives, in order; with
        ``latest_only``, with the newest of those that arrived together."""
        t, ros_name = self._topic(topic, msg_type)

        def on_data(reader: DataReader) -> None:
            # invalid samples carry instance states only
            samples = [s for s in reader.take(64) if isinstance(s, msg_type)]
            for sample in samples[-1:] if latest_only else samples:
                callback(sample)

        reader = DataReader(self.participant, t, qos or ros_qos.default(), Listener(
            on_data_available=on_data
        ))  # fmt: skip
        with self._lock:
            self._readers.append(_gid(reader))
            self._entities.append(reader)
        self._announce()
        return Subscription(reader, ros_name)

    # -- the ROS graph --------------------------------------------------------------
    def _announce(self) -> None:
        with self._lock:
            node = NodeEntitiesInfo(
                self.namespace, self.name, list(self._readers), list(self._writers)
            )
        self._graph.write(ParticipantEntitiesInfo(_gid(self.participant), [node]))

    def close(self) -> None:
        """Leave the graph and the domain (idempotent)."""
        if self.closed:
            return
        self.closed = True
        self._graph.write(ParticipantEntitiesInfo(_gid(self.participant), []))
        with self._lock:
            entities, self._entities = self._entities, []
        for entity in [*entities, self._graph, *self._topics.values(), self.participant]:
            _delete(entity)
        _DOMAINS.leave(self.domain_id)

    def __enter__(self) -> Node:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
