"""The ``franka`` backend: a Franka arm and Hand through libfranka (``pylibfranka``).

pylibfranka holds Python's GIL inside its blocking calls (measured: a
``Gripper.move`` stopped a 1 kHz thread of the same process for 1.4 s, and a
``readOnce`` loop starves the other threads), so the 1 kHz robot loop and the
gripper each run in a child process of their own (:mod:`.link`,
:mod:`.gripper`) and the engine's process only exchanges goals and state with
them (a pipe and a shared-memory state block).
"""
