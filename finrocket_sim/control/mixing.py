"""Mixing: the one step between channel commands (U_theta, U_psi, U_phi) and the four fins.

The paper's analysis patterns (Eq. 45, `finrocket_sim.core.names.CHANNELS`) are the columns
of the mixing matrix M (4 x 3)::

    delta = M U,   M = [[1, 0, 1], [0, 1, 1], [-1, 0, 1], [0, -1, 1]]

The columns are orthogonal (M^T M = diag(2, 2, 4)), so the left inverse
M^+ = diag(1/2, 1/2, 1/4) M^T recovers U exactly: ``unmix(mix(U)) == U``. Going the other
way, ``mix(unmix(delta))`` projects the fins onto the three channels; the fourth pattern
[1, -1, 1, -1] moves no axis and is dropped.

Roll resolution: the fins turn with the rocket, the gimbal angles theta and psi do not.
When the rocket has rolled by phi, a pitch or yaw moment wanted about the gimbal's axes
needs body-axis commands rotated by -phi:
``U_theta_body = cos(phi) U_theta + sin(phi) U_psi``,
``U_psi_body = -sin(phi) U_theta + cos(phi) U_psi``. At phi = 0 it is the identity;
`resolve` does it, the controller interface applies it when the controller file asks.
"""

from __future__ import annotations

import numpy as np

from finrocket_sim.core.linalg import rows_times
from finrocket_sim.core.names import CHANNELS

#: order of the channel commands everywhere in the control layer
CHANNEL_ORDER = ("pitch", "yaw", "roll")
#: names of the channel commands, in that order
COMMAND_NAMES = ("U_theta", "U_psi", "U_phi")

#: (4, 3) mixing matrix: column c is channel c's fin pattern
MIX = np.column_stack([CHANNELS[c][0] for c in CHANNEL_ORDER])
#: (3, 4) its exact left inverse
UNMIX = np.diag(1.0 / np.sum(MIX**2, axis=0)) @ MIX.T


def mix(u: np.ndarray) -> np.ndarray:
    """Fin deflections (..., 4) [rad] from channel commands (..., 3) [rad]."""
    return rows_times(u, MIX)


def unmix(fins: np.ndarray) -> np.ndarray:
    """Channel commands (..., 3) [rad] of fin deflections (..., 4): the least-squares ones."""
    return rows_times(fins, UNMIX)


def resolve(u: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Channel commands wanted about the gimbal axes, rotated into body axes by roll phi [rad].

    u: (..., 3); phi: scalar or (...,). Roll is unchanged.
    """
    u = np.asarray(u, dtype=float)
    c, s = np.cos(phi), np.sin(phi)
    out = u.copy()
    out[..., 0] = c * u[..., 0] + s * u[..., 1]
    out[..., 1] = -s * u[..., 0] + c * u[..., 1]
    return out
