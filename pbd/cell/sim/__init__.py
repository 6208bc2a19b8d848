"""The ``sim`` backend: a kinematic arm, a gripper meeting rigid boxes, a rendered
camera and the tactile firmware simulator on a pty, all on simulated time."""
