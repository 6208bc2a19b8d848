"""Teaching by demonstration: teleoperation, keyframes, demonstrations, registration, recording.

Data flow of one tick: an input source (:mod:`sources`, :mod:`keyboard`,
:mod:`spacemouse`, :mod:`viewer_input`) -> the clutch and the control multiplexer
(:mod:`teleop`) -> the arm's streamed target; the operator's buttons ->
keyframes against the perceived object (:mod:`keyframes`), the grasp force
derived from the part (:mod:`grasp_force`) -> checked and saved into the
object library (:mod:`library`); the demonstrated actions -> a task file
(:mod:`task_builder`). Around it: the 3-point registration of the input
device (:mod:`registration`), the rosbag2 MCAP recorder of sessions and runs
(:mod:`recorder`, :mod:`rosbag`, :mod:`ros2_msgs`, :mod:`run_recording`,
:mod:`replay`), haptic feedback (:mod:`haptics`) and the terminal view
(:mod:`tui`). Networked sources take only paired senders (``pbd.auth``).
:class:`~pbd.teach.session.TeachSession` ties them together.
See ``docs/teach.md``.
"""
