"""Names shared by every layer: states, inputs, configurations, joints, analysis channels.

One list each, so that a scenario, the linear model, the MuJoCo rig and a comparison
address the same quantity by the same name (never by the paper's state indices: its
Eq. 46 contradicts its Eq. 3; see docs/model.md). The columns of trajectories and rig logs
are in `finrocket_sim.core.columns`.
"""

from __future__ import annotations

import numpy as np

from finrocket_sim.core.columns import state_column

#: the paper's 12 states (Eq. 3): CM position and velocity, Euler angles and their rates
STATE_NAMES = ("x", "y", "z", "xdot", "ydot", "zdot",
               "phi", "theta", "psi", "phidot", "thetadot", "psidot")
STATE_UNITS = ("m", "m", "m", "m/s", "m/s", "m/s", "rad", "rad", "rad", "rad/s", "rad/s", "rad/s")
#: the four fin deflections [rad]
INPUT_NAMES = ("delta1", "delta2", "delta3", "delta4")

#: the MuJoCo rig's configurations: the paper's linear-model conditions, and the real rig
CONFIGS = ("ideal", "rig")
#: hinge joints of the gimbal (innermost first) and of the fins
GIMBAL_JOINTS = ("roll", "pitch", "yaw")
FIN_NAMES = ("fin1", "fin2", "fin3", "fin4")

#: the paper's analysis channels (Eq. 45 with unit scale): fin pattern, angle, rate state
CHANNELS = {
    "pitch": (np.array([1.0, 0.0, -1.0, 0.0]), "theta", "thetadot"),
    "yaw": (np.array([0.0, 1.0, 0.0, -1.0]), "psi", "psidot"),
    "roll": (np.array([1.0, 1.0, 1.0, 1.0]), "phi", "phidot"),
}

#: trajectory columns per axis: (angle, Euler rate)
AXES = {axis: (state_column(angle), state_column(rate))
        for axis, (_, angle, rate) in CHANNELS.items()}
#: the signal a step on each axis is judged by: the angle for pitch and yaw, the rate for roll
STEP_SIGNAL = {"pitch": AXES["pitch"][0], "yaw": AXES["yaw"][0], "roll": AXES["roll"][1]}
