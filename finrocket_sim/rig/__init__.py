"""Rig adapter: serial protocol, transports, the emulator, the real-time drive loop and replay."""
