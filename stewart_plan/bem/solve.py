"""6-DOF response amplitude operators of a vessel from capytaine (linear potential flow).

Steps (:func:`compute_raos`):

1. **Mesh** (:func:`build_body`): a box is meshed below the waterline with panels of
   ``panel_size_m``, with its two planes of symmetry; a mesh file is read by capytaine
   and clipped at z = 0.  Either way a lid on the waterplane removes the irregular
   frequencies.  The six rigid-body DOFs rotate about the centre of gravity.
2. **BEM** (:func:`solve_hydrodynamics`): capytaine's radiation problems (added mass
   A(omega) and radiation damping B(omega), (K, 6, 6)) and diffraction problems (with
   the Froude-Krylov force, the excitation F(omega, beta), (K, H, 6)), on every core
   (joblib processes, one thread each) with a tqdm bar, and the hydrostatic stiffness
   C (6, 6).  At a forward speed U (``[rao] forward_speed_m_s``) every (omega, beta) is
   solved at its encounter frequency omega_e (:mod:`.forward`), so A and B are
   (K, H, 6, 6).  The result is cached by the hull's fingerprint
   (:meth:`Vessel.fingerprint`) in ``$STEWART_PLAN_CACHE/bem`` (default
   ``~/.cache/stewart_plan/bem``), so a rerun, or a change of mass properties or roll
   damping only, solves nothing.
3. **Equation of motion** (:func:`response`): for each omega and heading,
   ``[-omega² (M + A) - i omega (B + B_roll) + C] X = F`` (capytaine's time factor
   exp(-i omega t)), with M the rigid-body mass matrix about the centre of gravity
   (diag(m, m, m, m kxx², m kyy², m kzz²), products of inertia neglected) and B_roll
   the additional roll damping 2 zeta sqrt(C44 (I44 + A44(omega_roll))).
   The RAO is returned in stewart_plan's convention (time factor exp(+i omega t),
   as :class:`stewart_plan.motion.SeaState`), i.e. the complex conjugate of X: a wave
   eta(t) = a cos(omega t + eps) at the vessel frame's origin gives
   q_j(t) = a |H_j| cos(omega t + eps + arg H_j).
   At forward speed it is solved at |omega_e| with A, B of that pair, the RAO defined by
   the elevation the moving vessel meets (eta = a cos(omega_e t + eps) at its origin,
   omega_e signed): H is the conjugate of capytaine's X where omega_e > 0 and X itself
   where the vessel overtakes the wave; a sea state at that speed takes H as it is.

capytaine is imported only here, when a solve is needed (``pip install -e ".[bem]"``).
"""
from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import input_error
from .hydrostatics import Hydrostatics
from .vessel import G, MASS_TOLERANCE, Vessel

DOFS = ("x", "y", "z", "rx", "ry", "rz")
CAPY_DOFS = ("Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw")
#: sign of each DOF under the mirror y -> -y (port <-> starboard)
MIRROR_SIGN = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])

__all__ = ["Hydrodynamics", "Hydrostatics", "RAOResult", "NaturalPeriods", "build_body",
           "solve_hydrodynamics", "response", "compute_raos", "natural_period",
           "file_degrees", "bem_cache_dir", "require_capytaine"]


def require_capytaine():
    """Import capytaine, or raise a one-line input error saying how to install it."""
    try:
        import capytaine
    except ImportError:
        raise input_error('the BEM solver capytaine is not installed; install it with '
                          'pip install -e ".[bem]" (or pip install capytaine joblib)') from None
    logging.getLogger("capytaine").setLevel(logging.ERROR)
    return capytaine


def bem_cache_dir() -> Path:
    """Folder of cached BEM solutions: ``$STEWART_PLAN_CACHE/bem`` or ``~/.cache/stewart_plan/bem``."""
    root = os.environ.get("STEWART_PLAN_CACHE")
    if root:
        return Path(root) / "bem"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return Path(xdg or Path.home() / ".cache") / "stewart_plan" / "bem"


# --------------------------------------------------------------------------- data

@dataclass(frozen=True, eq=False)
class Hydrodynamics:
    """Solved BEM coefficients of one hull (capytaine's convention, exp(-i omega t)).

    ``omega`` (K,) rad/s increasing; ``headings_rad`` (H,) rad; ``added_mass`` and
    ``damping`` (K, 6, 6) in kg, kg m, kg m² (and per s for damping), indexed
    [k, influenced, radiating]; ``excitation`` (K, H, 6) complex N/m and N m/m of wave
    amplitude (diffraction + Froude-Krylov); ``stiffness`` (6, 6) N/m, N, N m (rotation
    centre: the centre of gravity); ``hydrostatics`` the :class:`.Hydrostatics` (volume,
    centre of buoyancy, waterplane area, metacentric heights, ...).  The cache file
    holds the headings in degrees (``headings_deg``) and the hydrostatics as JSON.
    At forward speed ``forward_speed_m_s`` U > 0, ``encounter_omega`` (K, H) rad/s is
    capytaine's signed encounter frequency of each wave frequency and heading, and
    ``added_mass`` and ``damping`` are (K, H, 6, 6), at that encounter frequency.
    """

    omega: np.ndarray
    headings_rad: np.ndarray
    added_mass: np.ndarray
    damping: np.ndarray
    excitation: np.ndarray
    stiffness: np.ndarray
    hydrostatics: Hydrostatics
    n_panels: int
    solve_time_s: float
    capytaine_version: str
    cached: bool = False
    encounter_omega: np.ndarray | None = None
    forward_speed_m_s: float = 0.0

    def save(self, path: Path) -> None:
        """Write to ``path`` (.npz) atomically."""
        from ..files import atomic_open
        meta = dict(hydrostatics=self.hydrostatics.to_dict(), n_panels=self.n_panels,
                    solve_time_s=self.solve_time_s, capytaine_version=self.capytaine_version)
        speed = {}
        if self.encounter_omega is not None:
            meta["forward_speed_m_s"] = self.forward_speed_m_s
            speed["encounter_omega"] = self.encounter_omega
        with atomic_open(path, "wb") as fh:
            # the vessel file's headings are rounded to 1e-9 deg (vessel.py): rounding
            # again gives them back exactly, where radians to degrees alone is off by an ulp
            np.savez(fh, omega=self.omega, headings_deg=np.round(np.degrees(self.headings_rad), 9),
                     added_mass=self.added_mass, damping=self.damping,
                     excitation=self.excitation, stiffness=self.stiffness,
                     meta=np.array(json.dumps(meta)), **speed)

    @classmethod
    def load(cls, path: Path) -> "Hydrodynamics":
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            we = z["encounter_omega"] if "encounter_omega" in z.files else None
            return cls(z["omega"], np.radians(z["headings_deg"]), z["added_mass"],
                       z["damping"], z["excitation"], z["stiffness"],
                       Hydrostatics.from_dict(meta["hydrostatics"]),
                       int(meta["n_panels"]), float(meta["solve_time_s"]),
                       meta["capytaine_version"], cached=True, encounter_omega=we,
                       forward_speed_m_s=float(meta.get("forward_speed_m_s", 0.0)))


@dataclass(frozen=True)
class NaturalPeriods:
    """Uncoupled natural periods (s) of heave, roll and pitch, with the added mass at
    that period (at forward speed, encounter periods); nan where the stiffness is not
    positive."""

    heave_s: float
    roll_s: float
    pitch_s: float

    def to_dict(self) -> dict:
        """``{"heave", "roll", "pitch"}`` s (``rao.json`` ``natural_periods_s``)."""
        return {"heave": self.heave_s, "roll": self.roll_s, "pitch": self.pitch_s}


@dataclass(frozen=True, eq=False)
class RAOResult:
    """The 6-DOF RAOs of a vessel and its mass properties, hydrostatics and natural periods.

    ``periods_s`` (K,) s increasing; ``headings_rad`` (H,) rad in [0, 2 pi) increasing,
    the computed ones plus, for a hull symmetric port/starboard, their mirror images
    (``mirrored_rad``, increasing); ``rao`` (H, 6, K) complex, stewart_plan's convention
    (see the module docstring): m per m of wave amplitude for x, y, z, rad per m for rx,
    ry, rz, of the centre of gravity (the RAO reference point ``reference_point_m``),
    phase relative to the wave elevation at the vessel frame's origin.
    ``natural_periods`` heave, roll and pitch (s); ``mass_matrix`` (6, 6);
    ``roll_damping_added`` (N m s).  ``forward_speed_m_s`` the speed U the RAOs are
    for and ``encounter_omega`` (H, K) the signed encounter frequency of each heading
    and period (rad/s; the wave frequency at U = 0).  The files (rao.csv, rao.json)
    give headings in degrees: :func:`file_degrees`.
    """

    vessel: Vessel
    periods_s: np.ndarray
    headings_rad: np.ndarray
    rao: np.ndarray
    mirrored_rad: tuple[float, ...]
    mass_kg: float
    mass_matrix: np.ndarray
    natural_periods: NaturalPeriods
    roll_damping_added: float
    hydro: Hydrodynamics
    reference_point_m: np.ndarray = field(default=None)
    forward_speed_m_s: float = 0.0
    encounter_omega: np.ndarray = field(default=None)

    def amplitude(self) -> np.ndarray:
        """|H| (H, 6, K): m/m for x, y, z and rad/m for rx, ry, rz."""
        return np.abs(self.rao)

    def phase_deg(self) -> np.ndarray:
        """arg H (H, 6, K) in degrees, in (-180, 180]."""
        p = np.degrees(np.angle(self.rao))
        return np.where(p <= -180.0, p + 360.0, p)

    def at_heading(self, heading_deg: float) -> np.ndarray:
        """The (6, K) complex RAO at one of the table's headings (deg)."""
        heads = file_degrees(self.headings_rad, self.vessel)
        i = np.nonzero(np.isclose(heads, float(heading_deg) % 360.0))[0]
        if i.size == 0:
            raise KeyError(f"heading {heading_deg:g} deg is not in the table "
                           f"({', '.join(f'{h:g}' for h in heads)})")
        return self.rao[i[0]]

    def summary(self) -> dict:
        """Hull, mass properties, hydrostatics and natural periods (``rao.json``)."""
        v = self.vessel
        hs = self.hydro.hydrostatics.to_dict()
        diag = np.diag(self.mass_matrix)
        return {
            "vessel": v.to_dict(),
            "frame": "vessel frame: origin on the calm waterline (box: amidships, centreline), "
                     "x forward, y to port, z up",
            "heading_convention": "heading_deg = direction of wave travel relative to the "
                                  "vessel's x axis, counter-clockwise from above: 0 following, "
                                  "90 beam (waves travelling to +y), 180 head seas; equals "
                                  "capytaine's wave_direction",
            "phase_convention": "q_j(t) = a |H_j| cos(omega t + eps + phase_j) for a wave "
                                "eta(t) = a cos(omega t + eps) at the vessel frame's origin "
                                "(phase = lead over the wave)",
            "reference_point_m": list(map(float, self.reference_point_m)),
            "mass_properties": {
                "mass_kg": self.mass_kg,
                "cog_m": list(map(float, v.cog_m)),
                "radii_of_gyration_m": {"kxx": float(v.radii_m[0]), "kyy": float(v.radii_m[1]),
                                        "kzz": float(v.radii_m[2])},
                "inertia_kg_m2": {"Ixx": float(diag[3]), "Iyy": float(diag[4]),
                                  "Izz": float(diag[5])},
            },
            "hydrostatics": hs,
            "natural_periods_s": self.natural_periods.to_dict(),
            "roll_damping": {"ratio_of_critical": v.roll_damping_ratio,
                             "added_N_m_s": self.roll_damping_added},
            "headings_deg": list(map(float, file_degrees(self.headings_rad, v))),
            "headings_mirrored_deg": list(map(float, file_degrees(self.mirrored_rad, v))),
            "periods_s": list(map(float, self.periods_s)),
            **self._speed_summary(),
            "bem": {"solver": "capytaine", "version": self.hydro.capytaine_version,
                    "panels": self.hydro.n_panels, "solve_time_s": self.hydro.solve_time_s,
                    "cached": self.hydro.cached, "fingerprint": v.fingerprint()},
        }

    def _speed_summary(self) -> dict:
        """``forward_speed`` of rao.json, only at a speed other than 0."""
        U = float(self.forward_speed_m_s)
        if not U:
            return {}
        we = np.asarray(self.encounter_omega, float)
        heads = file_degrees(self.headings_rad, self.vessel)
        return {"forward_speed": {
            "speed_m_s": U,
            "model": "capytaine forward speed: zero-speed free-surface Green function at "
                     "the encounter frequency, rigid-body m-terms of the uniform stream in "
                     "the radiation body condition, rho U dphi/dx in the pressure; the "
                     "Froude-Krylov and incident-wave terms at the wave frequency",
            "encounter_convention": "omega_e = omega - k U cos(heading_deg), negative when "
                                    "the vessel overtakes the wave; the phase is the lead "
                                    "over the elevation the vessel meets, "
                                    "a cos(omega_e t + eps)",
            "tau_max": float(np.max(U * np.abs(we) / G)),
            "encounter_omega_rad_s": {f"{b:g}": list(map(float, we[i]))
                                      for i, b in enumerate(heads)},
        }}


def file_degrees(rad, vessel: Vessel) -> np.ndarray:
    """Headings ``rad`` (n,) in degrees, each the exact value of the vessel's heading (or
    its mirror image) it is: radians to degrees and back is not exact (30 deg comes back
    29.999999999999996), and the files carry the input's values."""
    given = np.asarray(vessel.headings_deg, float)
    exact = np.concatenate([given, (360.0 - given) % 360.0])
    d = np.degrees(np.asarray(rad, float))
    return exact[np.argmin(np.abs(d[:, None] - exact[None, :]), axis=1)] if d.size else d


# --------------------------------------------------------------------------- mesh

def _even(n: float) -> int:
    return max(2, 2 * int(math.ceil(n / 2 - 1e-9)))


def build_body(vessel: Vessel):
    """The capytaine FloatingBody of a vessel (hull below z = 0, waterplane lid, six
    rigid-body DOFs about the centre of gravity)."""
    cpt = require_capytaine()
    cog = tuple(map(float, vessel.cog_m))
    if vessel.kind == "box":
        L, B, T, h = vessel.length_m, vessel.beam_m, vessel.draft_m, vessel.panel_size_m
        res = (_even(L / h), _even(B / h), max(1, int(math.ceil(T / h - 1e-9))))
        mesh = cpt.mesh_parallelepiped(size=(L, B, T), center=(0.0, 0.0, -T / 2),
                                       resolution=res, missing_sides={"top"},
                                       reflection_symmetry=True, name=vessel.name)
    else:
        try:
            mesh = cpt.load_mesh(vessel.mesh_file)
        except Exception as exc:  # capytaine/meshio raise many kinds for unreadable files
            raise input_error(f"capytaine cannot read the mesh ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else ''})",
                              vessel.source, key="[hull] file") from None
        mesh = mesh.immersed_part()
        if mesh.nb_faces == 0:
            raise input_error("the mesh has no panels below the waterline z = 0 (the vessel "
                              "frame has z up from the calm waterline)", vessel.source,
                              key="[hull] file")
    # the lid just below the waterline (capytaine's advice): no edge shared with the surface
    lid = mesh.generate_lid(z=-0.01 * _draft(mesh, vessel))
    return cpt.FloatingBody(mesh=mesh, lid_mesh=lid,
                            dofs=cpt.rigid_body_dofs(rotation_center=cog),
                            center_of_mass=cog, name=vessel.name)


def _draft(mesh, vessel) -> float:
    if vessel.kind == "box":
        return vessel.draft_m
    return float(-mesh.vertices[:, 2].min())


def _hydrostatics(body, vessel: Vessel) -> tuple[np.ndarray, Hydrostatics]:
    """Hydrostatic stiffness (6, 6) and the hydrostatics from capytaine."""
    rho = vessel.water_density_kg_m3
    hs = body.compute_hydrostatics(rho=rho, g=G)
    C = np.asarray(hs["hydrostatic_stiffness"].sel(influenced_dof=list(CAPY_DOFS),
                                                   radiating_dof=list(CAPY_DOFS)).values, float)
    vol = float(hs["disp_volume"])
    cob = np.asarray(hs["center_of_buoyancy"], float)
    zg = float(vessel.cog_m[2])
    out = {
        "displaced_volume_m3": vol,
        "displacement_kg": rho * vol,
        "centre_of_buoyancy_m": cob.tolist(),
        "waterplane_area_m2": float(hs["waterplane_area"]),
        "waterplane_centre_m": [float(v) for v in np.asarray(hs["waterplane_center"])[:2]],
        "BM_transverse_m": float(hs["transversal_metacentric_radius"]),
        "BM_longitudinal_m": float(hs["longitudinal_metacentric_radius"]),
        # GM = KB + BM - KG, measured from the centre of gravity given in the vessel file
        "GM_transverse_m": float(cob[2] + hs["transversal_metacentric_radius"] - zg),
        "GM_longitudinal_m": float(cob[2] + hs["longitudinal_metacentric_radius"] - zg),
        "wetted_area_m2": float(hs["wet_surface_area"]),
        "stiffness": {"C33_N_m": C[2, 2], "C44_N_m_rad": C[3, 3], "C55_N_m_rad": C[4, 4],
                      "C35_N_rad": C[2, 4]},
        "water_density_kg_m3": rho, "g_m_s2": G,
    }
    return C, Hydrostatics.from_dict(out)


# --------------------------------------------------------------------------- BEM

def bem_problems(cpt, body, vessel: Vessel, omega: np.ndarray) -> list[list]:
    """One group of problems per frequency: 6 radiation + H diffraction problems that
    share the same BEM matrix (solved in one process, so its LU factors are reused)."""
    depth = vessel.water_depth_m
    common = dict(body=body, water_depth=depth, rho=vessel.water_density_kg_m3, g=G)
    groups = []
    for w in omega:
        g = [cpt.RadiationProblem(omega=float(w), radiating_dof=d, **common) for d in CAPY_DOFS]
        g += [cpt.DiffractionProblem(omega=float(w), wave_direction=math.radians(float(b)),
                                     **common) for b in vessel.headings_deg]
        groups.append(g)
    return groups


def solve_group(solver, group):
    """Solve one frequency's problems; return (added mass (6, 6), damping (6, 6),
    excitation (H, 6) complex) as plain arrays (cheap to send between processes)."""
    from capytaine.bem.airy_waves import froude_krylov_force
    A = np.zeros((6, 6))
    Bd = np.zeros((6, 6))
    F = []
    for pb in group:
        res = solver.solve(pb, keep_details=False)
        if hasattr(pb, "radiating_dof"):
            j = CAPY_DOFS.index(pb.radiating_dof)
            am, bd = res.added_mass, res.radiation_damping
            A[:, j] = [am[d] for d in CAPY_DOFS]
            Bd[:, j] = [bd[d] for d in CAPY_DOFS]
        else:
            fk = froude_krylov_force(pb)
            F.append([res.forces[d] + fk[d] for d in CAPY_DOFS])
    _release_matrices()
    return A, Bd, np.asarray(F, complex)


def _release_matrices() -> None:
    """Free the BEM matrices of the frequency just solved.  capytaine 3 caches the
    conversion of each two-plane-symmetric matrix with functools.lru_cache on the class
    (128 entries), which keeps every frequency's matrices alive: about 1 GB per frequency
    for a 4,500-panel hull, out of memory after 16 frequencies on a 24 GB machine."""
    try:
        from capytaine.tools.block_circulant_matrices import NestedBlockCirculantMatrix
        NestedBlockCirculantMatrix.to_BlockCirculantMatrix.cache_clear()
    except (ImportError, AttributeError):     # other capytaine versions: nothing cached
        pass


@contextlib.contextmanager
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def solve_hydrodynamics(vessel: Vessel, *, n_jobs: int | None = None, progress: bool = True,
                        cache: bool = True) -> Hydrodynamics:
    """BEM coefficients of ``vessel`` (see :class:`Hydrodynamics`), from the cache when
    the hull's fingerprint is there (``cache=False`` always solves); a solve is saved to
    the cache either way.

    ``n_jobs``: worker processes (default: every core).  ``progress``: a tqdm bar over
    the frequencies.  Raises StewartInputError if capytaine is missing, the mesh cannot
    be read, or a mass is given that the hull does not float at."""
    path = bem_cache_dir() / f"{vessel.name}-{vessel.fingerprint()}.npz"
    if cache and path.is_file():
        try:
            return Hydrodynamics.load(path)
        except (OSError, ValueError, KeyError):
            pass  # a damaged cache entry is solved again and overwritten
    cpt = require_capytaine()
    t0 = time.perf_counter()
    body = build_body(vessel)
    C, hs = _hydrostatics(body, vessel)
    if vessel.mass_kg is not None:
        disp = hs.displacement_kg
        if abs(vessel.mass_kg - disp) > MASS_TOLERANCE * disp:
            raise input_error(f"the hull displaces {disp:.6g} kg; mass_kg {vessel.mass_kg:.6g} "
                              f"differs by {100 * (vessel.mass_kg / disp - 1):+.1f}% (more "
                              f"than {100 * MASS_TOLERANCE:g}%): it would not float at this "
                              f"waterline", vessel.source, key="[hull] mass_kg")
    omega = np.sort(2 * math.pi / vessel.periods_s)
    speed = float(vessel.forward_speed_m_s)
    if speed:
        from .forward import encounter_groups
        common = dict(body=body, water_depth=vessel.water_depth_m,
                      rho=vessel.water_density_kg_m3, g=G)
        groups, members, omega_e = encounter_groups(cpt, omega, vessel.headings_deg, speed,
                                                    common, CAPY_DOFS)
    else:
        groups = bem_problems(cpt, body, vessel, omega)
    solver = cpt.BEMSolver()
    n_jobs = max(1, min(n_jobs or os.cpu_count() or 1, len(groups)))
    from tqdm.auto import tqdm
    bar = tqdm(total=len(groups), desc=f"BEM {vessel.name}",
               unit="frequency" if speed else "period",
               disable=not progress, leave=False)
    try:
        if n_jobs == 1:
            out = []
            for g in groups:
                with _quiet():
                    out.append(solve_group(solver, g))
                bar.update(1)
        else:
            import joblib
            # one thread per process: the processes fill the cores, and threads inside
            # each would only compete with them
            with joblib.parallel_config(backend="loky", inner_max_num_threads=1):
                par = joblib.Parallel(n_jobs=n_jobs, return_as="generator")
                out = []
                for r in par(joblib.delayed(_solve_group_quiet)(solver, g) for g in groups):
                    out.append(r)
                    bar.update(1)
    finally:
        bar.close()
    if speed:
        A, Bd, F = _by_pair(out, members, omega_e.shape)
    else:
        A = np.stack([o[0] for o in out])
        Bd = np.stack([o[1] for o in out])
        F = np.stack([o[2] for o in out])
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(Bd)) and np.all(np.isfinite(F))):
        from ..errors import SolverError
        raise SolverError(f"capytaine returned non-finite coefficients for {vessel.name}",
                          status="bem_failed")
    n_panels = int(body.mesh.nb_faces)
    hydro = Hydrodynamics(omega, np.radians(vessel.headings_deg), A, Bd, F, C, hs,
                          n_panels, time.perf_counter() - t0, cpt.__version__,
                          encounter_omega=omega_e if speed else None,
                          forward_speed_m_s=speed)
    with contextlib.suppress(OSError):     # a read-only cache only costs the next rerun
        path.parent.mkdir(parents=True, exist_ok=True)
        hydro.save(path)
    return hydro


def _by_pair(out, members, shape):
    """(K, H, 6, 6) added mass and damping and (K, H, 6) excitation from the solved
    encounter groups ``out`` and their (k, h) pairs ``members``."""
    A = np.empty(shape + (6, 6))
    Bd = np.empty(shape + (6, 6))
    F = np.empty(shape + (6,), complex)
    for (a, b, f), pairs in zip(out, members):
        for i, (k, h) in enumerate(pairs):
            A[k, h], Bd[k, h], F[k, h] = a, b, f[i]
    return A, Bd, F


def _solve_group_quiet(solver, group):
    logging.getLogger("capytaine").setLevel(logging.ERROR)
    with _quiet():
        return solve_group(solver, group)


# --------------------------------------------------------------------------- response

def natural_period(mass: float, stiffness: float, omega: np.ndarray,
                   added_mass: np.ndarray) -> float:
    """Uncoupled natural period (s) T = 2 pi sqrt((mass + a(omega_n)) / stiffness), with
    the added mass a(omega) (K,) interpolated in omega (K,) rad/s (held constant
    beyond the computed range), by fixed-point iteration on omega_n; nan when the
    stiffness is not positive."""
    if not stiffness > 0:
        return math.nan
    wn = math.sqrt(stiffness / mass)
    for _ in range(200):
        a = float(np.interp(wn, omega, added_mass))
        w_new = math.sqrt(stiffness / (mass + a))
        if abs(w_new - wn) < 1e-12 * wn:
            wn = w_new
            break
        wn = 0.5 * (wn + w_new)    # damped: a(omega) can be steep near the resonance
    return 2 * math.pi / wn


def response(vessel: Vessel, hydro: Hydrodynamics) -> RAOResult:
    """The equation of motion (module docstring, step 3) for every period and heading."""
    disp = hydro.hydrostatics.displacement_kg
    m = float(vessel.mass_kg) if vessel.mass_kg is not None else float(disp)
    kx, ky, kz = (float(r) for r in vessel.radii_m)
    M = np.diag([m, m, m, m * kx * kx, m * ky * ky, m * kz * kz])
    C = hydro.stiffness
    w = hydro.omega
    A, Bd, F = hydro.added_mass, hydro.damping, hydro.excitation
    we = hydro.encounter_omega                                 # (K, H) or None at rest
    wn, An = (w, A) if we is None else _by_encounter_frequency(we, A)
    T = NaturalPeriods(*(natural_period(M[j, j], C[j, j], wn, An[:, j, j]) for j in (2, 3, 4)))
    b44 = 0.0
    if vessel.roll_damping_ratio > 0 and math.isfinite(T.roll_s):
        wr = 2 * math.pi / T.roll_s
        a44 = float(np.interp(wr, wn, An[:, 3, 3]))
        b44 = 2 * vessel.roll_damping_ratio * math.sqrt(C[3, 3] * (M[3, 3] + a44))
    Badd = np.zeros((6, 6))
    Badd[3, 3] = b44
    if we is None:
        # (K, 6, 6) system per frequency, solved for every heading at once
        Z = (-(w ** 2)[:, None, None] * (M + A) - 1j * w[:, None, None] * (Bd + Badd) + C)
        X = np.linalg.solve(Z, np.transpose(F, (0, 2, 1)))        # (K, 6, H)
        H = np.conj(np.transpose(X, (2, 1, 0)))                    # (H, 6, K), exp(+i w t)
        enc = np.broadcast_to(w[None, :], (F.shape[1], w.size))
    else:
        # one (6, 6) system per frequency and heading, at |omega_e|
        aw = np.abs(we)[..., None, None]
        Z = -aw ** 2 * (M + A) - 1j * aw * (Bd + Badd) + C        # (K, H, 6, 6)
        X = np.linalg.solve(Z, F[..., None])[..., 0]               # (K, H, 6)
        X = np.where(we[..., None] < 0, X, np.conj(X))             # module docstring, 3.
        H = np.transpose(X, (1, 2, 0))                             # (H, 6, K)
        enc = we.T
    periods = 2 * math.pi / w                                  # decreasing with w
    order = np.argsort(periods)
    periods, H, enc = periods[order], H[:, :, order], enc[:, order]
    heads = file_degrees(hydro.headings_rad, vessel)
    mirrored = []
    if vessel.symmetric_port_starboard():
        # the mirror y -> -y keeps the hull, the speed along x and omega_e (cos is even)
        extra_h, extra, extra_e = [], [], []
        for i, b in enumerate(heads):
            mb = (360.0 - b) % 360.0
            if not np.any(np.isclose(mb, heads)) and not np.any(np.isclose(mb, extra_h)):
                extra_h.append(mb)
                extra.append(H[i] * MIRROR_SIGN[:, None])
                extra_e.append(enc[i])
        if extra_h:
            mirrored = sorted(extra_h)
            heads = np.concatenate([heads, extra_h])
            H = np.concatenate([H, np.stack(extra)])
            enc = np.concatenate([enc, np.stack(extra_e)])
    o = np.argsort(heads)
    return RAOResult(vessel=vessel, periods_s=periods, headings_rad=np.radians(heads[o]),
                     rao=H[o], mirrored_rad=tuple(math.radians(b) for b in mirrored),
                     mass_kg=m, mass_matrix=M, natural_periods=T, roll_damping_added=b44,
                     hydro=hydro,
                     reference_point_m=np.asarray(vessel.cog_m, float).copy(),
                     forward_speed_m_s=float(hydro.forward_speed_m_s),
                     encounter_omega=np.array(enc[o], float))


def _by_encounter_frequency(omega_e: np.ndarray, A: np.ndarray):
    """The distinct |omega_e| (M,) increasing of a forward-speed solve and the added mass
    (M, 6, 6) at each, from omega_e (K, H) and A (K, H, 6, 6)."""
    aw, first = np.unique(np.abs(omega_e).ravel(), return_index=True)
    return aw, A.reshape(-1, 6, 6)[first]


def compute_raos(vessel: Vessel, *, n_jobs: int | None = None, progress: bool = True,
                 cache: bool = True) -> RAOResult:
    """:func:`solve_hydrodynamics` (cached) then :func:`response`."""
    return response(vessel, solve_hydrodynamics(vessel, n_jobs=n_jobs, progress=progress,
                                                cache=cache))
