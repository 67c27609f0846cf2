"""Boolean masks over samples: their maximal runs (intervals) and their dilation.

One implementation of two chores that the verifier, the residual statistics and the
planner's windows all need: turning "sample k breaks a limit" into intervals, and
widening a mask by a few samples on each side.
"""
from __future__ import annotations

import numpy as np

__all__ = ["mask_intervals", "run_bounds", "dilate"]

#: dilations up to this many samples are done by shifted ORs (faster there)
_SHIFT_MAX = 32


def run_bounds(mask) -> tuple[np.ndarray, np.ndarray]:
    """First and last index (both inclusive) of each maximal run of True in a 1-D mask.

    Returns two int arrays of equal length R (R = 0 when nothing is True)."""
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 1:
        raise ValueError(f"expected a 1-D mask, got shape {m.shape}")
    d = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    return np.nonzero(d == 1)[0], np.nonzero(d == -1)[0] - 1


def mask_intervals(mask) -> list[tuple[int, int]]:
    """Maximal runs of True in a 1-D mask as ``[(start, end), ...]``, ``end`` inclusive."""
    starts, ends = run_bounds(mask)
    return [(int(s), int(e)) for s, e in zip(starts, ends)]


def dilate(mask, n: int) -> np.ndarray:
    """Widen a mask by ``n`` >= 0 samples on each side along axis 0.

    ``mask``: (N,) or (N, C) bool; each column of a 2-D mask is dilated on its own.
    Sample k of the result is True when any sample in k-n..k+n (clipped to the array)
    is True.  O(N C) by a cumulative sum, or O(n N C) by shifts when n is small."""
    m = np.asarray(mask, dtype=bool)
    if m.ndim not in (1, 2):
        raise ValueError(f"expected a 1-D or 2-D mask, got shape {m.shape}")
    n = int(n)
    if n < 0:
        raise ValueError(f"expected a dilation n >= 0, got {n}")
    if n == 0 or m.shape[0] == 0:
        return m.copy()
    N = m.shape[0]
    if n <= _SHIFT_MAX:
        # a few shifted ORs beat the cumulative sum's int64 passes and gathers for small
        # n (measured: (2000, 37) with n = 10, 0.05 ms against 0.33 ms; even at n ~ 64)
        out = m.copy()
        for s in range(1, min(n, N - 1) + 1):
            out[s:] |= m[:-s]
            out[:-s] |= m[s:]
        return out
    c = np.concatenate([np.zeros((1,) + m.shape[1:], dtype=np.int64),
                        np.cumsum(m, axis=0, dtype=np.int64)])
    k = np.arange(N)
    lo = np.clip(k - n, 0, N)
    hi = np.clip(k + n + 1, 0, N)
    return (c[hi] - c[lo]) > 0
