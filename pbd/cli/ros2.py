"""``--ros2``: pbd's node on ROS 2 for a run or a teach session (see docs/ros2.md)."""

from __future__ import annotations

from typing import Any

import typer

from pbd.cli.common import fail_usage


def start_bridge(engine: Any):
    """The run bridge on a node ``pbd`` (the cell file's ``ros2.node_name``; with
    ``_run`` appended on the ros2 backend, whose cell has that node already), in the
    block's domain or ``ROS_DOMAIN_ID``; exits 2 when the ROS 2 extra is missing."""
    try:
        from pbd.ros2.node import Node
        from pbd.ros2.run_bridge import RunBridge
    except ImportError as exc:
        fail_usage(f"--ros2 needs the ROS 2 extra (pip install 'pbd[ros2]'): {exc}")
    spec = engine.cell_file.ros2
    name = "pbd" if spec is None else spec.node_name
    if engine.cell_file.backend == "ros2":
        name += "_run"
    domain = None if spec is None else spec.domain_id
    try:
        node = Node(name, domain_id=domain)
    except Exception as exc:  # the binding's DDSException, a bad ROS_DOMAIN_ID
        fail_usage(f"cannot join ROS 2: {exc}")
    bridge = RunBridge(node, engine, joint_states=engine.cell_file.backend != "ros2")
    typer.echo(f"ros2: node /{name} in domain {node.domain_id}")
    return bridge


def handheld_source(namespace: str):
    """``--input ros2:NS``: (source, closer) on a node ``pbd_teach`` in ``ROS_DOMAIN_ID``."""
    try:
        from pbd.ros2.node import Node, Ros2Error, dds_topic
        from pbd.ros2.teleop import HandheldSource
    except ImportError as exc:
        fail_usage(f"--input ros2: needs the ROS 2 extra (pip install 'pbd[ros2]'): {exc}")
    try:
        dds_topic(namespace or "?")
        if not namespace.startswith("/"):
            raise Ros2Error(f"expected a namespace such as /handheld, found {namespace!r}")
        node = Node("pbd_teach")
    except Exception as exc:  # a bad name or ROS_DOMAIN_ID, the binding's DDSException
        fail_usage(f"--input ros2:{namespace}: {exc}")
    source = HandheldSource(node, namespace)
    topics = f"{source.pose_topic} and {source.joy_topic}"
    typer.echo(f"ros2: /pbd_teach listening to {topics}", err=True)
    return source, node.close
