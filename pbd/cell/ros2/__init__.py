"""The ``ros2`` backend: a ros2_control robot over ROS 2 topics (pbd's node on Cyclone DDS).

The arm is velocity-driven through the shared control law
(:class:`~pbd.cell.arm_control.ArmController`): joint states from the
``joint_state_broadcaster`` in, ``Float64MultiArray`` velocities to a forward
velocity controller out, one per state (:mod:`.link`). The gripper's finger
joints take positions from a forward position controller (:mod:`.gripper`);
the camera's frames are ``sensor_msgs/Image`` (:mod:`.camera`).
"""
