"""The cell's geometry as one scene model, collision queries, planning and trajectories.

Read alike by ``pbd validate --cell``, the run, the viewer and the backends (as
MoveIt's planning scene): the robot's collision geometry from its URDF
(:mod:`.robot_collision`), the static obstacles, the table and the known objects
(:mod:`.scene`), the joint paths a motion sweeps (:mod:`.paths`), a planner for
the transfers a straight motion cannot make (:mod:`.planner`) and the time
parameterization the arm controller tracks (:mod:`.trajectory`). It knows the
control package's robot model and nothing of tasks or cell files: callers build
the scene from their own terms.
"""
