"""Closed-loop control: the controller interface shared by every plant (linear model,
MuJoCo rig, real rig), the reference controllers (LQR, PID, a user's state space), their
controller files and their design analysis (margins at the plant input)."""
