"""What an rclpy node sees of the ROS graph (the rclpy peers' report, as JSON)."""

from __future__ import annotations


def graph(node) -> dict:
    """Node names, topic types, and the QoS of the publishers of ``/tf`` and ``/tf_static``."""

    def qos_of(topic: str) -> list[dict]:
        return [
            {"node": i.node_name, "durability": i.qos_profile.durability.name,
             "reliability": i.qos_profile.reliability.name, "type": i.topic_type}
            for i in node.get_publishers_info_by_topic(topic)
        ]  # fmt: skip

    return {
        "nodes": [name for name, _ in node.get_node_names_and_namespaces()],
        "topics": {name: types for name, types in node.get_topic_names_and_types()},
        "tf": qos_of("/tf"),
        "tf_static": qos_of("/tf_static"),
    }
