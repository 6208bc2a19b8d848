"""The ros2 backend's own behaviour beyond the conformance suite: the command timeout,
a robot that is not there, and the DDS settings that keep every test on loopback."""

from __future__ import annotations

import json
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from pbd import geometry
from pbd.cell.errors import CellError
from pbd.cell.interfaces import PoseGoal
from pbd.ros2 import loopback
from pbd.ros2.msgs import Float64MultiArray, String
from pbd.ros2.node import Node, cyclone_config_from

from .rig import Ros2Peer, environ, ros2_cell_data

TOOL_DOWN = geometry.axis_angle((1, 0, 0), np.pi)


def test_when_joint_states_stop_pbd_commands_zero_and_the_run_fails() -> None:
    timeout_ms = 500.0
    with Ros2Peer(ros2_cell_data(state_timeout_ms=timeout_ms)) as peer:
        cell = peer.open_cell()
        echoed: list[list[float]] = []
        got_zero = threading.Event()

        def on_echo(msg: Float64MultiArray) -> None:
            echoed.append(list(msg.data))
            if not any(msg.data):
                got_zero.set()

        with environ(peer.env), Node("freezer") as node:
            node.subscription("/sim/commands", Float64MultiArray, on_echo)
            freeze = node.publisher("/sim/freeze", String)
            try:
                cell.arm.set_goal(PoseGoal(geometry.transform(TOOL_DOWN, (0.6, 0.2, 0.3))))
                cell.clock.wait(0.3)
                assert np.max(np.abs(cell.arm.state().dq)) > 0.05  # moving
                time.sleep(1.0)  # the freezer's endpoints matched
                freeze.publish(String("stop"))
                start = time.monotonic()
                with pytest.raises(CellError, match="no joint state on /joint_states"):
                    while time.monotonic() - start < 10.0:
                        cell.clock.wait(0.01)
                waited = time.monotonic() - start
                assert waited < 5.0
                assert got_zero.wait(5.0), f"no zero command after the timeout: {echoed[-3:]}"
                assert echoed[-1] == [0.0] * cell.robot.nq
                with pytest.raises(CellError):  # the fault holds until the cell is reopened
                    cell.arm.set_goal(PoseGoal(cell.arm.tcp_pose()))
            finally:
                cell.close()


def test_a_cell_whose_robot_is_not_there_fails_to_open_clearly(tmp_path: Path) -> None:
    from pbd.bt.engine import load_cell
    from pbd.cell.registry import open_cell

    data = ros2_cell_data(domain_id=loopback.random_domain_id(), connect_timeout_s=0.5)
    path = tmp_path / "cell.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    cell_file, objects, _ = load_cell(path)
    env = loopback.loopback_env(tmp_path / "dds", data["ros2"]["domain_id"])
    expected = r"no joint state on /joint_states within 0.5 s"
    with environ(env), pytest.raises(CellError, match=expected):
        open_cell(cell_file, objects, tmp_path)


def test_the_dds_settings_keep_every_packet_on_loopback(tmp_path: Path) -> None:
    ids = {loopback.random_domain_id() for _ in range(20)}
    assert len(ids) > 1 and all(0 < i <= 101 for i in ids)  # a domain of its own per test
    env = loopback.loopback_env(tmp_path, 42)
    assert env["ROS_DOMAIN_ID"] == "42"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == env["FASTDDS_DEFAULT_PROFILES_FILE"]

    ns = {"c": "https://cdds.io/config"}
    cyclone = ET.parse(env["CYCLONEDDS_URI"].removeprefix("file://")).getroot()
    interfaces = cyclone.findall(".//c:Interfaces/c:NetworkInterface", ns)
    assert [(i.get("address"), i.get("multicast")) for i in interfaces] == [("127.0.0.1", "false")]
    assert cyclone.find(".//c:AllowMulticast", ns).text == "false"
    assert [p.get("address") for p in cyclone.findall(".//c:Peers/c:Peer", ns)] == ["127.0.0.1"]

    ns = {"f": "http://www.eprosima.com"}
    fast = ET.parse(env["FASTDDS_DEFAULT_PROFILES_FILE"]).getroot()
    assert fast.find(".//f:useBuiltinTransports", ns).text == "false"  # no SHM, no defaults
    assert [t.text for t in fast.findall(".//f:transport_descriptor/f:type", ns)] == ["UDPv4"]
    addresses = [a.text for a in fast.findall(".//f:locator/f:udpv4/f:address", ns)]
    assert addresses and set(addresses) == {"127.0.0.1"}
    assert not fast.findall(".//f:metatrafficMulticastLocatorList", ns)
    assert not fast.findall(".//f:defaultMulticastLocatorList", ns)

    # pbd's node: the site's file when given, the loopback config under LOCALHOST
    assert env["CYCLONEDDS_URI"] in cyclone_config_from(env)
    local = cyclone_config_from({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    assert 'address="127.0.0.1" multicast="false"' in local
    assert "127.0.0.1" not in cyclone_config_from({})  # elsewhere: the site's network
