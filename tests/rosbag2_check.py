"""Checks a recording as third-party ROS 2 readers see it: rosbags and the mcap package.

Every recording the suite writes goes through :func:`check_rosbag2` (the
autouse fixture in ``tests/conftest.py`` runs it on each ``*.mcap`` a test
leaves in its ``tmp_path``).
"""

from __future__ import annotations

from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Channel, Footer, Header, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML

STORES = (Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY)


def check_with_mcap(path: Path) -> dict[str, int]:
    """The mcap package: CRCs, the ros2 profile's rules, every message decoded; the
    index and statistics of a complete file agree with its messages."""
    counts: dict[str, int] = {}
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    factory = DecoderFactory()
    complete = False
    with path.open("rb") as f:
        records = StreamReader(f, validate_crcs=True).records
        header = next(records)
        assert isinstance(header, Header) and header.profile == Profile.ROS2, header
        for record in records:
            if isinstance(record, Schema):
                assert record.encoding == SchemaEncoding.ROS2, (record.name, record.encoding)
                schemas[record.id] = record
            elif isinstance(record, Channel):
                assert record.message_encoding == MessageEncoding.CDR, record.topic
                qos = YAML(typ="safe").load(record.metadata["offered_qos_profiles"])
                assert qos and {"history", "reliability", "durability"} <= set(qos[0]), record
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels[record.channel_id]
                decoder = factory.decoder_for(channel.message_encoding, schemas[channel.schema_id])
                assert decoder is not None
                decoder(record.data)
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
            elif isinstance(record, Footer):
                complete = record.summary_start != 0
    if complete:
        with path.open("rb") as f:
            reader = make_reader(f, validate_crcs=True)
            stats = reader.get_summary().statistics
            assert stats.message_count == sum(counts.values())
            indexed: dict[str, int] = {}
            for _, channel, _ in reader.iter_messages():
                indexed[channel.topic] = indexed.get(channel.topic, 0) + 1
            assert indexed == counts
    return counts


def check_with_rosbags(path: Path) -> dict[str, int]:
    """rosbags' rosbag2 reader: the file opens, every channel has its QoS, and every
    message deserializes with the Humble and Jazzy types (the recorded definition for
    types a distribution does not ship, e.g. pbd_msgs)."""
    counts: dict[str, int] = {}
    with Reader(path) as reader:
        for conn in reader.connections:
            assert conn.ext.serialization_format == "cdr", conn.topic
            assert conn.ext.offered_qos_profiles, conn.topic
        for store_name in STORES:
            store = get_typestore(store_name)
            extra: dict = {}
            for conn in reader.connections:
                if conn.msgtype not in store.types:
                    extra.update(get_types_from_msg(conn.msgdef.data, conn.msgtype))
            store.register({k: v for k, v in extra.items() if k not in store.types})
            counts = {}
            for conn, _, raw in reader.messages():
                store.deserialize_cdr(raw, conn.msgtype)
                counts[conn.topic] = counts.get(conn.topic, 0) + 1
        assert sum(counts.values()) == reader.message_count
    return counts


def check_rosbag2(path: Path) -> dict[str, int]:
    """Both readers open ``path`` and agree on its messages; returns topic -> count."""
    by_mcap = check_with_mcap(path)
    by_rosbags = check_with_rosbags(path)
    assert by_mcap == by_rosbags, (by_mcap, by_rosbags)
    return by_mcap
