"""Matrix products whose bits do not depend on how many rows travel together.

numpy hands ``x @ m.T`` to BLAS, which picks a kernel by shape (one row: a matrix-vector
kernel; a block of rows: one of several matrix-matrix kernels, each summing in its own
order, with or without fused multiply-adds). A row's last bits then depend on the batch
it is computed in and on the BLAS build, so a run flown alone and the same run flown in a
batch of 64 would differ by an ulp. `rows_times` sums each row's products in one fixed
order with plain multiplies and adds: the same bits for a row alone or in any batch, on
any machine.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rows_times"]


def rows_times(x: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``x @ m.T`` for x (..., k) and m (j, k): (..., j), each entry summed over k in order."""
    x = np.asarray(x, dtype=float)
    m = np.asarray(m, dtype=float)
    if m.shape[1] != x.shape[-1]:
        raise ValueError(f"cannot multiply rows of {x.shape[-1]} by a matrix of {m.shape}")
    if m.shape[1] == 0:
        return np.zeros((*x.shape[:-1], m.shape[0]))
    out = x[..., 0:1] * m[:, 0]
    for k in range(1, m.shape[1]):
        out = out + x[..., k:k + 1] * m[:, k]
    return out
