"""Cells: robot + camera + gripper + devices behind one interface.

The ``sim`` backend (:class:`SimCell`) integrates the control layer's joint
velocities on simulated time and runs the same scene-memory path as a real
cell. ``pbd.cell`` imports control, perception and devices, never dsl or bt:
the engine (``pbd.bt.cell_factory``) builds a cell from a cell file.
"""
