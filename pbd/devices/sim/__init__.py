"""Firmware emulators of the devices, speaking the real protocols over a pty or TCP."""
