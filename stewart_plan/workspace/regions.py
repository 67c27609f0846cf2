"""Reachable regions on grids: the x-y region at a height and the orientation workspace,
and the largest tilt in each direction."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import input_error
from ..geometry import DEG
from ..kinematics import Kinematics
from ..rotations import euler_upper_from_matrix
from .masks import (LIMITS, feasible_mask, first_boundary, limits_platform, margins_from_states,
                    masks_from_states)


@dataclass(frozen=True)
class LimitMasks:
    """Per-limit masks (6, ...) bool of a grid: leg i keeps that limit (the names of
    :data:`.masks.LIMITS`)."""

    stroke_min: np.ndarray
    stroke_max: np.ndarray
    psi: np.ndarray
    gamma: np.ndarray
    tilt: np.ndarray


@dataclass(frozen=True)
class XYRegion:
    """Reachable x-y positions of the upper platform at one height (base at rest).

    ``x`` (nx,), ``y`` (ny,) grid lines in m; ``z`` m; ``orientation`` (3,) rad;
    ``leg_feasible`` (6, ny, nx): leg i keeps all its limits; ``limits`` the
    per-limit masks (6, ny, nx) (:class:`LimitMasks`); ``well_conditioned`` (ny, nx);
    ``feasible`` (ny, nx): all legs and the singularity guard; ``leg_margin``
    (6, ny, nx) and ``margin`` (ny, nx): the normalised margins (>= 0 where
    feasible, continuous, for contour lines).
    """

    x: np.ndarray
    y: np.ndarray
    z: float
    orientation: np.ndarray
    joint_model: str
    leg_feasible: np.ndarray
    limits: LimitMasks
    well_conditioned: np.ndarray
    feasible: np.ndarray
    leg_margin: np.ndarray
    margin: np.ndarray

    def limiting_leg(self) -> np.ndarray:
        """(ny, nx) int: the leg (0..5) closest to, or furthest past, its limits.

        Along the boundary of :attr:`feasible` this is the leg whose limit bounds the
        region (unless the singularity guard does: see :attr:`well_conditioned`).
        """
        return np.argmin(self.leg_margin, axis=0)


def xy_region(kin: Kinematics, z: float, orientation=(0.0, 0.0, 0.0), resolution: int = 161,
              extent: float | None = None, joint_model: str | None = None) -> XYRegion:
    """Grid the x-y plane at height ``z`` (m) with the upper at ``orientation`` (rad).

    ``resolution`` grid lines per axis over ``[-extent, extent]`` m (default extent:
    0.6 (r_U + r_B)).  Base at rest.
    """
    p = limits_platform(kin, joint_model)
    if not (isinstance(resolution, (int, np.integer)) and resolution >= 3):
        raise input_error(f"must be an integer >= 3, got {resolution!r}", key="resolution")
    ext = 0.6 * (p.radius_upper + p.radius_lower) if extent is None else float(extent)
    x = np.linspace(-ext, ext, resolution)
    y = np.linspace(-ext, ext, resolution)
    X, Y = np.meshgrid(x, y)
    up = np.zeros((X.size, 6))
    up[:, 0], up[:, 1], up[:, 2] = X.ravel(), Y.ravel(), z
    up[:, 3:] = np.asarray(orientation, float)
    st = kin.inverse(up)
    m = masks_from_states(p, st, True)
    lm, cm = margins_from_states(p, st)
    shape = (6,) + X.shape
    limits = {k: m[k].T.reshape(shape) for k in LIMITS}
    leg_ok = np.logical_and.reduce([limits[k] for k in LIMITS])
    wc = m["singularity"].reshape(X.shape)
    lm = lm.T.reshape(shape)
    return XYRegion(x=x, y=y, z=float(z), orientation=np.asarray(orientation, float),
                    joint_model=p.joint_model, leg_feasible=leg_ok,
                    limits=LimitMasks(**limits),
                    well_conditioned=wc, feasible=leg_ok.all(axis=0) & wc,
                    leg_margin=lm, margin=np.minimum(lm.min(axis=0), cm.reshape(X.shape)))


# --------------------------------------------------------------------------- orientation

@dataclass(frozen=True)
class OrientationRegion:
    """Reachable (rx, ry) of the upper platform at several rz, position fixed, base at rest.

    ``rx`` (n,), ``ry`` (n,), ``rz`` (m,) rad (Euler angles of ``R_U = Rx Ry Rz``);
    ``leg_feasible`` (m, 6, n, n) indexed ``[rz, leg, ry, rx]``; ``feasible`` (m, n, n);
    ``leg_margin`` (m, 6, n, n) and ``margin`` (m, n, n) normalised margins as in
    :class:`XYRegion`.
    """

    position: np.ndarray
    rx: np.ndarray
    ry: np.ndarray
    rz: np.ndarray
    joint_model: str
    leg_feasible: np.ndarray
    well_conditioned: np.ndarray
    feasible: np.ndarray
    leg_margin: np.ndarray
    margin: np.ndarray


def orientation_workspace(kin: Kinematics, pose=None, rz=(0.0,), resolution: int = 121,
                          extent: float = 30 * DEG,
                          joint_model: str | None = None) -> OrientationRegion:
    """Grid (rx, ry) in ``[-extent, extent]`` rad at each ``rz`` (rad), around ``pose``.

    ``pose`` (6,) gives the position (its angles are replaced by the grid; default the
    home pose).  Base at rest.
    """
    p = limits_platform(kin, joint_model)
    pose = p.home_pose() if pose is None else np.asarray(pose, float)
    rz = np.atleast_1d(np.asarray(rz, float))
    a = np.linspace(-extent, extent, resolution)
    RZ, RY, RX = np.meshgrid(rz, a, a, indexing="ij")
    up = np.zeros((RX.size, 6))
    up[:, :3] = pose[:3]
    up[:, 3], up[:, 4], up[:, 5] = RX.ravel(), RY.ravel(), RZ.ravel()
    st = kin.inverse(up)
    m = masks_from_states(p, st, True)
    lm, cm = margins_from_states(p, st)
    leg_ok = np.logical_and.reduce([m[k] for k in LIMITS])          # (K, 6)
    leg_ok = leg_ok.reshape(RX.shape + (6,)).transpose(0, 3, 1, 2)  # (m, 6, n, n)
    lm = lm.reshape(RX.shape + (6,)).transpose(0, 3, 1, 2)
    wc = m["singularity"].reshape(RX.shape)
    return OrientationRegion(position=pose[:3].copy(), rx=a, ry=a.copy(), rz=rz,
                             joint_model=p.joint_model, leg_feasible=leg_ok,
                             well_conditioned=wc, feasible=leg_ok.all(axis=1) & wc,
                             leg_margin=lm, margin=np.minimum(lm.min(axis=1),
                                                              cm.reshape(RX.shape)))


def tilt_pose(position, azimuth, angle) -> np.ndarray:
    """(K, 6) upper poses whose normal is tilted by ``angle`` towards ``azimuth`` (rad).

    The rotation is about the horizontal axis ``(-sin az, cos az, 0)``, so the normal
    becomes ``(sin a cos az, sin a sin az, cos a)``; angles are converted to the
    upper platform's ``Rx Ry Rz`` Euler angles.
    """
    az = np.asarray(azimuth, float)
    an = np.asarray(angle, float)
    az, an = np.broadcast_arrays(az, an)
    ux, uy = -np.sin(az), np.cos(az)
    c, s = np.cos(an), np.sin(an)
    v = 1.0 - c
    R = np.empty(az.shape + (3, 3))
    # Rodrigues with axis (ux, uy, 0)
    R[..., 0, 0] = c + ux * ux * v
    R[..., 0, 1] = ux * uy * v
    R[..., 0, 2] = uy * s
    R[..., 1, 0] = ux * uy * v
    R[..., 1, 1] = c + uy * uy * v
    R[..., 1, 2] = -ux * s
    R[..., 2, 0] = -uy * s
    R[..., 2, 1] = ux * s
    R[..., 2, 2] = c
    out = np.zeros(az.shape + (6,))
    out[..., :3] = np.asarray(position, float)[:3]
    out[..., 3:] = euler_upper_from_matrix(R)
    return out.reshape(-1, 6)


def max_tilt(kin: Kinematics, pose=None, azimuths=None, joint_model: str | None = None,
             tol: float = 1e-6 * DEG) -> tuple[np.ndarray, np.ndarray]:
    """Largest tilt of the upper platform towards each azimuth at a fixed position.

    ``pose`` (6,) gives the position (default home); ``azimuths`` (n,) rad (default
    72 directions).  Base at rest; all limits including the singularity guard; first
    boundary from the level pose.  Returns ``(azimuths, tilt)`` in rad.
    """
    p = kin.platform
    pose = p.home_pose() if pose is None else np.asarray(pose, float)
    az = (np.linspace(0, 2 * math.pi, 72, endpoint=False) if azimuths is None
          else np.atleast_1d(np.asarray(azimuths, float)))

    def ok(ray, s):
        return feasible_mask(kin, tilt_pose(pose, az[ray], s), None, joint_model, True)

    s, _ = first_boundary(ok, az.size, 80 * DEG, 0.1 * DEG, tol)
    return az, s
