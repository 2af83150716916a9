"""Validation of the arrays and scalars the comparison figures take.

Every figure of `metrics`, `stepinfo` and `resample` raises ``ValueError`` on non-1-D
input, mismatched lengths, empty arrays or non-finite (NaN / inf) values; these are the
checks, each naming the argument it rejects.
"""

from __future__ import annotations

import numpy as np

__all__ = ["as_1d", "as_time", "finite_scalar", "same_length"]


def as_1d(name: str, x, *, min_size: int = 1) -> np.ndarray:
    """Return ``x`` as a finite 1-D float array or raise ``ValueError``."""
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {a.shape}")
    if a.size < min_size:
        raise ValueError(f"{name} needs at least {min_size} sample(s), got {a.size}")
    if not np.all(np.isfinite(a)):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        raise ValueError(f"{name} contains {bad} non-finite value(s) (NaN or inf)")
    return a


def same_length(**arrays: np.ndarray) -> None:
    """Raise ``ValueError`` unless every array has the same length (named in the message)."""
    sizes = {k: v.size for k, v in arrays.items()}
    if len(set(sizes.values())) != 1:
        desc = ", ".join(f"{k}: {n}" for k, n in sizes.items())
        raise ValueError(f"arrays must have the same length ({desc})")


def as_time(name: str, t, *, min_size: int = 1) -> np.ndarray:
    """Return ``t`` as a finite, strictly increasing 1-D float array."""
    a = as_1d(name, t, min_size=min_size)
    if a.size > 1 and not np.all(np.diff(a) > 0):
        raise ValueError(f"{name} must be strictly increasing")
    return a


def finite_scalar(name: str, x) -> float:
    """Return ``x`` as a finite float or raise ``ValueError``."""
    v = float(x)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v
