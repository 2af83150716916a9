"""The one zero-order hold of the project: exact discretisation of x' = A x + B u."""

from __future__ import annotations

import numpy as np


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of x' = A x + B u with u held over dt [s]: the exponential of [[A, B], [0, 0]]."""
    import scipy.linalg  # 0.17 s: linearize --json imports the linear model, never holds it

    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a
    big[:n, n:] = b
    e = scipy.linalg.expm(big * dt)
    return e[:n, :n], e[:n, n:]
