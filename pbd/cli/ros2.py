"""``--ros2``: pbd's node on ROS 2 for a run or a teach session (see docs/ros2.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from pbd.cell.cell_file import static_bodies
from pbd.cli.common import fail_usage
from pbd.dsl.cell import CellFile


def _node(cell_file: Any, suffix: str, what: str):
    """A node named after the cell file's ``ros2.node_name`` (default ``pbd``) with
    ``suffix``, in the block's domain or ``ROS_DOMAIN_ID``; exits 2 when it cannot join."""
    try:
        from pbd.ros2.node import Node
    except ImportError as exc:
        fail_usage(f"{what} needs the ROS 2 extra (pip install 'pbd[ros2]'): {exc}")
    spec = cell_file.ros2
    name = ("pbd" if spec is None else spec.node_name) + suffix
    try:
        return Node(name, domain_id=None if spec is None else spec.domain_id)
    except Exception as exc:  # the binding's DDSException, a bad ROS_DOMAIN_ID
        fail_usage(f"{what}: cannot join ROS 2: {exc}")


def depth_cloud(eyes: Any, camera: Any):
    """The bridges' ``cloud``: the latest frame of ``eyes`` (a ``CellPerception``) as
    ``(stamp, points, grey)``, when the camera delivers depth."""
    from pbd.perception.depth import frame_cloud

    def latest():
        frame = eyes.last_frame
        cloud = frame_cloud(frame, camera.model)
        return None if cloud is None else (frame.stamp, cloud.points, cloud.grey)

    return latest


def start_bridge(engine: Any, cell_dir: Path) -> Any:
    """The run bridge on a node ``pbd`` (the cell file's ``ros2.node_name``; with
    ``_run`` appended on the ros2 backend, whose cell has that node already).

    ``cell_dir``: the cell file's directory, where its mesh obstacles' files are: the
    bridge publishes the cell's obstacles, built here (``pbd.ros2`` reads no cell file).
    """
    from pbd.ros2.run_bridge import RunBridge

    on_ros2 = engine.cell_file.backend == "ros2"
    node = _node(engine.cell_file, "_run" if on_ros2 else "", "--ros2")
    obstacles = static_bodies(engine.cell_file, cell_dir)
    bridge = RunBridge(
        node, engine, obstacles=obstacles, joint_states=not on_ros2,
        cloud=depth_cloud(engine.eyes, engine.cell.camera),
    )  # fmt: skip
    typer.echo(f"ros2: node /{node.name} in domain {node.domain_id}")
    return bridge


def teach_node(cell_file: Any, what: str):
    """The teach session's node ``pbd_teach`` (``<ros2.node_name>_teach``), shared by
    ``--ros2`` and ``--input ros2:NS``."""
    return _node(cell_file, "_teach", what)


def start_teach_bridge(node: Any, session: Any, cell_file: CellFile, cell_dir: Path) -> Any:
    """The teach bridge on ``node``: it publishes after every tick of ``session``, and
    the cell's obstacles once (``cell_dir``: the cell file's directory, for meshes)."""
    from pbd.ros2.teach_bridge import TeachBridge

    obstacles = static_bodies(cell_file, cell_dir)
    on_ros2 = cell_file.backend == "ros2"
    bridge = TeachBridge(
        node, session, obstacles=obstacles, joint_states=not on_ros2,
        cloud=depth_cloud(session.eyes, session.cell.camera),
    )  # fmt: skip
    typer.echo(f"ros2: node /{node.name} in domain {node.domain_id}", err=True)
    return bridge


def handheld_source(namespace: str, node: Any):
    """``--input ros2:NS``: the source listening to ``NS/pose`` and ``NS/joy`` on ``node``."""
    from pbd.ros2.node import Ros2Error, dds_topic  # the node exists: the extra is there
    from pbd.ros2.teleop import HandheldSource

    try:
        dds_topic(namespace or "?")
        if not namespace.startswith("/"):
            raise Ros2Error(f"expected a namespace such as /handheld, found {namespace!r}")
    except Ros2Error as exc:
        fail_usage(f"--input ros2:{namespace}: {exc}")
    source = HandheldSource(node, namespace)
    topics = f"{source.pose_topic} and {source.joy_topic}"
    typer.echo(f"ros2: /{node.name} listening to {topics}", err=True)
    return source
