"""The operator's button vocabulary, shared by every input source.

A source reports button *names*; the teaching session gives them meaning.
Keyframe buttons capture that keyframe; ``keyframe`` captures the next one
still missing (one button is enough on a handheld controller).
"""

from __future__ import annotations

GRASP_KEYFRAMES = ("pre_grasp", "grasp", "post_grasp")
PLACE_KEYFRAMES = ("pre_place", "place", "post_place")
KEYFRAMES = GRASP_KEYFRAMES + PLACE_KEYFRAMES

NEXT_KEYFRAME = "keyframe"
CLOSE = "close"
"""Close the gripper on the object (the demonstration grasp)."""
OPEN = "open"
"""Open the gripper (release, or prepare the opening before a grasp)."""
PERCEIVE = "perceive"
SAVE = "save"
"""Check and save what was taught into the object library."""
UNDO = "undo"
"""Forget the keyframe captured last (a wrong press, or to take it again)."""
REGISTER_POINT = "register_point"
"""Take the controller's position as the next point of a 3-point registration."""

ASSIST_ABOVE = "go_above"
"""Go over the object in view at its pre-grasp (holding: straight up, the post-grasp)."""
ASSIST_DOWN = "go_down"
"""Down to grasp the object below (carrying: down onto the target)."""
ASSIST_TARGET = "go_target"
"""Carrying: over the target at the pre-place (after a release: straight up)."""
ASSIST_YAW = "match_yaw"
"""Turn in place to the yaw of the object in view (carrying: of the target)."""
ASSIST_HOME = "go_home"
"""Back to the pose the session started at."""
ASSISTS = {
    ASSIST_ABOVE: "above",
    ASSIST_DOWN: "down",
    ASSIST_TARGET: "target",
    ASSIST_YAW: "yaw",
    ASSIST_HOME: "home",
}

ALL = frozenset(
    {*KEYFRAMES, NEXT_KEYFRAME, CLOSE, OPEN, PERCEIVE, SAVE, UNDO, REGISTER_POINT, *ASSISTS}
)

VIEWER_BUTTONS = {"grasp": CLOSE, "release": OPEN, "waypoint": NEXT_KEYFRAME}
"""The viewer gizmo's default buttons (grasp, release, waypoint) in this vocabulary
(its "grasp" closes the gripper; it is not the grasp keyframe)."""
