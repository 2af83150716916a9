"""Rig adapter: the wire protocol, the link (``link/``), the real-time drive (``drive/``),
the emulator (``emulator/``) and replay."""
