"""Motions of the lower platform (the base) in {abs}.

A base pose is ``q_B = (x, y, z, roll, pitch, yaw)`` in metres and radians, with
``R_B = Rz(yaw) Ry(pitch) Rx(roll)`` (docs/design.md, "Conventions").  Every motion
here gives, at any times ``t`` (s, shape (N,)), a :class:`Trajectory` holding the pose
(N, 6), its rate d q/dt (N, 6) and its acceleration d² q/dt² (N, 6), and the three
are always mutually consistent.

Kinds of motion (each has ``evaluate(t) -> Trajectory``), one module each:

* :mod:`.trajectory`: the :class:`Trajectory` container, the :class:`BaseMotion`
  interface, :class:`Rest` (the base standing still at an offset pose),
  :class:`RampedIn` (any motion faded in from rest) and :class:`DeckPoint` (the motion
  of a point on deck, lever arm included, from that of the vessel's reference point).
* :mod:`.sines`: :class:`Sines`, a sum of sines per DOF,
  ``q_j(t) = offset_j + sum_c A_c sin(2 pi t / T_c + phi_c)``; analytic derivatives.
* :mod:`.waves`: :class:`SeaState`, an irregular sea: a JONSWAP spectrum
  (:func:`jonswap`) discretised into M components with seeded random phases, times a
  per-DOF response amplitude operator (RAO, from :mod:`.rao`), optionally
  Froude-scaled for model tests (:func:`froude_scale`, :class:`FroudeScaled`).
  Analytic derivatives.
* :mod:`.rao`: the RAOs: :class:`ParametricRAO`, a one-heading table
  :class:`RAOTable` or a multi-heading :class:`HeadingRAOTable` from CSV
  (:func:`load_rao_file`, :func:`builtin_rao_tables`).
* :mod:`.recorded`: :class:`RecordedMotion` (:func:`load_base_csv`), a log smoothed by
  a least-squares quintic B-spline whose knot spacing sets a sharp low-pass cut-off
  (``cutoff_hz``, default 5 Hz); pose, rate and acceleration are the spline and its
  derivatives.
* :mod:`.config`: :func:`base_from_config` builds one of them from a problem file's
  ``[base]`` table; :data:`BASE_KEYS` documents its keys.
"""
from __future__ import annotations

from .config import BASE_KEYS, DEFAULT_DURATION_S, KIND_KEYS, RAO_KEYS, base_from_config
from .recorded import QuinticBSpline, RecordedMotion, load_base_csv, trajectory_from_samples
from .sines import SineComponent, Sines
from .trajectory import (DEFAULT_CUTOFF_HZ, DOF_INDEX, DOFS, BaseMotion, DeckPoint, RampedIn,
                         Rest, Trajectory)
from .rao import (DEFAULT_RAO, G, HeadingRAOTable, ParametricRAO, RAOTable, builtin_rao_tables,
                  load_rao_csv, load_rao_file)
from .waves import FroudeScale, FroudeScaled, SeaState, froude_scale, jonswap

__all__ = [
    "Trajectory", "BaseMotion", "Rest", "SineComponent", "Sines", "jonswap",
    "ParametricRAO", "DEFAULT_RAO", "RAOTable", "load_rao_csv", "FroudeScale",
    "froude_scale", "FroudeScaled", "SeaState", "RecordedMotion", "load_base_csv",
    "base_from_config", "BASE_KEYS", "DOFS", "RampedIn", "DeckPoint", "HeadingRAOTable",
    "load_rao_file", "builtin_rao_tables", "trajectory_from_samples",
    # also used by the package and its tests
    "DOF_INDEX", "DEFAULT_CUTOFF_HZ", "DEFAULT_DURATION_S", "G", "KIND_KEYS", "RAO_KEYS",
    "QuinticBSpline",
]
