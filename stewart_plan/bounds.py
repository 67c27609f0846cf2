"""The accepted range of every numeric key of the problem and platform files, and caps
on the size of a run.

A typo (``duration_s = 3e9``, ``rate_hz = 1e12``, ``n_components = 10**30``) must be an
error naming the key, not an attempt to allocate terabytes or to run for hours.  Every
number a file gives is checked against :data:`BOUNDS` (the ranges declared with the keys
in :mod:`stewart_plan.keys`) by :meth:`stewart_plan.keys.Key.read` (the loaders need not
repeat it), and :func:`check_run_size` caps the knots and samples a run creates.
``docs/keys.md`` shows each range (``docs/make_key_tables.py``).
Ranges are in the key's own unit and inclusive; they are far wider than any real
platform needs.
"""
from __future__ import annotations

import re

from . import keys as _keys
from .errors import input_error
from .files import check_range

#: (section, key) -> (low, high), in the key's unit: the ranges declared with the keys
#: (:mod:`stewart_plan.keys`).  Section "base.sines" is any [[base.sines]] entry (also
#: [[reference.sines]]), "base.rao" any [base.rao.<dof>].
BOUNDS: dict[tuple[str, str], tuple[float, float]] = _keys.bounds()

#: ranges checked by the loaders themselves (shown in the docs like BOUNDS)
CHECKED_ELSEWHERE: dict[tuple[str, str], str] = {
    (sec, k.name): k.range_doc for sec, keys in _keys.SECTIONS.items()
    for k in keys.values() if k.range is None and k.range_doc}

#: the most knots (duration / dt + 1) a plan may have: ~1 min of planner time
MAX_KNOTS = 200_000
#: the most controller samples a run or `smooth` may create (~1.4 h at 1 kHz, ~2 GB)
MAX_SAMPLES = 5_000_000
#: the most wave-component evaluations (samples x n_components) of a sea state
MAX_WAVE_WORK = 2e9
#: the homing and parking moves add at most this much time, s (a generous estimate, used
#: only for the sample cap before smoothing)
_HOMING_PARKING_S = 60.0


def section_of(section: str | None) -> str:
    """'base.sines #3' -> 'base.sines', 'reference.sines #1' -> 'base.sines',
    'base.rao.z' -> 'base.rao'."""
    s = re.sub(r"\s*#\d+$", "", section or "")
    if s.endswith(".sines"):
        return "base.sines"
    if re.match(r"^\w+\.rao\.\w+$", s):
        return "base.rao"
    return s


def lookup(section: str | None, key: str) -> tuple[float, float] | None:
    """The range of ``key`` in ``section`` (None: not bounded here)."""
    return BOUNDS.get((section_of(section), key))


def describe(section: str, key: str) -> str:
    """The range as docs/keys.md shows it, e.g. ``[0.0001, 1]``; '' when unbounded."""
    b = lookup(section, key)
    if b is None:
        return CHECKED_ELSEWHERE.get((section_of(section), key), "")
    return f"[{b[0]:g}, {b[1]:g}]"


def check(value: float, section: str | None, key: str, source=None, label: str | None = None,
          unit: str = "") -> None:
    """Raise :class:`StewartInputError` naming the key if ``value`` is outside its range."""
    check_range(value, lookup(section, key), source,
                label or (f"[{section}] {key}" if section else key), unit)


def _count(n: float) -> str:
    return f"{n:,.0f}" if n < 1e12 else f"{n:.3g}"


def wave_components(motion) -> int | None:
    """The number of wave components of a (possibly ramped or scaled) sea state."""
    for _ in range(8):
        n = getattr(motion, "n_components", None)
        if n is not None:
            return int(n)
        motion = getattr(motion, "motion", None)
        if motion is None:
            return None
    return None


def check_run_size(duration: float, dt: float | None, rate_hz: float | None, source=None,
                   n_components: int | None = None, key: str = "[base] duration_s") -> None:
    """Cap the knots (``duration / dt``) and controller samples (``duration * rate_hz``,
    plus homing and parking) a run creates; the error names ``key`` and the cap."""
    if dt:
        knots = duration / dt + 1
        if knots > MAX_KNOTS:
            raise input_error(f"{duration:g} s at dt = {dt:g} s makes {_count(knots)} knots, more "
                              f"than the {MAX_KNOTS:,} a plan may have; shorten the horizon or "
                              "raise [planner] dt_s", source, key=key)
    if rate_hz:
        samples = (duration + _HOMING_PARKING_S) * rate_hz
        if samples > MAX_SAMPLES:
            raise input_error(f"{duration:g} s at {rate_hz:g} Hz makes about {_count(samples)} "
                              f"setpoint samples, more than the {MAX_SAMPLES:,} a run may "
                              "create; shorten the horizon or lower the rate", source, key=key)
        if n_components and samples * n_components > MAX_WAVE_WORK:
            raise input_error(f"{n_components} wave components over {_count(samples)} samples is "
                              f"more than {MAX_WAVE_WORK:.0e} evaluations; use fewer "
                              "components or a shorter horizon", source,
                              key="[base] n_components")
