"""The constraint rows one solve holds (:class:`RowSelection`), as
:meth:`.transcription.Transcription.select` returns them."""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

__all__ = ["RowSelection", "carried_by_id", "ccs_sparsity", "known_ids"]


@dataclass(frozen=True, eq=False)
class RowSelection:
    """The selected constraint rows of one transcription, immutable (every array is
    read-only).

    ``knot_rows`` (K, n_knot), ``jerk_rows`` (K-1, n_interval): the masks asked for;
    ``kk``, ``cc`` (n_k,): knot and row-table column of each knot row kept (rows no
    control point can move are left out); ``jk``, ``ji`` (n_j,): interval and jerk row
    of each jerk row kept, ``jside``, ``jleg`` (n_j,) its end of the interval (0 start,
    1 end) and leg; ``stop`` the stop rows kept (indices into the transcription's
    :class:`~.stop_rows.StopRows`); ``lbg``, ``ubg`` (ng,) the scaled bounds (knot rows,
    jerk rows, stop rows, in that order).
    Derived data of the selection (its Jacobian pattern, CCS sparsity, QP windows) is
    built by the transcription once it is asked for and kept with it.
    """

    knot_rows: np.ndarray
    jerk_rows: np.ndarray
    kk: np.ndarray
    cc: np.ndarray
    jk: np.ndarray
    ji: np.ndarray
    jside: np.ndarray
    jleg: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    stop: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    _derived: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        for name in ("knot_rows", "jerk_rows", "kk", "cc", "jk", "ji", "jside", "jleg",
                     "lbg", "ubg", "stop"):
            getattr(self, name).setflags(write=False)

    @property
    def ng(self) -> int:
        """Number of selected rows (knot rows, then jerk rows, then stop rows)."""
        return int(self.kk.size + self.jk.size + self.stop.size)

    def _derive(self, key: str, value):
        """Keep ``value`` as the selection's derived ``key`` (a function of the rows
        alone) and return it."""
        self._derived[key] = value
        return value


def carried_by_id(ids: np.ndarray, values: np.ndarray, new_ids: np.ndarray) -> np.ndarray:
    """The ``values`` of the rows ``ids`` (ascending) carried over to the rows ``new_ids``
    (:meth:`.transcription.Transcription.row_ids`), 0 for a row that is new: the warm starts of the
    SQP's QPs, of IPOPT's rounds and of the MPC's ticks."""
    out = np.zeros(np.shape(new_ids))
    if ids.size == 0 or out.size == 0:
        return out
    pos = np.clip(np.searchsorted(ids, new_ids), 0, ids.size - 1)
    hit = ids[pos] == new_ids
    out[hit] = values[pos[hit]]
    return out


def known_ids(ids: np.ndarray, new_ids: np.ndarray) -> np.ndarray:
    """(len(new_ids),) bool: which of the rows ``new_ids`` are among ``ids`` (ascending).
    ``np.isin``'s result, by a binary search in the sorted ids (``np.isin`` hashes both
    arrays: 17 ms on a QP of 24k rows, where a screen's QP takes 10-50 ms)."""
    if ids.size == 0:
        return np.zeros(np.shape(new_ids), bool)
    pos = np.clip(np.searchsorted(ids, new_ids), 0, ids.size - 1)
    return ids[pos] == new_ids


def ccs_sparsity(nrow: int, ncol: int, rows: np.ndarray, cols: np.ndarray):
    """CCS sparsity of unique (row, col) pairs and the permutation into its nonzeros."""
    order = np.lexsort((rows, cols))
    colind = np.searchsorted(cols[order], np.arange(ncol + 1))
    sp = ca.Sparsity(nrow, ncol, colind.astype(np.int64).tolist(),
                     rows[order].astype(np.int64).tolist())
    return sp, order
