"""Rig adapter: log format, serial protocol, emulator, drive and replay."""
