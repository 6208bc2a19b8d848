"""Cells: robot, gripper, camera, tactile sensor and clock behind one interface.

:mod:`pbd.cell.interfaces` is the contract every backend implements;
:mod:`pbd.cell.registry` builds the backend a cell file names (``sim`` now).
The shared parts every backend uses live here too: the arm's control law
(:mod:`pbd.cell.arm_control`) and the camera's perception
(:mod:`pbd.cell.perception`). ``pbd.cell`` imports control, perception and
devices, and of the language only the cell-file and object models (in the
registry and the backends' builders).
"""
