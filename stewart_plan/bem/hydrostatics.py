"""The hydrostatics of a floating hull (SI), as :func:`stewart_plan.bem.solve` gets them
from capytaine, and their ``rao.json`` / cache form."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Hydrostatics:
    """Hydrostatics of a hull at its waterline, SI.

    ``displaced_volume_m3`` m³ and ``displacement_kg`` kg; ``centre_of_buoyancy_m``
    (x, y, z) m and ``waterplane_centre_m`` (x, y) m in the vessel frame;
    ``waterplane_area_m2`` and ``wetted_area_m2`` m²; the metacentric radii ``BM_*`` and
    heights ``GM_*`` m (GM = KB + BM - KG, from the vessel file's centre of gravity);
    the stiffness terms ``C33_N_m`` N/m, ``C44_N_m_rad`` and ``C55_N_m_rad`` N m/rad,
    ``C35_N_rad`` N/rad (about the centre of gravity); ``water_density_kg_m3`` and
    ``g_m_s2`` the constants they are for.
    """

    displaced_volume_m3: float
    displacement_kg: float
    centre_of_buoyancy_m: tuple[float, float, float]
    waterplane_area_m2: float
    waterplane_centre_m: tuple[float, float]
    BM_transverse_m: float
    BM_longitudinal_m: float
    GM_transverse_m: float
    GM_longitudinal_m: float
    wetted_area_m2: float
    C33_N_m: float
    C44_N_m_rad: float
    C55_N_m_rad: float
    C35_N_rad: float
    water_density_kg_m3: float
    g_m_s2: float

    def to_dict(self) -> dict:
        """The ``rao.json`` ``hydrostatics`` object (the stiffness terms under
        ``stiffness``)."""
        return {
            "displaced_volume_m3": self.displaced_volume_m3,
            "displacement_kg": self.displacement_kg,
            "centre_of_buoyancy_m": list(self.centre_of_buoyancy_m),
            "waterplane_area_m2": self.waterplane_area_m2,
            "waterplane_centre_m": list(self.waterplane_centre_m),
            "BM_transverse_m": self.BM_transverse_m,
            "BM_longitudinal_m": self.BM_longitudinal_m,
            "GM_transverse_m": self.GM_transverse_m,
            "GM_longitudinal_m": self.GM_longitudinal_m,
            "wetted_area_m2": self.wetted_area_m2,
            "stiffness": {"C33_N_m": self.C33_N_m, "C44_N_m_rad": self.C44_N_m_rad,
                          "C55_N_m_rad": self.C55_N_m_rad, "C35_N_rad": self.C35_N_rad},
            "water_density_kg_m3": self.water_density_kg_m3,
            "g_m_s2": self.g_m_s2,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Hydrostatics":
        """The inverse of :meth:`to_dict` (a KeyError names a missing key)."""
        flat = {k: v for k, v in d.items() if k != "stiffness"} | d["stiffness"]
        flat["centre_of_buoyancy_m"] = tuple(map(float, flat["centre_of_buoyancy_m"]))
        flat["waterplane_centre_m"] = tuple(map(float, flat["waterplane_centre_m"]))
        return cls(**{k: (flat[k] if isinstance(flat[k], tuple) else float(flat[k]))
                      for k in cls.__dataclass_fields__})
