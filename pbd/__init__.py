"""pbd: a cobot programming-by-demonstration engine.

Teach object-specific primitives by demonstration, compose them into JSON
tasks, validate them, dry-run them on a simulated cell and run them on a real
one. See ``docs/`` for the task language, control, perception and devices.
"""

__version__ = "0.1.0"
