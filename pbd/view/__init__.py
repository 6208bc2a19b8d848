"""Live 3D browser view of a cell (viser): robot, objects, taught frames, scene
memory and the behaviour tree's status; the virtual handheld controller
(teleoperation source) and the taught-frame editor; off loopback only browsers
paired with the session's secret may act (:mod:`access`).

Imports ``pbd.cell``, ``pbd.dsl`` and ``pbd.auth`` only (the engine is passed in and used
through its public methods; the scene memory through a protocol).
"""
