"""MRU telegrams: an encoder and a parser for each format ``serve`` reads.

Every format is turned into one :class:`Reading`: the pose of the MRU's point in the
base's conventions (x forward, y to port, z up; ``R_B = Rz Ry Rx``, docs/design.md §1),
SI units, with the DOFs the format does not carry at zero, plus the absolute heading
when the format has one (the caller turns it into a relative ``rz``,
:class:`HeadingReference`).

=========  ==========================================================================
format     what it is, as published
=========  ==========================================================================
csv        ``t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg`` (this package's own datagram)
psxn23     NMEA 0183 ``$PSXN,23,roll,pitch,heading,heave*hh`` (Kongsberg Seatex):
           roll deg positive port up, pitch deg positive bow up, heading deg true
           (clockwise from north), heave m positive *down*; ``hh`` the XOR of the
           characters between ``$`` and ``*``, two hex digits (required here)
em3000     Kongsberg EM Attitude 3000, 10 bytes: sync/status (00h, or 90h..AFh), sync
           90h, then roll, pitch, heave, heading, each 16 bits, least significant byte
           first; roll and pitch 0.01 deg two's complement (port up, bow up, within
           +-179.99), heave 0.01 m two's complement positive *up* (within +-9.99),
           heading 0.01 deg unsigned, clockwise (0..359.99); status 9Ah..AFh flags the
           data non-valid
tss1       TSS1 ASCII, 27 characters ``:XXAAAA MHHHHQMRRRR MPPPP<CR><LF>``: XX horizontal
           acceleration (hex, unsigned, 3.83 cm/s² per bit), AAAA vertical acceleration
           (hex, two's complement, 0.0625 cm/s² per bit), M a sign (space or ``-``),
           HHHH heave in cm positive up, Q a status flag (``UuGgHhFf``), RRRR roll and
           PPPP pitch in 0.01 deg (port up, bow up); the roll is the TSS one, measured
           from the horizontal plane: ``sin(roll) = sin(rx) cos(ry)``
=========  ==========================================================================

The signs map onto the base's pose exactly (not to first order): from the MRU's
x forward, y starboard, z down frame to ours is a half turn about x, so ``rx = roll``,
``ry = -pitch``, ``rz = -heading`` (relative), ``z = heave`` (up) or ``-heave`` (down).
Only ``csv`` carries x, y and a time; ``tss1`` carries no heading (rz = 0).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from functools import reduce

import numpy as np

from ..geometry import DEG
from ..keys import MRU_FORMATS

__all__ = ["FORMATS", "RESOLUTION", "CARRIED", "Reading", "TelegramError", "parse",
           "encode", "HeadingReference", "nmea_checksum", "csv_values"]

#: the telegram formats ``serve`` reads (``[controller] mru_format``)
FORMATS = MRU_FORMATS
#: the DOFs (x, y, z, rx, ry, rz) each format carries
CARRIED = {"csv": (True,) * 6,
           "psxn23": (False, False, True, True, True, True),
           "em3000": (False, False, True, True, True, True),
           "tss1": (False, False, True, True, True, False)}
#: one step of each DOF on the wire, SI (m, rad); 0: full precision (csv) or not carried
RESOLUTION = {"csv": np.zeros(6),
              "psxn23": np.array([0, 0, 0.01, 0.01 * DEG, 0.01 * DEG, 0.01 * DEG]),
              "em3000": np.array([0, 0, 0.01, 0.01 * DEG, 0.01 * DEG, 0.01 * DEG]),
              "tss1": np.array([0, 0, 0.01, 0.01 * DEG, 0.01 * DEG, 0.0])}

_TSS_STATUS = "UuGgHhFf"
_TSS_H_ACC = 0.0383          # m/s² per bit, horizontal acceleration
_TSS_V_ACC = 0.000625        # m/s² per bit, vertical acceleration
_EM_SYNC2 = 0x90
_HEX = "0123456789abcdefABCDEF"
#: an NMEA numeric field: optional sign, digits, optional decimals
_NMEA_NUMBER = re.compile(r"[+-]?[0-9]+(\.[0-9]*)?")
#: largest |heave| of a psxn23 telegram taken, m (the format sets none)
PSXN_MAX_HEAVE_M = 100.0


class TelegramError(ValueError):
    """A telegram that is not applied; ``verdict`` says why: ``"malformed"`` (syntax,
    sync or length), ``"bad_checksum"``, ``"implausible"`` (a value outside the
    format's range) or ``"sensor_invalid"`` (the sensor flags its data non-valid)."""

    def __init__(self, verdict: str, why: str):
        super().__init__(why)
        self.verdict = verdict


@dataclass(frozen=True)
class Reading:
    """One telegram's content. ``t``: the MRU's time, s (None: the format has none);
    ``pose``: (6,) the MRU point's pose, m and rad, ``rz`` relative (csv) or 0;
    ``heading``: absolute heading, rad clockwise from north in [0, 2 pi) (None: none
    carried); ``extra``: other fields (accelerations in m/s², status)."""

    t: float | None
    pose: np.ndarray
    heading: float | None = None
    extra: dict = field(default_factory=dict)


def nmea_checksum(body: bytes) -> int:
    """XOR of the bytes of an NMEA sentence between ``$`` and ``*``."""
    return reduce(lambda a, b: a ^ b, body, 0)


def _wrap360(deg: float) -> float:
    d = math.fmod(deg, 360.0)
    return d + 360.0 if d < 0 else d


# --------------------------------------------------------------------------- parsers

def csv_values(data: bytes) -> np.ndarray | None:
    """A csv datagram -> its seven numbers (t_s, x_m, y_m, z_m, rx_deg, ry_deg, rz_deg),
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


def _parse_csv(data: bytes) -> Reading:
    v = csv_values(data)
    if v is None:
        raise TelegramError("malformed", "not seven finite numbers")
    return Reading(float(v[0]), np.concatenate([v[1:4], v[4:7] * DEG]))


def _parse_psxn23(data: bytes) -> Reading:
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise TelegramError("malformed", "not ASCII") from None
    text = text.rstrip("\r\n")
    if not text.startswith("$") or text.count("*") != 1:
        raise TelegramError("malformed", "not an NMEA sentence with a checksum")
    body, cs = text[1:].split("*")
    if len(cs) != 2 or any(ch not in _HEX for ch in cs):
        raise TelegramError("malformed", "the checksum is not two hex digits")
    if int(cs, 16) != nmea_checksum(body.encode("ascii")):
        raise TelegramError("bad_checksum", "the checksum does not match")
    f = body.split(",")
    if len(f) != 6 or f[0] != "PSXN" or f[1] != "23":
        raise TelegramError("malformed", "not $PSXN,23 with four fields")
    if not all(_NMEA_NUMBER.fullmatch(x) for x in f[2:]):
        raise TelegramError("malformed", "a field is not a decimal number")
    roll, pitch, heading, heave = (float(x) for x in f[2:])
    if abs(roll) > 180 or abs(pitch) > 180 or not 0 <= heading < 360 \
            or abs(heave) > PSXN_MAX_HEAVE_M:
        raise TelegramError("implausible", "a value outside the format's range")
    return Reading(None, np.array([0.0, 0.0, -heave, roll * DEG, -pitch * DEG, 0.0]),
                   heading * DEG)


def _parse_em3000(data: bytes) -> Reading:
    if len(data) != 10 or data[1] != _EM_SYNC2 or not (data[0] == 0 or
                                                        0x90 <= data[0] <= 0xAF):
        raise TelegramError("malformed", "not 10 bytes with the EM3000 sync bytes")
    status = data[0]
    if status >= 0x9A:
        raise TelegramError("sensor_invalid", f"sensor status {status:02X}h: non-valid data")
    roll, pitch, heave = (int.from_bytes(data[i:i + 2], "little", signed=True)
                          for i in (2, 4, 6))
    heading = int.from_bytes(data[8:10], "little", signed=False)
    if abs(roll) > 17999 or abs(pitch) > 17999 or abs(heave) > 999 or heading > 35999:
        raise TelegramError("implausible", "a value outside the format's valid range")
    return Reading(None, np.array([0.0, 0.0, heave * 0.01, roll * 0.01 * DEG,
                                   -pitch * 0.01 * DEG, 0.0]),
                   heading * 0.01 * DEG, {"status": status})


def _signed_digits(sign: str, digits: str) -> int:
    if sign not in " -" or len(digits) != 4 or not digits.isdigit():
        raise TelegramError("malformed", "a sign and four digits expected")
    return -int(digits) if sign == "-" else int(digits)


def _parse_tss1(data: bytes) -> Reading:
    try:
        s = data.decode("ascii")
    except UnicodeDecodeError:
        raise TelegramError("malformed", "not ASCII") from None
    if len(s) != 27 or s[0] != ":" or s[7] != " " or s[19] != " " or s[25:] != "\r\n":
        raise TelegramError("malformed", "not 27 characters in the TSS1 layout")
    if not all(ch in _HEX for ch in s[1:7]):
        raise TelegramError("malformed", "the accelerations are not hex")
    h_acc = int(s[1:3], 16)
    v_raw = int(s[3:7], 16)
    v_acc = v_raw - 0x10000 if v_raw >= 0x8000 else v_raw
    heave = _signed_digits(s[8], s[9:13])
    status = s[13]
    if status not in _TSS_STATUS:
        raise TelegramError("malformed", f"status flag {status!r} is not one of {_TSS_STATUS}")
    roll = _signed_digits(s[14], s[15:19])
    pitch = _signed_digits(s[20], s[21:25])
    if abs(roll) > 9000 or abs(pitch) > 9000:
        raise TelegramError("implausible", "an angle beyond 90 deg")
    ry = -pitch * 0.01 * DEG
    s_rx = math.sin(roll * 0.01 * DEG) / math.cos(ry)
    if abs(s_rx) > 1.0:
        raise TelegramError("implausible", "roll and pitch of no attitude")
    return Reading(None, np.array([0.0, 0.0, heave * 0.01, math.asin(s_rx), ry, 0.0]),
                   None, {"status": status, "horizontal_acc": h_acc * _TSS_H_ACC,
                          "vertical_acc": v_acc * _TSS_V_ACC})


_PARSERS = {"csv": _parse_csv, "psxn23": _parse_psxn23, "em3000": _parse_em3000,
            "tss1": _parse_tss1}


def parse(fmt: str, data: bytes) -> Reading:
    """One telegram of format ``fmt`` -> its :class:`Reading`; :class:`TelegramError`
    when it is not to be applied."""
    return _PARSERS[fmt](data)


# --------------------------------------------------------------------------- encoders

def _clamp_round(x: float, lim: int) -> int:
    return max(-lim, min(lim, int(round(x))))


def _sign_digits(v: int) -> str:
    return ("-" if v < 0 else " ") + f"{abs(v):04d}"


def encode(fmt: str, pose, *, t: float = 0.0, heading_ref: float = 0.0,
           status: int | str | None = None, acc: tuple[float, float] = (0.0, 0.0)) -> bytes:
    """The telegram of format ``fmt`` an MRU sends for ``pose`` (6,) (m, rad, in the
    base's conventions) at time ``t`` (s; csv only).  ``heading_ref`` (rad): the true
    heading of ``rz = 0`` (psxn23, em3000: heading = heading_ref - rz); ``status``: the
    EM3000 status byte (default 90h) or the TSS1 flag (default ``F``); ``acc``: TSS1
    horizontal and vertical accelerations, m/s².  em3000 and tss1 clip a value beyond
    its field's range to it (as a sensor saturates); psxn23 writes two decimals, as
    Seapath units do."""
    q = np.asarray(pose, float)
    rx, ry, rz = (float(a) / DEG for a in q[3:6])
    heading = _wrap360(heading_ref / DEG - rz)
    if fmt == "csv":
        return ",".join(repr(float(v)) for v in
                        [t, *q[0:3], rx, ry, rz]).encode("ascii")
    if fmt == "psxn23":
        heading = 0.0 if round(heading, 2) >= 360.0 else heading
        body = f"PSXN,23,{rx:.2f},{-ry:.2f},{heading:.2f},{-q[2]:.2f}".encode("ascii")
        return b"$" + body + f"*{nmea_checksum(body):02X}\r\n".encode("ascii")
    if fmt == "em3000":
        st = 0x90 if status is None else int(status)
        words = [_clamp_round(rx * 100, 17999), _clamp_round(-ry * 100, 17999),
                 _clamp_round(q[2] * 100, 999)]
        hd = int(round(heading * 100)) % 36000
        return (bytes([st, _EM_SYNC2]) + b"".join(w.to_bytes(2, "little", signed=True)
                                                   for w in words)
                + hd.to_bytes(2, "little", signed=False))
    if fmt == "tss1":
        roll_tss = math.asin(max(-1.0, min(1.0, math.sin(q[3]) * math.cos(q[4])))) / DEG
        h = max(0, min(255, int(round(acc[0] / _TSS_H_ACC))))
        v = _clamp_round(acc[1] / _TSS_V_ACC, 32767) & 0xFFFF
        flag = "F" if status is None else str(status)
        s = (f":{h:02X}{v:04X} {_sign_digits(_clamp_round(q[2] * 100, 9999))}{flag}"
             f"{_sign_digits(_clamp_round(roll_tss * 100, 9000))} "
             f"{_sign_digits(_clamp_round(-ry * 100, 9000))}\r\n")
        return s.encode("ascii")
    raise ValueError(f"unknown MRU format {fmt!r}")


class HeadingReference:
    """An absolute, clockwise heading -> the relative rz of the base (counter-clockwise
    seen from above, z up): ``rz = -(heading - reference)``, wrapped to (-pi, pi].

    ``reference``: the true heading (rad) of rz = 0; None: the first heading converted.
    """

    def __init__(self, reference: float | None = None):
        self.reference = reference

    def rz(self, heading: float) -> float:
        if self.reference is None:
            self.reference = float(heading)
        rz = -math.remainder(heading - self.reference, 2 * math.pi)   # [-pi, pi]
        return math.pi if rz == -math.pi else rz
