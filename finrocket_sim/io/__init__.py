"""File formats that stand on their own: the rig log (and, above the physics, nothing else)."""
