"""MRU datagrams on the wire: what ``stewart-plan serve`` takes, its MRU clock, and the
MRU's lever arm.

A datagram is one telegram of ``[controller] mru_format`` (:mod:`.telegrams`): csv,
ASCII ``t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg`` (the base pose in {abs}), or an MRU's
own $PSXN,23, EM Attitude 3000 or TSS1 telegram, which carry no time: those are
stamped at their arrival (the kernel's stamp where it gives one,
:func:`stamp_arrivals`) minus ``latency_s``.  Each is taken or rejected as a whole.
:class:`MruInput` parses it (verdicts ``"malformed"``, ``"bad_checksum"``,
``"sensor_invalid"``, ``"implausible"`` from the format), turns an absolute heading
into a relative rz, and :meth:`MruClock.admit_sample` gives the sample its verdict;
a sample taken is carried from the MRU's point (``mru_position_m``) to the base's
origin as a rigid body (:func:`base_from_mru`).  The clock's verdicts (for csv
through :meth:`MruClock.admit`):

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
import platform
import socket
import struct
import sys
import time

import numpy as np

from ..geometry import DEG
from ..rotations import rot_lower_np
from .telegrams import HeadingReference, TelegramError, csv_values, encode, parse

__all__ = ["parse_sample", "parse_values", "MruClock", "MruInput", "mru_from_base",
           "base_from_mru", "mru_readings", "stamp_arrivals", "receive", "Arrivals",
           "wall_offset", "MAX_POSITION_M", "MAX_ANGLE_DEG", "MAX_TIME_S",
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
_LIMITS_SI = _LIMITS[1:] * _TO_SI

#: one csv datagram -> its seven numbers, or None (:func:`.telegrams.csv_values`)
parse_values = csv_values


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
        """(verdict, (t_s, pose (6,) SI) when taken, else None) for one csv datagram."""
        self.relocked = False
        v = parse_values(data)
        if v is None:
            return "malformed", None
        return self.admit_sample(float(v[0]), v[1:] * _TO_SI, arrival)

    def admit_sample(self, t: float, pose: np.ndarray, arrival: float
                     ) -> tuple[str, tuple[float, np.ndarray] | None]:
        """(verdict, (t, pose) when taken, else None) for one parsed sample: MRU time
        ``t`` (s), ``pose`` (6,) SI, arrived at local time ``arrival``."""
        self.relocked = False
        if abs(t) > MAX_TIME_S or np.any(np.abs(pose) > _LIMITS_SI):
            return "implausible", None
        sample = (t, pose)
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


# --------------------------------------------------------------------------- the lever arm

def mru_from_base(pose: np.ndarray, position) -> np.ndarray:
    """The pose an MRU at ``position`` (3,) (m, in the base frame, from the base's
    origin) reports for the base pose ``pose`` (..., 6) (m, rad): the same orientation,
    origin ``p_B + (R_B - I) r``, so that it reads the base's own position when the base
    is level (docs/design.md §1, as ``[base] platform_position_m``)."""
    return _carry(pose, position, +1.0)


def base_from_mru(pose: np.ndarray, position) -> np.ndarray:
    """The base pose (..., 6) from the pose ``pose`` (..., 6) reported by an MRU at
    ``position`` (3,) (m, base frame): the inverse of :func:`mru_from_base`, exact
    (both share the orientation): ``p_B = p_M - (R_B - I) r``."""
    return _carry(pose, position, -1.0)


def _carry(pose, position, sign: float) -> np.ndarray:
    q = np.array(pose, float)
    r = np.asarray(position, float)
    if not np.any(r):
        return q
    R = rot_lower_np(q[..., 3:6])
    q[..., 0:3] += sign * (R @ r - r)
    return q


# --------------------------------------------------------------------------- one stream

class MruInput:
    """One MRU stream on the wire: each telegram of format ``fmt``
    (:mod:`.telegrams`) parsed, stamped, judged by the :class:`MruClock` and carried
    from the MRU's point ``position`` (m, base frame) to the base's origin.

    A telegram without a time (every format but csv) is stamped at its arrival minus
    ``latency_s``.  An absolute heading becomes a relative rz against ``heading_ref``
    (rad, clockwise from north), or against the first heading taken when None.  Verdicts
    are those of :class:`MruClock` plus the parser's (``"malformed"``,
    ``"bad_checksum"``, ``"implausible"``, ``"sensor_invalid"``).
    """

    def __init__(self, fmt: str, latency_s: float, timeout_s: float,
                 position=(0.0, 0.0, 0.0), heading_ref: float | None = None):
        self.fmt = fmt
        self.clock = MruClock(latency_s, timeout_s)
        self.position = np.asarray(position, float)
        self.heading = HeadingReference(heading_ref)

    @property
    def offset(self) -> float | None:
        return self.clock.offset

    @property
    def relocked(self) -> bool:
        return self.clock.relocked

    def now(self, local: float) -> float:
        """:meth:`MruClock.now`."""
        return self.clock.now(local)

    def admit(self, data: bytes, arrival: float) -> tuple[str, tuple[float, np.ndarray] | None]:
        """(verdict, (t_s, base pose (6,) SI) when taken, else None) for one telegram
        arrived at local time ``arrival``."""
        self.clock.relocked = False
        try:
            reading = parse(self.fmt, data)
        except TelegramError as exc:
            return exc.verdict, None
        pose = reading.pose.copy()
        ref = self.heading.reference
        if reading.heading is not None:
            pose[5] = self.heading.rz(reading.heading)
        t = reading.t if reading.t is not None else arrival - self.clock.latency_s
        verdict, sample = self.clock.admit_sample(t, pose, arrival)
        if sample is None:
            self.heading.reference = ref         # only a heading taken sets it
            return verdict, None
        return verdict, (t, base_from_mru(pose, self.position))

    def log_text(self, data: bytes) -> str:
        """The telegram as serve_log.csv shows it: text, or hex for the binary format."""
        if self.fmt == "em3000":
            return data[:64].hex()
        return data[:200].decode("ascii", "replace").strip().replace("\n", " ") \
            .replace("\r", " ").replace('"', "'")


def mru_readings(controller, pose: np.ndarray) -> np.ndarray:
    """What the controller takes from a simulated MRU: the poses ``pose`` (N, 6) of the
    MRU's point (m, rad), each sent as a telegram of ``controller.mru_format`` and parsed
    back (its resolution, its missing DOFs at zero, its heading relative), then carried
    to the base (``mru_position_m``).  csv carries full precision: the poses go as they
    are.  The true heading of rz = 0 is ``mru_heading_ref`` (0, north, when None)."""
    fmt = controller.mru_format
    q = np.array(pose, float)
    if fmt != "csv":
        ref = controller.mru_heading_ref
        enc_ref = 0.0 if ref is None else ref
        heading = HeadingReference(ref)
        out = np.empty_like(q)
        for i in range(q.shape[0]):
            r = parse(fmt, encode(fmt, q[i], heading_ref=enc_ref))
            out[i] = r.pose
            if r.heading is not None:
                out[i, 5] = heading.rz(r.heading)
        q = out
    return base_from_mru(q, controller.mru_position_m)


# --------------------------------------------------------------------------- arrival times

# SO_TIMESTAMPNS of Linux's generic socket ABI (Python does not name it); the
# architectures listed use that ABI
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
_GENERIC_ABI = ("x86_64", "aarch64", "i386", "i686", "armv7l", "armv6l", "riscv64",
                "ppc64le", "s390x")


def stamp_arrivals(sock: socket.socket) -> bool:
    """Ask the kernel to stamp each datagram's arrival (Linux); True when it does.  A
    telegram without a time is for the moment it arrived, not the (up to one tick)
    later moment the loop reads it."""
    if not (sys.platform.startswith("linux") and platform.machine() in _GENERIC_ABI):
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    return True


#: a change of the wall clock against the monotonic one beyond this (s) between two reads
#: is a stepped wall clock (NTP's slew moves it by at most 0.5 ms per second)
WALL_STEP_S = 0.01


def wall_offset() -> float:
    """The wall clock less the monotonic clock now, s: constant but for steps and slews."""
    return time.time() - time.monotonic()


def receive(sock: socket.socket, stamped: bool, offset: float | None = None
            ) -> tuple[bytes, float]:
    """One datagram and its arrival on :func:`time.monotonic`'s clock: the kernel's stamp
    when ``stamped`` (:func:`stamp_arrivals`) and it has one, else now.  Raises what
    ``recvfrom`` raises (BlockingIOError when none is waiting).

    The kernel stamps on the wall clock.  ``offset``, :func:`wall_offset` at the last read
    (or when the socket was opened), tells a stepped wall clock from a datagram that
    waited long in the socket (one sent while the reader was still setting up): with it,
    a stamp of any age is taken unless the wall clock moved by more than
    :data:`WALL_STEP_S` against the monotonic one since; without it, a stamp over 1 s old
    is taken for a step and the datagram is for now.  :class:`Arrivals` keeps ``offset``."""
    if not stamped:
        data, _ = sock.recvfrom(4096)
        return data, time.monotonic()
    data, anc, _, _ = sock.recvmsg(4096, socket.CMSG_SPACE(16))
    now = time.monotonic()
    wall = time.time()
    for level, kind, raw in anc:
        if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(raw) >= 16:
            sec, nsec = struct.unpack("qq", raw[:16])
            waited = wall - (sec + nsec * 1e-9)
            if offset is not None:
                steady = abs((wall - now) - offset) <= WALL_STEP_S
                if steady and 0.0 <= waited <= now:
                    return data, now - waited
            elif 0.0 <= waited < 1.0:          # else a stepped wall clock: use now
                return data, now - waited
    return data, now


class Arrivals:
    """The datagrams of one socket with their arrival times (:func:`receive`), the wall
    clock's offset kept from read to read, so that a datagram held in the socket through
    the reader's set-up keeps the time it came."""

    def __init__(self, sock: socket.socket):
        self.sock = sock
        self.stamped = stamp_arrivals(sock)
        self._offset = wall_offset()

    def receive(self) -> tuple[bytes, float]:
        """The next datagram and its arrival (monotonic s); BlockingIOError when none."""
        try:
            return receive(self.sock, self.stamped, self._offset)
        finally:
            self._offset = wall_offset()
