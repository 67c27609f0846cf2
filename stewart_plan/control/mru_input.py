"""MRU datagrams on the wire: what ``stewart-plan serve`` takes, and its MRU clock.

A datagram is ASCII ``t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg`` (the base pose in {abs}),
taken or rejected as a whole.  :meth:`MruClock.admit` gives each one a verdict:

* ``"malformed"``: not seven finite numbers;
* ``"implausible"``: seven numbers no MRU sends: a position beyond
  :data:`MAX_POSITION_M`, an angle beyond :data:`MAX_ANGLE_DEG`, a time beyond
  :data:`MAX_TIME_S`, or a time more than :data:`CLOCK_WINDOW_S` ahead of the MRU clock;
* ``"duplicated"``, ``"out_of_order"``: a time equal to, or before, the newest sample
  taken (the watermark);
* ``"late"``: more than ``timeout_s`` behind the MRU clock on arrival;
* ``"ok"``: taken.

Only a taken sample moves the watermark and the clock, so that one bad datagram (a far
future time, say) cannot lock out the good ones after it.  The MRU clock is local
time plus an offset: the largest ``t - arrival + latency`` seen (the smallest network
delay), let down by :data:`DRIFT_S` at each sample taken so that it follows a clock
that drifts.  The first sample sets it.  When :data:`RELOCK_SAMPLES` samples in a row
(none taken between) are off the clock by more than :data:`CLOCK_WINDOW_S` and agree
with one another (increasing times, offsets within the window of each other), the
MRU's own clock has stepped (a restart, a clock set): the last of them is taken with
the verdict ``"ok"`` and ``relocked`` set, the clock and the watermark start again from
it, and the caller drops the history measured on the old clock.
"""
from __future__ import annotations

import math

import numpy as np

from ..geometry import DEG

__all__ = ["parse_sample", "MruClock", "MAX_POSITION_M", "MAX_ANGLE_DEG", "MAX_TIME_S",
           "CLOCK_WINDOW_S", "RELOCK_SAMPLES", "DRIFT_S"]

#: largest |x|, |y|, |z| of a base pose an MRU can report, m
MAX_POSITION_M = 1000.0
#: largest |rx|, |ry|, |rz|, deg (a full turn either way: every wrapping convention)
MAX_ANGLE_DEG = 360.0
#: largest |t| of a sample, s (three centuries: a clock in seconds since 1970 fits)
MAX_TIME_S = 1e10
#: a sample more than this ahead of the MRU clock is implausible; samples off the clock
#: by more than this (either way) count towards a re-lock, s
CLOCK_WINDOW_S = 1.0
#: samples in a row, off the clock and agreeing with one another, that re-lock it
RELOCK_SAMPLES = 5
#: how far the clock's offset is let down at each sample taken, s
DRIFT_S = 1e-3

_TO_SI = np.array([1.0, 1.0, 1.0, DEG, DEG, DEG])
_LIMITS = np.array([MAX_TIME_S] + [MAX_POSITION_M] * 3 + [MAX_ANGLE_DEG] * 3)


def parse_values(data: bytes) -> np.ndarray | None:
    """One datagram -> its seven numbers (t_s, x_m, y_m, z_m, rx_deg, ry_deg, rz_deg),
    or None when it is not seven finite ASCII numbers."""
    try:
        parts = data.decode("ascii").strip().split(",")
        if len(parts) != 7:
            return None
        v = np.array([float(x) for x in parts])
    except (UnicodeDecodeError, ValueError):
        return None
    if not np.all(np.isfinite(v)):
        return None
    return v


def parse_sample(data: bytes) -> tuple[float, np.ndarray] | None:
    """One MRU datagram -> (t_s, pose (6,) m, rad), or None when malformed or beyond the
    bounds above."""
    v = parse_values(data)
    if v is None or np.any(np.abs(v) > _LIMITS):
        return None
    return float(v[0]), v[1:] * _TO_SI


class MruClock:
    """The verdict on each datagram, the watermark and the MRU clock of a stream.

    ``latency_s``: the MRU's measurement delay; ``timeout_s``: how far behind the clock
    a sample may arrive.  Times are local monotonic seconds (``arrival``) and MRU
    seconds (the sample's ``t``).
    """

    def __init__(self, latency_s: float, timeout_s: float):
        self.latency_s = float(latency_s)
        self.timeout_s = float(timeout_s)
        self.offset: float | None = None     # MRU time + latency - local time, s
        self.last_t = -math.inf              # the watermark: newest time taken, s
        self.relocked = False                # the last "ok" re-locked the clock
        self._off: list[tuple[float, float]] = []   # (t, t - arrival) off the clock

    def now(self, local: float) -> float:
        """The MRU time (plus latency: the time a measurement taken now is for) at the
        local time ``local``; requires a clock (a sample taken)."""
        return local + self.offset

    def admit(self, data: bytes, arrival: float) -> tuple[str, tuple[float, np.ndarray] | None]:
        """(verdict, (t_s, pose (6,) SI) when taken, else None) for one datagram."""
        self.relocked = False
        v = parse_values(data)
        if v is None:
            return "malformed", None
        if np.any(np.abs(v) > _LIMITS):
            return "implausible", None
        t = float(v[0])
        sample = (t, v[1:] * _TO_SI)
        if self.offset is None:
            return self._take(sample, arrival, relock=True)
        ahead = t - (arrival + self.offset - self.latency_s)   # s ahead of the clock
        if abs(ahead) > CLOCK_WINDOW_S and self._off_clock(t, t - arrival):
            # the clock from the run's smallest delay, as for the samples taken
            self.offset = max(o for _, o in self._off) + self.latency_s
            return self._take(sample, arrival, relock=True)
        if ahead > CLOCK_WINDOW_S:
            return "implausible", None
        if t == self.last_t:
            return "duplicated", None
        if t < self.last_t:
            return "out_of_order", None
        if -ahead > self.timeout_s:
            return "late", None
        return self._take(sample, arrival, relock=False)

    def _off_clock(self, t: float, off: float) -> bool:
        """Note a sample off the clock; True when it completes a run that re-locks."""
        run = self._off
        if run and not (t > run[-1][0] and abs(off - run[-1][1]) <= CLOCK_WINDOW_S):
            run.clear()                       # does not agree with the run: a new one
        run.append((t, off))
        return len(run) >= RELOCK_SAMPLES

    def _take(self, sample, arrival: float, relock: bool):
        t = sample[0]
        off = t + self.latency_s - arrival
        if self.offset is None:
            self.offset = off
        elif relock:
            self.relocked = True
        else:
            # the smallest delay seen gives the clock; drift follows slowly
            self.offset = max(off, self.offset - DRIFT_S)
        self.last_t = t
        self._off.clear()
        return "ok", sample
