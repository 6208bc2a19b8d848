"""ROS 2 on DDS without a ROS install: message types, the node, TF and topic sources.

pbd speaks ROS 2's wire conventions directly through Eclipse Cyclone DDS's
Python binding (the ``pbd[ros2]`` extra): topics are DDS topics named
``rt/<topic>`` with types ``<pkg>::msg::dds_::<Type>_`` in plain CDR, the
node announces itself on ``ros_discovery_info`` so it shows in the ROS graph,
and QoS follows ROS 2's profiles. This package knows nothing of tasks, trees
or cell files; the cell backend (:mod:`pbd.cell.ros2`), the run and teach bridges
(:mod:`pbd.ros2.run_bridge`, :mod:`pbd.ros2.teach_bridge`, both on
:mod:`pbd.ros2.cell_bridge`) and the handheld source (:mod:`pbd.ros2.teleop`) use it.
"""
