"""Every kinematic quantity of :mod:`stewart_plan.kinematics` against an independent computation.

The reference here is written from docs/design.md §1 with numpy and
``scipy.spatial.transform.Rotation``; it shares no code with the package (only the
anchor points of ``Platform``, themselves checked against the paper's angles).
"""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import casadi as ca

from stewart_plan import rotations
from stewart_plan.errors import SolverError, StewartInputError
from stewart_plan.geometry import DEG, Platform
from stewart_plan.kinematics import Kinematics, rot_lower, rot_upper



# --------------------------------------------------------------------------- reference model

def R_upper_ref(theta):
    """R_U = Rx Ry Rz: scipy's intrinsic 'XYZ' (angles in that order)."""
    return Rotation.from_euler("XYZ", np.atleast_2d(theta)).as_matrix()


def R_lower_ref(theta):
    """R_B = Rz Ry Rx: scipy's intrinsic 'ZYX' with the angles given as (thz, thy, thx)."""
    return Rotation.from_euler("ZYX", np.atleast_2d(theta)[:, ::-1]).as_matrix()


def ref_legs(platform, qU, qB):
    """Independent IK: length, unit vector (N, 6, 3), psi, gamma, tilt (acos form)."""
    qU, qB = np.atleast_2d(qU), np.atleast_2d(qB)
    RU, RB = R_upper_ref(qU[:, 3:]), R_lower_ref(qB[:, 3:])
    P, O = platform.upper_points, platform.lower_points
    r = (qU[:, None, :3] + np.einsum("nij,kj->nki", RU, P)
         - qB[:, None, :3] - np.einsum("nij,kj->nki", RB, O))
    length = np.linalg.norm(r, axis=-1)
    e = r / length[..., None]
    eb = np.einsum("nji,nkj->nki", RB, e)           # R_B^T e: direction in the lower frame
    a = np.asarray(platform.anchors_lower)
    # rotate e_b by Rz(-alpha_Bi): the universal joint's own axes
    ex = np.cos(a) * eb[..., 0] + np.sin(a) * eb[..., 1]
    ey = -np.sin(a) * eb[..., 0] + np.cos(a) * eb[..., 1]
    # e_local = Rx(psi) Ry(gamma) e_z = (s_gamma, -s_psi c_gamma, c_psi c_gamma)
    gamma = np.arcsin(ex)
    psi = np.arctan2(-ey, eb[..., 2])
    tilt = np.arccos(np.clip(np.einsum("nki,ni->nk", e, RU[:, :, 2]), -1, 1))
    return {"length": length, "unit": e, "psi": psi, "gamma": gamma, "tilt": tilt}


def E_upper(theta):
    """Cardan rate map of R_U = Rx Ry Rz (docs/design.md §1): omega = E_U dtheta."""
    tx, ty = theta[..., 0], theta[..., 1]
    z, o = np.zeros_like(tx), np.ones_like(tx)
    return np.stack([np.stack([o, z, np.sin(ty)], -1),
                     np.stack([z, np.cos(tx), -np.sin(tx) * np.cos(ty)], -1),
                     np.stack([z, np.sin(tx), np.cos(tx) * np.cos(ty)], -1)], -2)


def E_lower(theta):
    """Rate map of R_B = Rz Ry Rx: omega = Rz Ry x dthx + Rz y dthy + z dthz."""
    ty, tz = theta[..., 1], theta[..., 2]
    z, o = np.zeros_like(ty), np.ones_like(ty)
    return np.stack([np.stack([np.cos(tz) * np.cos(ty), -np.sin(tz), z], -1),
                     np.stack([np.sin(tz) * np.cos(ty), np.cos(tz), z], -1),
                     np.stack([-np.sin(ty), z, o], -1)], -2)


def ref_speeds(platform, qU, qB, dqU, dqB):
    """l_dot = e . (v_P - v_O), v_P = dp_U + w_U x (R_U P), v_O = dp_B + w_B x (R_B O)."""
    qU, qB, dqU, dqB = map(np.atleast_2d, (qU, qB, dqU, dqB))
    RU, RB = R_upper_ref(qU[:, 3:]), R_lower_ref(qB[:, 3:])
    wU = np.einsum("nij,nj->ni", E_upper(qU[:, 3:]), dqU[:, 3:])
    wB = np.einsum("nij,nj->ni", E_lower(qB[:, 3:]), dqB[:, 3:])
    RP = np.einsum("nij,kj->nki", RU, platform.upper_points)
    RO = np.einsum("nij,kj->nki", RB, platform.lower_points)
    vP = dqU[:, None, :3] + np.cross(wU[:, None, :], RP)
    vO = dqB[:, None, :3] + np.cross(wB[:, None, :], RO)
    e = ref_legs(platform, qU, qB)["unit"]
    return np.einsum("nki,nki->nk", e, vP - vO)


def fd_jacobians(platform, qU, qB, h=1e-6):
    """Central differences of the reference lengths: (N, 6, 6) dl/dq_U and dl/dq_B."""
    qU, qB = np.atleast_2d(qU), np.atleast_2d(qB)
    JU = np.empty(qU.shape[:1] + (6, 6))
    JB = np.empty_like(JU)
    for j in range(6):
        d = np.zeros(6)
        d[j] = h
        JU[:, :, j] = (ref_legs(platform, qU + d, qB)["length"]
                       - ref_legs(platform, qU - d, qB)["length"]) / (2 * h)
        JB[:, :, j] = (ref_legs(platform, qU, qB + d)["length"]
                       - ref_legs(platform, qU, qB - d)["length"]) / (2 * h)
    return JU, JB


def random_pairs(platform, rng, n, span_mm=30.0, span_deg=6.0):
    span = np.array([span_mm * 1e-3] * 3 + [span_deg * DEG] * 3)
    qU = platform.home_pose() + rng.uniform(-1, 1, (n, 6)) * span
    qB = rng.uniform(-1, 1, (n, 6)) * span
    return qU, qB


# --------------------------------------------------------------------------- rotations

def test_scipy_orders_are_the_documented_products(rng):
    """Check the claims the reference rests on: 'XYZ' = Rx Ry Rz and 'ZYX'(z,y,x) = Rz Ry Rx."""
    t = rng.uniform(-1.5, 1.5, (20, 3))
    Rx = Rotation.from_euler("x", t[:, 0:1]).as_matrix()
    Ry = Rotation.from_euler("y", t[:, 1:2]).as_matrix()
    Rz = Rotation.from_euler("z", t[:, 2:3]).as_matrix()
    # the elementary matrices themselves, written out: Rx(a) e_y = (0, cos a, sin a)
    np.testing.assert_allclose(Rx[:, :, 1], np.stack([0 * t[:, 0], np.cos(t[:, 0]),
                                                      np.sin(t[:, 0])], -1), atol=1e-15)
    np.testing.assert_allclose(R_upper_ref(t), Rx @ Ry @ Rz, atol=1e-14)
    np.testing.assert_allclose(R_lower_ref(t), Rz @ Ry @ Rx, atol=1e-14)


def test_rotation_matrices_numpy_and_casadi_match_scipy(rng):
    t = rng.uniform(-1.5, 1.5, (50, 3))
    np.testing.assert_allclose(rotations.rot_upper_np(t), R_upper_ref(t), atol=1e-14)
    np.testing.assert_allclose(rotations.rot_lower_np(t), R_lower_ref(t), atol=1e-14)
    th = ca.SX.sym("th", 3)
    fU = ca.Function("fU", [th], [rot_upper(th)])
    fB = ca.Function("fB", [th], [rot_lower(th)])
    for k in range(10):
        np.testing.assert_allclose(np.array(fU(t[k])), R_upper_ref(t[k])[0], atol=1e-14)
        np.testing.assert_allclose(np.array(fB(t[k])), R_lower_ref(t[k])[0], atol=1e-14)


def test_euler_extraction_round_trips(rng):
    t = rng.uniform(-1.5, 1.5, (200, 3))   # |pitch| < 90 deg: the unique branch
    np.testing.assert_allclose(rotations.euler_upper_from_matrix(R_upper_ref(t)), t, atol=1e-12)
    # and against scipy's own extraction
    np.testing.assert_allclose(Rotation.from_matrix(R_upper_ref(t)).as_euler("XYZ"), t, atol=1e-12)


@pytest.mark.parametrize("which", ["upper", "lower"])
def test_omega_maps_match_rotation_derivative(rng, which):
    """omega from the Cardan rate maps = vee(dR/dt R^T), dR/dt by central differences."""
    Rref = R_upper_ref if which == "upper" else R_lower_ref
    E = E_upper if which == "upper" else E_lower
    t = rng.uniform(-1.2, 1.2, (30, 3))
    dt = rng.uniform(-2, 2, (30, 3))
    h = 1e-6
    Rd = (Rref(t + h * dt) - Rref(t - h * dt)) / (2 * h)
    W = Rd @ np.transpose(Rref(t), (0, 2, 1))
    w_fd = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], -1)
    np.testing.assert_allclose(W + np.transpose(W, (0, 2, 1)), 0, atol=1e-8)  # skew
    np.testing.assert_allclose(np.einsum("nij,nj->ni", E(t), dt), w_fd, atol=1e-8)


# --------------------------------------------------------------------------- inverse kinematics

def test_lengths_units_and_stroke_match_direct_formula(kin, platform, rng):
    qU, qB = random_pairs(platform, rng, 500)
    ref = ref_legs(platform, qU, qB)
    out = kin.inverse(qU, qB)
    np.testing.assert_allclose(out.length, ref["length"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(out.unit, ref["unit"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(out.stroke, ref["length"] - platform.min_length, atol=1e-14)
    fast = kin.legs(qU, qB)
    np.testing.assert_allclose(fast.length, ref["length"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(fast.stroke, out.stroke, rtol=0, atol=1e-14)


def test_joint_angles_match_reference_and_rebuild_the_leg(kin, platform, rng):
    qU, qB = random_pairs(platform, rng, 500, span_mm=60, span_deg=12)
    ref = ref_legs(platform, qU, qB)
    for out in (kin.inverse(qU, qB), kin.legs(qU, qB)):
        np.testing.assert_allclose(out.psi, ref["psi"], atol=1e-12)
        np.testing.assert_allclose(out.gamma, ref["gamma"], atol=1e-12)
        # acos loses accuracy near 0 (~1e-8 rad); the package's atan2 form does not
        np.testing.assert_allclose(out.tilt, ref["tilt"], atol=1e-7)
    out = kin.legs(qU, qB)
    # R_fi = R_B Rz(alpha_Bi) Rx(psi) Ry(gamma) built from the returned angles: its z axis is e_i
    RB = R_lower_ref(qB[:, 3:])
    a = np.asarray(platform.anchors_lower)
    for i in range(6):
        Rz = Rotation.from_euler("z", np.full((len(qU), 1), a[i])).as_matrix()
        Rx = Rotation.from_euler("x", out.psi[:, i:i + 1]).as_matrix()
        Ry = Rotation.from_euler("y", out.gamma[:, i:i + 1]).as_matrix()
        Rf = RB @ Rz @ Rx @ Ry
        np.testing.assert_allclose(Rf[:, :, 2], ref["unit"][:, i], atol=1e-13)
    # the workspace sampled here is inside the joint limits' order of magnitude
    assert np.max(np.abs(out.psi)) < 60 * DEG and np.max(out.tilt) < 60 * DEG


def test_fast_path_equals_full_ik_everywhere(kin, platform, rng):
    """legs() uses a cheaper arrangement of the same formulas: equal to rounding, also far
    outside the workspace (upper platform below the base: psi near +-180 deg, tilt > 90 deg)."""
    qU, qB = random_pairs(platform, rng, 400, span_mm=300, span_deg=60)
    qU[200:, 2] *= -1   # mirror half of the poses below the base
    ref = ref_legs(platform, qU, qB)
    fast, full = kin.legs(qU, qB), kin.inverse(qU, qB)
    assert np.max(np.abs(ref["psi"][200:])) > 170 * DEG and np.max(ref["tilt"]) > 100 * DEG
    for f in ("length", "stroke", "psi", "gamma", "tilt"):
        np.testing.assert_allclose(getattr(fast, f), getattr(full, f), rtol=0, atol=2e-14,
                                   err_msg=f)
    d = np.abs(fast.psi - ref["psi"])
    np.testing.assert_allclose(np.minimum(d, 2 * np.pi - d), 0, atol=1e-12)  # +-pi wrap


def test_tilt_is_angle_to_upper_normal_even_when_small(kin, platform):
    """At the home pose the tilt equals the (exact) leg inclination from vertical."""
    home = platform.home_pose()
    out = kin.legs(home)
    chord = np.linalg.norm(platform.upper_points[:, :2] - platform.lower_points[:, :2], axis=1)
    np.testing.assert_allclose(out.tilt, np.arctan2(chord, home[2]), atol=1e-14)
    # a tiny tilt: upper anchor straight above the lower anchor, to 1e-9 rad
    # (such a platform is singular at home, so Platform refuses it: the fast-path
    # expression is evaluated directly on a stand-in geometry)
    import casadi as ca
    from types import SimpleNamespace
    from stewart_plan.kinematics import fast_leg_expressions
    pp = Platform.paper()
    p = SimpleNamespace(upper_points=pp.lower_points, lower_points=pp.lower_points,
                        anchors_lower=pp.anchors_lower, min_length=pp.min_length)
    qU, qB = ca.SX.sym("qU", 6), ca.SX.sym("qB", 6)
    f = ca.Function("f", [qU, qB], [fast_leg_expressions(p, qU, qB)["tilt"]])
    q = np.array([0, 0, 0.5, 0, 0, 0.0])
    q[3] = 1e-9  # roll the upper platform: every leg stays vertical-ish, normal tilts by 1e-9
    t = np.asarray(f(q, np.zeros(6))).ravel()
    assert np.all(t > 0) and np.all(t < 2e-9)


def test_unit_vector_fixed_base_paper_eq14(kin, platform, rng):
    """Base at rest: e_i = (p_U + R_U P_i - O_i) / l_i, and paper eq. 14,
    e_i = (c_a s_g + s_a s_p c_g, s_a s_g - c_a s_p c_g, c_p c_g) with a = alpha_Bi,
    i.e. the z axis of Rz(alpha_Bi) Rx(psi) Ry(gamma)."""
    qU, _ = random_pairs(platform, rng, 300)
    out = kin.inverse(qU)          # lower=None: base at rest at the origin
    RU = R_upper_ref(qU[:, 3:])
    r = qU[:, None, :3] + np.einsum("nij,kj->nki", RU, platform.upper_points) - platform.lower_points
    np.testing.assert_allclose(out.unit, r / np.linalg.norm(r, axis=-1)[..., None], atol=1e-14)
    a = np.asarray(platform.anchors_lower)
    sp, cp, sg, cg = np.sin(out.psi), np.cos(out.psi), np.sin(out.gamma), np.cos(out.gamma)
    eq14 = np.stack([np.cos(a) * sg + np.sin(a) * sp * cg,
                     np.sin(a) * sg - np.cos(a) * sp * cg,
                     cp * cg], -1)
    np.testing.assert_allclose(out.unit, eq14, atol=1e-13)


def test_jacobians_match_central_differences(kin, platform, rng):
    qU, qB = random_pairs(platform, rng, 40, span_mm=50, span_deg=10)
    JU_fd, JB_fd = fd_jacobians(platform, qU, qB)
    out = kin.inverse(qU, qB)
    np.testing.assert_allclose(out.jacobian_upper, JU_fd, atol=2e-8)
    np.testing.assert_allclose(out.jacobian_lower, JB_fd, atol=2e-8)
    # leg speeds = J_U dq_U + J_B dq_B (the layout [k, i, j] = d l_i / d q_j)
    dqU, dqB = rng.normal(size=(40, 6)), rng.normal(size=(40, 6))
    v = kin.inverse(qU, qB, dqU, dqB).velocity
    np.testing.assert_allclose(v, np.einsum("nij,nj->ni", JU_fd, dqU)
                               + np.einsum("nij,nj->ni", JB_fd, dqB), atol=1e-7)


def test_leg_speeds_match_rigid_body_velocity(kin, platform, rng):
    qU, qB = random_pairs(platform, rng, 300, span_mm=50, span_deg=10)
    dqU = rng.normal(size=(300, 6)) * [0.1, 0.1, 0.1, 0.5, 0.5, 0.5]
    dqB = rng.normal(size=(300, 6)) * [0.1, 0.1, 0.1, 0.5, 0.5, 0.5]
    out = kin.inverse(qU, qB, dqU, dqB)
    np.testing.assert_allclose(out.velocity, ref_speeds(platform, qU, qB, dqU, dqB), atol=1e-14)
    # upper rates alone, lower rates alone
    np.testing.assert_allclose(kin.inverse(qU, qB, upper_rate=dqU).velocity,
                               ref_speeds(platform, qU, qB, dqU, 0 * dqB), atol=1e-14)
    np.testing.assert_allclose(kin.inverse(qU, qB, lower_rate=dqB).velocity,
                               ref_speeds(platform, qU, qB, 0 * dqU, dqB), atol=1e-14)


def _trajectory(platform, t):
    """Smooth q(t) of both platforms with analytic rates and accelerations."""
    t = np.asarray(t)[:, None]
    A_U = np.array([0.02, -0.015, 0.01, 4 * DEG, -3 * DEG, 5 * DEG])
    A_B = np.array([-0.01, 0.02, 0.015, 3 * DEG, 5 * DEG, -4 * DEG])
    wU = 2 * np.pi * np.array([0.7, 0.5, 1.1, 0.9, 0.6, 0.4])
    wB = 2 * np.pi * np.array([0.3, 0.8, 0.5, 0.7, 1.0, 0.2])
    phU, phB = np.arange(6) * 0.7, np.arange(6) * 1.3
    qU = platform.home_pose() + A_U * np.sin(wU * t + phU)
    dqU = A_U * wU * np.cos(wU * t + phU)
    ddqU = -A_U * wU ** 2 * np.sin(wU * t + phU)
    qB = A_B * np.sin(wB * t + phB)
    dqB = A_B * wB * np.cos(wB * t + phB)
    ddqB = -A_B * wB ** 2 * np.sin(wB * t + phB)
    return qU, qB, dqU, dqB, ddqU, ddqB


def test_accelerations_match_differences_of_speeds(kin, platform):
    t = np.linspace(0, 3, 61)
    h = 1e-5
    out = kin.inverse(*_trajectory(platform, t))
    # speeds along the trajectory from the independent rigid-body formula, at t +- h
    vp = ref_speeds(platform, *_trajectory(platform, t + h)[:4])
    vm = ref_speeds(platform, *_trajectory(platform, t - h)[:4])
    a_fd = (vp - vm) / (2 * h)
    assert np.max(np.abs(a_fd)) > 0.1  # a trajectory that actually accelerates the legs
    np.testing.assert_allclose(out.acceleration, a_fd, atol=1e-7)
    # and the speeds are the derivative of the lengths
    lp = ref_legs(platform, *_trajectory(platform, t + h)[:2])["length"]
    lm = ref_legs(platform, *_trajectory(platform, t - h)[:2])["length"]
    np.testing.assert_allclose(out.velocity, (lp - lm) / (2 * h), atol=1e-8)


def test_conditioning_matches_svd_of_fd_jacobian(kin, platform, rng):
    qU, qB = random_pairs(platform, rng, 30, span_mm=50, span_deg=10)
    JU_fd, _ = fd_jacobians(platform, qU, qB)
    J = JU_fd.copy()
    J[..., 3:] /= platform.radius_upper  # rotations scaled to lengths at the anchors
    s = np.linalg.svd(J, compute_uv=False)
    out = kin.inverse(qU, qB)
    np.testing.assert_allclose(out.conditioning, s[:, -1] / s[:, 0], rtol=1e-6)
    assert np.all((out.conditioning > 0) & (out.conditioning <= 1))


def test_single_pose_drops_the_leading_axis(kin, platform):
    home = platform.home_pose()
    s = kin.inverse(home, np.zeros(6), np.zeros(6))
    assert s.length.shape == (6,) and s.unit.shape == (6, 3)
    assert s.jacobian_upper.shape == (6, 6) and np.ndim(s.conditioning) == 0
    assert s.velocity.shape == (6,)
    assert kin.legs(home).psi.shape == (6,)
    n = kin.inverse(home[None], None)
    assert n.length.shape == (1, 6) and n.velocity is None
    np.testing.assert_array_equal(n.length[0], s.length)
    # one upper pose against a moving base broadcasts
    qB = np.zeros((4, 6))
    qB[:, 2] = [0, 0.001, 0.002, 0.003]
    b = kin.legs(home, qB)
    assert b.length.shape == (4, 6)
    np.testing.assert_allclose(b.length, ref_legs(platform, np.tile(home, (4, 1)), qB)["length"],
                               atol=1e-14)


# --------------------------------------------------------------------------- the paper's platform

def test_paper_platform_numbers(kin, platform):
    # l_min from the paper's lowest height and the anchors' horizontal chord (30 deg apart)
    P = 184 * np.array([np.cos(15 * DEG), np.sin(15 * DEG)])
    O = 184 * np.array([np.cos(45 * DEG), np.sin(45 * DEG)])
    l_min = np.hypot(415.705, np.linalg.norm(P - O))
    assert platform.min_length * 1e3 == pytest.approx(l_min, abs=1e-9)
    assert l_min == pytest.approx(426.477, abs=5e-4)
    home = platform.home_pose()
    assert home[2] * 1e3 == pytest.approx(492.349, abs=5e-4)
    np.testing.assert_allclose(kin.legs(home).stroke, platform.stroke / 2, atol=1e-12)
    lo, hi = platform.vertical_range()
    assert lo * 1e3 == pytest.approx(415.705, abs=1e-3)
    assert hi * 1e3 == pytest.approx(568.554, abs=1e-3)
    assert abs(hi * 1e3 - 568.565) < 0.02   # the paper's figure
    # the range ends are where the strokes hit 0 and S (checked through the IK)
    np.testing.assert_allclose(kin.legs([0, 0, lo, 0, 0, 0]).stroke, 0, atol=1e-12)
    np.testing.assert_allclose(kin.legs([0, 0, hi, 0, 0, 0]).stroke, platform.stroke, atol=1e-12)


# --------------------------------------------------------------------------- forward kinematics

def test_forward_round_trip_1000_random_poses(kin, platform, rng):
    qU, qB = random_pairs(platform, rng, 1500, span_mm=40, span_deg=8)
    D = kin.legs(qU, qB).stroke
    ok = np.all((D >= 0) & (D <= platform.stroke), axis=1)   # reachable: legs in stroke
    qU, qB = qU[ok][:1000], qB[ok][:1000]
    assert len(qU) == 1000
    L = ref_legs(platform, qU, qB)["length"]
    q = kin.forward(L, qB)
    assert q.shape == (1000, 6)
    assert np.max(np.abs(q - qU)) <= 1e-9


def test_forward_single_pose_and_custom_guess(kin, platform):
    home = platform.home_pose()
    L = ref_legs(platform, home, np.zeros(6))["length"][0]
    q = kin.forward(L)
    assert q.shape == (6,)
    np.testing.assert_allclose(q, home, atol=1e-10)
    # the mirror image below the base has the same leg lengths: a guess there finds it
    mirror = home * [1, 1, -1, 1, 1, 1]
    q2 = kin.forward(L, None, guess=mirror + [0.01, -0.01, 0.02, 0.02, 0.01, -0.01])
    np.testing.assert_allclose(q2, mirror, atol=1e-10)


def test_forward_unreachable_lengths_raise_solver_error(kin):
    # |l1 - l2| cannot exceed |P1 P2| + |O1 O2| (about 0.355 m) in any pose
    L = np.array([0.30, 0.80, 0.50, 0.50, 0.50, 0.50])
    with pytest.raises(SolverError, match="did not converge at sample 0") as exc:
        kin.forward(L)
    assert exc.value.status == "not_converged"
    with pytest.raises(StewartInputError, match="positive"):
        kin.forward(np.array([0.5, 0.5, 0.5, 0.5, 0.5, -0.1]))


# --------------------------------------------------------------------------- evaluation modes

def test_map_mode_agrees_with_compiled(kin, platform, rng):
    if kin.mode != "compiled":
        pytest.skip("no C compiler: compiled mode unavailable")
    qU, qB = random_pairs(platform, rng, 50)
    a, b = kin.legs(qU, qB), kin.legs(qU, qB, mode="map")
    for f in ("length", "stroke", "psi", "gamma", "tilt"):
        np.testing.assert_allclose(getattr(b, f), getattr(a, f), rtol=0, atol=1e-14)
    kmap = Kinematics(platform, mode="map")
    dq = rng.normal(size=(50, 6)) * 0.1
    x, y = kin.inverse(qU, qB, dq, dq, dq, dq), kmap.inverse(qU, qB, dq, dq, dq, dq)
    for f in ("length", "psi", "gamma", "tilt", "velocity", "acceleration", "unit",
              "jacobian_upper", "jacobian_lower", "conditioning"):
        np.testing.assert_allclose(getattr(y, f), getattr(x, f), rtol=0, atol=1e-12)


def test_jit_mode_agrees_with_compiled(kin, platform, rng):
    import shutil
    if shutil.which("gcc") is None and shutil.which("cc") is None:
        pytest.skip("no C compiler for CasADi's jit")
    qU, qB = random_pairs(platform, rng, 3)
    a, b = kin.legs(qU, qB), kin.legs(qU, qB, mode="jit")
    for f in ("length", "psi", "gamma", "tilt"):
        np.testing.assert_allclose(getattr(b, f), getattr(a, f), rtol=0, atol=1e-14)


def test_jit_mode_writes_nothing_into_the_working_folder(platform, rng, tmp_path,
                                                         monkeypatch):
    """CasADi's jit writes its C source and objects while the function lives: into the
    temporary folder, so a run killed meanwhile leaves none in the user's folder."""
    import os
    import shutil
    if shutil.which("gcc") is None and shutil.which("cc") is None:
        pytest.skip("no C compiler for CasADi's jit")
    monkeypatch.chdir(tmp_path)
    kin = Kinematics(platform)
    qU, qB = random_pairs(platform, rng, 3)
    kin.legs(qU, qB, mode="jit")
    assert kin._jit_maps                      # the jit function is alive
    assert os.listdir(tmp_path) == []


def test_bad_mode_is_an_input_error(platform):
    with pytest.raises(StewartInputError, match="mode"):
        Kinematics(platform, mode="fast")


# --------------------------------------------------------------------------- bad arrays

@pytest.mark.parametrize("call, match", [
    (lambda k: k.inverse(np.zeros(5)), "upper|pose"),
    (lambda k: k.inverse(np.zeros((3, 7))), "upper|pose"),
    (lambda k: k.inverse(np.zeros((3, 6)), np.zeros((4, 6))), "upper"),
    (lambda k: k.inverse(np.zeros((4, 6)), None, np.zeros((3, 6))), "upper_rate"),
    (lambda k: k.inverse(np.full(6, np.nan)), "NaN"),
    (lambda k: k.inverse([["a"] * 6]), "upper|pose"),
    (lambda k: k.legs(np.zeros((2, 3, 6))), "upper"),
    (lambda k: k.legs(np.zeros((3, 6)), np.zeros((4, 6))), "upper|lower"),
    (lambda k: k.legs(np.zeros(6), np.zeros(7)), "lower"),
    (lambda k: k.legs(np.array([0, 0, np.inf, 0, 0, 0])), "inf"),
    (lambda k: k.forward(np.zeros(5) + 0.5), "length"),
    (lambda k: k.forward(np.full((3, 6), 0.5), np.zeros((2, 6))), "lower"),
    (lambda k: k.forward(np.full(6, 0.5), None, guess=np.zeros(4)), "guess"),
])
def test_bad_array_shapes_raise_input_error(kin, call, match):
    with pytest.raises(StewartInputError, match=match) as exc:
        call(kin)
    assert "\n" not in str(exc.value)


# --------------------------------------------------------------------------- benchmark (no timing)

def test_numpy_baseline_of_the_benchmark_is_correct(platform, rng):
    """The benchmark's numpy baseline computes the same quantities (else the ratio is void)."""
    from stewart_plan.reference_ik import numpy_legs
    qU, qB = random_pairs(platform, rng, 200, span_mm=50, span_deg=10)
    ref = ref_legs(platform, qU, qB)
    out = numpy_legs(platform, qU, qB)
    for f in ("length", "psi", "gamma"):
        np.testing.assert_allclose(out[f], ref[f], atol=1e-13)
    np.testing.assert_allclose(out["stroke"], ref["length"] - platform.min_length, atol=1e-13)
    np.testing.assert_allclose(out["tilt"], ref["tilt"], atol=1e-7)


def test_bench_cli_quick_ik(tmp_path, capsys):
    import json
    from stewart_plan.cli import main
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--only", "ik", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "[ik]" in text and "numpy" in text and "compiled" in text and "ratio_to_numpy" in text
    rows = json.loads(out.read_text())["results"]["ik"]
    modes = {r["mode"]: r for r in rows}
    assert {"numpy", "map", "compiled"} <= set(modes)
    for r in rows:
        assert r["per_s"] > 0 and r["max_abs_diff"] < 1e-7   # every mode computes the same thing
    assert modes["numpy"]["ratio_to_numpy"] == 1.0
    # the geometry-constant build is the compiled row's baseline, with the same bits
    assert modes["compiled"]["same_as_constant"] == 1
    assert modes["compiled"]["time_over_constant"] == pytest.approx(
        modes["compiled"]["best_s"] / modes["compiled_constant"]["best_s"])


def test_bench_cli_rejects_unknown_section(capsys):
    from stewart_plan.cli import main
    assert main(["bench", "--quick", "--only", "ik,nope"]) == 2
    err = capsys.readouterr().err
    assert "nope" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_the_control_loops_lean_calls_give_inverse_and_forward_exactly(kin, platform, rng):
    """tick_inverse: inverse's leg quantities bit for bit; tick_forward: the pose whose
    lengths are the given ones (round trip to 1e-10 m), its joint angles and conditioning
    as inverse gives them there, and None where forward does not converge."""
    h = platform.home_pose()
    q = h + rng.normal(0, [0.02, 0.02, 0.02, 0.03, 0.03, 0.03], (2, 6))
    b = rng.normal(0, 0.02, (2, 6))
    rates = [rng.normal(0, 0.05, (2, 6)) for _ in range(4)]
    st = kin.inverse(q, b, *rates)
    for got, want in zip(kin.tick_inverse(q, b, *rates),
                         (st.length, st.psi, st.gamma, st.tilt, st.velocity, st.acceleration)):
        np.testing.assert_array_equal(got, want)
    L = kin.legs(q[0]).length
    pose, psi, gamma, tilt, cond = kin.tick_forward(L, h)
    np.testing.assert_allclose(kin.legs(pose).length, L, rtol=0, atol=1e-10)
    at = kin.inverse(pose)
    np.testing.assert_array_equal(psi, at.psi)
    np.testing.assert_array_equal(gamma, at.gamma)
    np.testing.assert_array_equal(tilt, at.tilt)
    assert cond == at.conditioning
    np.testing.assert_allclose(pose, q[0], rtol=0, atol=1e-9)
    # its conditioning (numpy's SVD gufunc on the one matrix) is the checked call's
    # (np.linalg.svd) bit for bit, across the workspace
    for pose_k in h + rng.normal(0, [0.04, 0.04, 0.03, 0.08, 0.08, 0.08], (20, 6)):
        got = kin.tick_forward(kin.legs(pose_k).length, h)
        assert got is not None and got[4] == kin.inverse(got[0]).conditioning
    bad = L * np.array([0.3, 3, 0.3, 3, 0.3, 3])
    with pytest.raises(SolverError):
        kin.forward(bad, None, guess=h)
    assert kin.tick_forward(bad, h) is None


def test_the_lean_calls_return_their_own_arrays_and_agree_with_the_casadi_forward(
        kin, platform, rng):
    """The lean calls' results are not the bound kernel's buffers (a second call leaves
    the first call's results as they were); the Newton of tick_forward lands on the pose
    CasADi's rootfinder (forward) finds, from guesses near and far, as the CasADi-mapped
    build's lean calls do."""
    h = platform.home_pose()
    q = h + rng.normal(0, [0.02, 0.02, 0.02, 0.03, 0.03, 0.03], (2, 6))
    z = np.zeros((2, 6))
    first = kin.tick_inverse(q, z, z, z, z, z)
    kept = [a.copy() for a in first]
    kin.tick_inverse(q + 0.01, z, z, z, z, z)
    for a, b in zip(first, kept):
        np.testing.assert_array_equal(a, b)
    mapped = Kinematics(platform, mode="map")
    for a, b in zip(mapped.tick_inverse(q, z, z, z, z, z), first):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    for k in range(6):
        pose = h + rng.normal(0, [0.03, 0.03, 0.02, 0.05, 0.05, 0.05])
        L = kin.legs(pose).length
        for guess in (h, pose + 1e-4):
            got = kin.tick_forward(L, guess)
            assert got is not None
            np.testing.assert_allclose(got[0], kin.forward(L, None, guess=guess), rtol=0,
                                       atol=1e-11)
            again = mapped.tick_forward(L, guess)
            np.testing.assert_allclose(got[0], again[0], rtol=0, atol=1e-11)
            np.testing.assert_allclose(got[4], again[4], rtol=1e-9)
