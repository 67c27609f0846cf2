"""The payload the upper platform carries: mass, centre of mass and inertia tensor.

A ``[payload]`` table (:data:`stewart_plan.keys.PAYLOAD`) gives them in the upper frame:
``mass_kg``, ``com_m = [x, y, z]`` from the centre of the upper joint plane and
``inertia_kg_m2 = [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]`` about the centre of mass, the last
three being the tensor's own off-diagonal entries::

    I = [[Ixx, Ixy, Ixz],
         [Ixy, Iyy, Iyz],
         [Ixz, Iyz, Izz]]

(not products of inertia of the opposite sign).  :class:`Payload` validates what a rigid
body can have: a mass >= 0, a finite centre of mass within 100 m of the joint plane, an
inertia tensor that is positive semidefinite and whose principal moments each are at
most the sum of the other two (the triangle inequality of a real mass distribution).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from .errors import input_error
from .files import float_array, load_toml, reject_unknown
from .keys import PAYLOAD

#: the largest |com_m| entry accepted, m: beyond it the COM is not the platform's
MAX_COM_M = PAYLOAD["com_m"].range[1]


def inertia_matrix(six) -> np.ndarray:
    """(3, 3) tensor of ``[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]`` (kg m²)."""
    xx, yy, zz, xy, xz, yz = (float(v) for v in six)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


@dataclass(frozen=True, eq=False)
class Payload:
    """A rigid payload fixed to the upper platform (SI, upper frame).

    ``mass_kg`` (kg); ``com_m`` (3,), m from the centre of the upper joint plane;
    ``inertia_kg_m2`` (3, 3), kg m², about the centre of mass.  Arrays are read-only.
    Construction validates (errors name ``source`` and the ``[payload]`` key).
    """

    mass_kg: float = 0.0
    com_m: np.ndarray = None
    inertia_kg_m2: np.ndarray = None
    #: the file it was read from (named by errors), not part of its value
    source: str | None = field(default=None, repr=False)

    def __post_init__(self):
        src = self.source
        key = "[payload] "
        m = self.mass_kg
        if isinstance(m, bool) or not isinstance(m, (int, float, np.floating, np.integer)) \
                or not np.isfinite(m) or m < 0:
            raise input_error(f"expected a mass >= 0 in kg, got {m!r:.40}", src,
                              key=key + "mass_kg")
        com = np.zeros(3) if self.com_m is None else \
            np.array(float_array(self.com_m, key + "com_m", "3 numbers in m", src))
        if com.shape != (3,):
            raise input_error(f"expected [x, y, z] in m, got shape {com.shape}", src,
                              key=key + "com_m")
        if not np.all(np.isfinite(com)) or np.any(np.abs(com) > MAX_COM_M):
            raise input_error(f"the centre of mass {com.tolist()} m is not on the platform "
                              f"(each coordinate within {MAX_COM_M:g} m of the joint plane)",
                              src, key=key + "com_m")
        inertia = np.zeros((3, 3)) if self.inertia_kg_m2 is None else \
            np.array(float_array(self.inertia_kg_m2, key + "inertia_kg_m2",
                                 "a 3x3 tensor in kg m²", src))
        if inertia.shape == (6,):
            inertia = inertia_matrix(inertia)
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise input_error("expected [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] in kg m² (finite)",
                              src, key=key + "inertia_kg_m2")
        scale = max(float(np.max(np.abs(inertia))), 1e-300)
        if np.max(np.abs(inertia - inertia.T)) > 1e-12 * scale:
            raise input_error("the inertia tensor is not symmetric", src,
                              key=key + "inertia_kg_m2")
        inertia = 0.5 * (inertia + inertia.T)
        ev = np.linalg.eigvalsh(inertia)
        tol = 1e-9 * scale
        if ev[0] < -tol:
            raise input_error(f"the inertia tensor is not positive semidefinite (principal "
                              f"moments {', '.join(f'{v:.6g}' for v in ev)} kg m²)", src,
                              key=key + "inertia_kg_m2")
        if ev[2] > ev[0] + ev[1] + tol:
            raise input_error(f"the principal moments {', '.join(f'{v:.6g}' for v in ev)} "
                              "kg m² break the triangle inequality (the largest exceeds the "
                              "sum of the other two: no mass distribution has them)", src,
                              key=key + "inertia_kg_m2")
        com.setflags(write=False)
        inertia.setflags(write=False)
        object.__setattr__(self, "mass_kg", float(m))
        object.__setattr__(self, "com_m", com)
        object.__setattr__(self, "inertia_kg_m2", inertia)

    def __eq__(self, other):
        if not isinstance(other, Payload):
            return NotImplemented
        return (self.mass_kg == other.mass_kg and np.array_equal(self.com_m, other.com_m)
                and np.array_equal(self.inertia_kg_m2, other.inertia_kg_m2))

    __hash__ = None

    @property
    def inertia_six(self) -> tuple[float, ...]:
        """``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)`` of the tensor, kg m²."""
        I = self.inertia_kg_m2
        return (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])

    def to_dict(self) -> dict:
        """The ``[payload]`` keys (as in a file and in report.json)."""
        return {"mass_kg": self.mass_kg, "com_m": [float(v) for v in self.com_m],
                "inertia_kg_m2": [float(v) for v in self.inertia_six]}

    @classmethod
    def from_mapping(cls, table: Mapping, source=None) -> "Payload":
        """From a ``[payload]`` table (keys of :data:`stewart_plan.keys.PAYLOAD`)."""
        if not isinstance(table, Mapping):
            raise input_error("expected a table", source, key="[payload]")
        reject_unknown(table, tuple(PAYLOAD), source, "payload")
        kw = {k.field: k.read(table, source) for k in PAYLOAD.values()}
        return cls(mass_kg=kw["mass_kg"], com_m=np.asarray(kw["com_m"], float),
                   inertia_kg_m2=np.asarray(kw["inertia_kg_m2"], float),
                   source=None if source is None else str(source))

    @classmethod
    def from_toml(cls, path: str | Path) -> "Payload":
        """The ``[payload]`` table of a TOML file (a problem or platform file); no such
        table: no payload (zero mass)."""
        data = load_toml(path)
        return cls.from_mapping(data.get("payload", {}), source=str(path))
