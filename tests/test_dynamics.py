"""Inverse dynamics (stewart_plan.dynamics) against formulations written here in numpy:

* Newton-Euler in the world frame: the payload's wrench, each leg's moment about its
  lower joint and its rod's axial balance (the classic UPS-leg elimination), with every
  acceleration from central differences of positions in time, for a moving base;
* statics: J_U^T F equals the gradient of the potential energy in the pose coordinates;
* the energy balance on a fixed base: sum F l' = d(KE + PE)/dt, both by differences;
* finite differences of the CasADi derivatives the planner takes;
* symmetric cases and the equivalence of a uniformly accelerated frame with gravity.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from stewart_plan.dynamics import (GRAVITY, Dynamics, dynamics_parameters, force_function)
from stewart_plan.errors import StewartInputError
from stewart_plan.geometry import Platform, platform_parameters
from stewart_plan.kinematics import Kinematics
from stewart_plan.payload import Payload
from stewart_plan.rotations import rot_lower_np, rot_upper_np

PAYLOAD = Payload(35.0, [0.02, -0.015, 0.06], [0.9, 1.3, 1.7, 0.05, -0.08, 0.03])
LEGS = dict(cylinder_mass=1.7, cylinder_com=0.11, cylinder_inertia=0.013, rod_mass=0.6,
            rod_com=0.14, rod_inertia=0.004)


def _motion(home, seed):
    """Closed-form sine motions of both platforms: q(t) for upper and lower (6,)."""
    rng = np.random.default_rng(seed)
    amp_u = np.r_[rng.uniform(-0.02, 0.02, 3), rng.uniform(-0.06, 0.06, 3)]
    amp_b = np.r_[rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.08, 0.08, 3)]
    wu, wb = rng.uniform(1.0, 4.0, 6), rng.uniform(1.0, 4.0, 6)
    pu, pb = rng.uniform(0, 2 * np.pi, 6), rng.uniform(0, 2 * np.pi, 6)

    def upper(t, k=0):
        s = [np.sin, np.cos, lambda x: -np.sin(x)][k](wu * t + pu)
        return (home if k == 0 else 0) + amp_u * wu ** k * s

    def lower(t, k=0):
        s = [np.sin, np.cos, lambda x: -np.sin(x)][k](wb * t + pb)
        return amp_b * wb ** k * s
    return upper, lower


def _bodies(p: Platform, pay: Payload, qU, qB):
    """Positions of every body (numpy, world frame) at one pose pair."""
    RU, RB = rot_upper_np(qU[3:]), rot_lower_np(qB[3:])
    A = qU[:3] + p.upper_points @ RU.T
    B = qB[:3] + p.lower_points @ RB.T
    r = A - B
    length = np.linalg.norm(r, axis=1)
    e = r / length[:, None]
    return dict(RU=RU, c=qU[:3] + RU @ pay.com_m, A=A, B=B, e=e, length=length,
                cc=B + p.cylinder_com * e, cr=A - p.rod_com * e)


def _derivatives(fun, t, h):
    """value, first and second central differences of fun(t) (a dict of arrays)."""
    m, x0, pl = fun(t - h), fun(t), fun(t + h)
    return ({k: x0[k] for k in x0}, {k: (pl[k] - m[k]) / (2 * h) for k in x0},
            {k: (pl[k] - 2 * x0[k] + m[k]) / h ** 2 for k in x0})


def newton_euler(p: Platform, pay: Payload, upper, lower, t, g=GRAVITY, h=1e-3):
    """Leg forces (6,) by Newton-Euler in {abs}: the legs' moments about their lower
    joints give the transverse joint forces at the top, the payload's six equations the
    axial ones, the rods' axial balance the actuator forces."""
    x, v, a = _derivatives(lambda s: _bodies(p, pay, upper(s), lower(s)), t, h)
    gv = np.array([0.0, 0.0, -g])
    R, dR, ddR = x["RU"], v["RU"], a["RU"]
    W = dR @ R.T
    w = np.array([W[2, 1], W[0, 2], W[1, 0]])
    Al = ddR @ R.T - W @ W
    alpha = 0.5 * np.array([Al[2, 1] - Al[1, 2], Al[0, 2] - Al[2, 0], Al[1, 0] - Al[0, 1]])
    Iw = R @ pay.inertia_kg_m2 @ R.T
    f_pay = pay.mass_kg * (a["c"] - gv)
    n_pay = Iw @ alpha + np.cross(w, Iw @ w)
    e, A, B, L = x["e"], x["A"], x["B"], x["length"]
    It = p.cylinder_inertia + p.rod_inertia
    M = (np.cross(x["cc"] - B, p.cylinder_mass * (a["cc"] - gv))
         + np.cross(x["cr"] - B, p.rod_mass * (a["cr"] - gv)) + It * np.cross(e, a["e"]))
    f_perp = -np.cross(e, M) / L[:, None]          # the top's force on leg i, across it
    arm = A - x["c"]
    # the legs' forces on the top are -(s_i e_i + f_perp_i)
    lhs = np.vstack([e.T, np.cross(arm, e).T])
    rhs = np.r_[-f_pay - f_perp.sum(0), -n_pay - np.cross(arm, f_perp).sum(0)]
    s = np.linalg.solve(lhs, rhs)
    return p.rod_mass * np.einsum("ij,ij->i", a["cr"] - gv, e) - s


def _energy(p, pay, upper, lower, t, g=GRAVITY, hv=1e-5):
    x, v, _ = _derivatives(lambda s: _bodies(p, pay, upper(s), lower(s)), t, hv)
    W = v["RU"] @ x["RU"].T
    w = np.array([W[2, 1], W[0, 2], W[1, 0]])
    Iw = x["RU"] @ pay.inertia_kg_m2 @ x["RU"].T
    ke = 0.5 * pay.mass_kg * v["c"] @ v["c"] + 0.5 * w @ Iw @ w
    ke += 0.5 * p.cylinder_mass * np.sum(v["cc"] ** 2) + 0.5 * p.rod_mass * np.sum(v["cr"] ** 2)
    ke += 0.5 * (p.cylinder_inertia + p.rod_inertia) * np.sum(v["e"] ** 2)
    pe = g * (pay.mass_kg * x["c"][2] + p.cylinder_mass * x["cc"][:, 2].sum()
              + p.rod_mass * x["cr"][:, 2].sum())
    return ke + pe


@pytest.fixture(scope="module")
def platform():
    return Platform.paper(**LEGS)


@pytest.fixture(scope="module")
def dyn(platform):
    return Dynamics(platform, PAYLOAD)


def _states(upper, lower, t):
    return [f(t, k) for k in range(3) for f in (upper, lower)]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_forces_are_newton_euler_of_the_bodies_on_a_moving_base(platform, dyn, seed):
    upper, lower = _motion(platform.home_pose(), seed)
    ts = np.linspace(0.0, 3.0, 7)
    qU, qB, dU, dB, aU, aB = (np.array([f(t, k) for t in ts]) for k in range(3)
                              for f in (upper, lower))
    got = dyn.leg_forces(qU, qB, dU, dB, aU, aB)
    want = np.array([newton_euler(platform, PAYLOAD, upper, lower, t) for t in ts])
    scale = np.max(np.abs(want))
    assert np.max(np.abs(got - want)) < 1e-6 * scale
    # the base's motion matters: the same top motion on a base at rest loads differently
    still = dyn.leg_forces(qU, np.zeros(6), dU, None, aU, None)
    assert np.max(np.abs(still - got)) > 1e-3 * scale


def test_massless_legs_carry_the_payloads_newton_euler_wrench(platform):
    p = platform.replace(cylinder_mass=0.0, rod_mass=0.0, cylinder_inertia=0.0,
                         rod_inertia=0.0)
    upper, lower = _motion(p.home_pose(), 5)
    d = Dynamics(p, PAYLOAD)
    for t in (0.3, 1.7):
        got = d.leg_forces(*_states(upper, lower, t))
        want = newton_euler(p, PAYLOAD, upper, lower, t)
        assert np.max(np.abs(got - want)) < 1e-6 * np.max(np.abs(want))


def test_the_top_held_still_while_the_deck_moves_loads_the_legs(platform, dyn):
    """The upper pose fixed in the world, the base heaving, rolling and pitching: the
    legs' own inertia changes the forces, as Newton-Euler in {abs} says."""
    home = platform.home_pose()
    _, lower = _motion(home, 3)

    def upper(t, k=0):
        return home if k == 0 else np.zeros(6)
    ts = np.linspace(0.2, 2.0, 5)
    got = np.array([dyn.leg_forces(upper(t), lower(t), None, lower(t, 1), None,
                                   lower(t, 2)) for t in ts])
    want = np.array([newton_euler(platform, PAYLOAD, upper, lower, t) for t in ts])
    assert np.max(np.abs(got - want)) < 1e-6 * np.max(np.abs(want))
    static = np.array([dyn.leg_forces(upper(t), lower(t)) for t in ts])
    assert np.max(np.abs(got - static)) > 0.05       # N: the deck's motion shows


def test_statics_is_the_transposed_jacobian_against_the_potentials_gradient(platform):
    """At rest J_U^T F = dV/dq_U (the potential energy of payload and legs, by central
    differences in the pose coordinates); J_U from the kinematics."""
    d = Dynamics(platform, PAYLOAD)
    kin = Kinematics(platform)
    rng = np.random.default_rng(4)
    for _ in range(4):
        qU = platform.home_pose() + np.r_[rng.uniform(-0.02, 0.02, 3),
                                          rng.uniform(-0.1, 0.1, 3)]
        qB = np.r_[rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.1, 0.1, 3)]

        def V(q):
            b = _bodies(platform, PAYLOAD, q, qB)
            return GRAVITY * (PAYLOAD.mass_kg * b["c"][2] + platform.cylinder_mass *
                              b["cc"][:, 2].sum() + platform.rod_mass * b["cr"][:, 2].sum())
        h = 1e-6
        grad = np.array([(V(qU + h * np.eye(6)[j]) - V(qU - h * np.eye(6)[j])) / (2 * h)
                         for j in range(6)])
        J = kin.inverse(qU, qB).jacobian_upper
        F = d.leg_forces(qU, qB)
        assert np.max(np.abs(J.T @ F - grad)) < 1e-6 * np.max(np.abs(grad))
        assert np.max(np.abs(F - np.linalg.solve(J.T, grad))) < 1e-6 * np.max(np.abs(F))


@pytest.mark.parametrize("seed", [0, 7])
def test_energy_balance_on_a_fixed_base(platform, dyn, seed):
    upper, _ = _motion(platform.home_pose(), seed)

    def lower(t, k=0):
        return np.zeros(6)
    h = 1e-3
    for t in (0.4, 1.1, 2.5):
        loads = dyn.loads(upper(t), None, upper(t, 1), None, upper(t, 2), None)
        power = loads.power.sum()
        dE = (_energy(platform, PAYLOAD, upper, lower, t + h)
              - _energy(platform, PAYLOAD, upper, lower, t - h)) / (2 * h)
        scale = np.sum(np.abs(loads.power))
        assert abs(power - dE) < 2e-5 * scale + 1e-6


def test_powers_are_forces_times_the_kinematics_leg_speeds(platform, dyn):
    upper, lower = _motion(platform.home_pose(), 9)
    ts = np.linspace(0, 2, 11)
    s = [np.array([f(t, k) for t in ts]) for k in range(3) for f in (upper, lower)]
    v = Kinematics(platform).inverse(*s).velocity
    loads = dyn.loads(*s)
    assert np.allclose(loads.velocity, v, rtol=1e-12, atol=1e-14)
    assert np.array_equal(dyn.leg_powers(*s), loads.force * loads.velocity)
    assert np.allclose(loads.total_power, np.maximum(loads.power, 0).sum(1))


def test_the_casadi_derivatives_are_the_finite_differences(platform):
    f = force_function()
    x = ca.SX.sym("x", 36)
    args = [x[6 * k:6 * k + 6] for k in range(6)]
    p, d = platform_parameters(platform), dynamics_parameters(platform, PAYLOAD)
    F = f(*args, p, d)
    jac = ca.Function("dF", [x], [ca.jacobian(F, x)])
    rng = np.random.default_rng(1)
    x0 = np.r_[platform.home_pose() + rng.uniform(-0.01, 0.01, 6), rng.uniform(-0.05, 0.05, 6),
               rng.uniform(-0.1, 0.1, 24)]
    J = np.asarray(jac(x0))
    fn = ca.Function("F", [x], [F])
    h = 1e-6
    fd = np.column_stack([(np.asarray(fn(x0 + h * e)) - np.asarray(fn(x0 - h * e))).ravel()
                          / (2 * h) for e in np.eye(36)])
    assert np.max(np.abs(J - fd)) < 1e-5 * np.max(np.abs(J))
    # the function is the one the class evaluates
    dd = Dynamics(platform, PAYLOAD)
    got = dd.leg_forces(*[x0[6 * k:6 * k + 6] for k in range(6)])
    assert np.allclose(got, np.asarray(fn(x0)).ravel(), rtol=1e-12, atol=1e-9)


def test_pure_heave_of_a_centred_payload_loads_every_leg_alike(platform):
    pay = Payload(50.0, [0.0, 0.0, 0.08], [2.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    d = Dynamics(platform, pay)
    home = platform.home_pose()
    for z, vz, az in ((0.0, 0.0, 0.0), (0.03, 0.1, 2.0), (-0.04, -0.2, -3.0)):
        F = d.leg_forces(home + [0, 0, z, 0, 0, 0], None, [0, 0, vz, 0, 0, 0], None,
                         [0, 0, az, 0, 0, 0])
        assert np.ptp(F) < 1e-9 * np.max(np.abs(F))
    # statics with massless legs: each carries a sixth of the weight along its axis
    p0 = Platform.preset("none")
    F = Dynamics(p0, pay).leg_forces(home)
    e_z = Kinematics(p0).inverse(home).unit[:, 2]
    assert np.allclose(F * e_z, pay.mass_kg * GRAVITY / 6, rtol=1e-12)


def test_a_uniformly_accelerated_frame_is_gravity(platform, dyn):
    """Both platforms translating together with acceleration a: the forces of a frame at
    rest under gravity g + a (no rotation, so every body accelerates alike)."""
    home = platform.home_pose()
    offset = np.array([0.01, -0.02, 0.005, 0.0, 0.0, 0.0])
    qB = offset
    qU = home + offset
    acc = np.array([0.0, 0.0, 2.5, 0.0, 0.0, 0.0])
    moving = dyn.leg_forces(qU, qB, [0.1, 0.2, -0.3, 0, 0, 0], [0.1, 0.2, -0.3, 0, 0, 0],
                            acc, acc)
    heavier = Dynamics(platform, PAYLOAD, gravity=GRAVITY + 2.5).leg_forces(qU, qB)
    assert np.allclose(moving, heavier, rtol=1e-12, atol=1e-9)


def test_push_is_positive_whatever_the_leg_moves(platform):
    """Holding a weight up is a push; pulling the top down faster than gravity is a pull,
    on legs that extend or retract alike."""
    d = Dynamics(platform, Payload(10.0))
    home = platform.home_pose()
    for vz in (-0.1, 0.0, 0.1):
        assert np.all(d.leg_forces(home, None, [0, 0, vz, 0, 0, 0]) > 0)
        assert np.all(d.leg_forces(home, None, [0, 0, vz, 0, 0, 0], None,
                                   [0, 0, -3 * GRAVITY, 0, 0, 0]) < 0)


def test_trajectories_and_single_samples_agree_and_shapes_follow_the_kinematics(dyn,
                                                                             platform):
    upper, lower = _motion(platform.home_pose(), 2)
    ts = np.linspace(0, 1, 5)
    s = [np.array([f(t, k) for t in ts]) for k in range(3) for f in (upper, lower)]
    many = dyn.leg_forces(*s)
    assert many.shape == (5, 6)
    one = dyn.leg_forces(*[a[3] for a in s])
    assert one.shape == (6,)
    assert np.array_equal(one, many[3])
    mapped = Dynamics(platform, PAYLOAD, mode="map").leg_forces(*s)
    assert np.allclose(mapped, many, rtol=1e-12, atol=1e-9)
    with pytest.raises(StewartInputError, match="upper_rate"):
        dyn.leg_forces(s[0], s[1], np.zeros((3, 6)))


@pytest.mark.parametrize("text,key,what", [
    ("mass_kg = -1.0", "mass_kg", ">= 0"),
    ("mass_kg = 5.0\ninertia_kg_m2 = [1.0, -1.0, 1.0, 0.0, 0.0, 0.0]", "inertia_kg_m2",
     "positive semidefinite"),
    ("mass_kg = 5.0\ninertia_kg_m2 = [1.0, 1.0, 3.0, 0.0, 0.0, 0.0]", "inertia_kg_m2",
     "triangle inequality"),
    ("mass_kg = 5.0\ninertia_kg_m2 = [1.0, 1.0, 1.0, 2.0, 0.0, 0.0]", "inertia_kg_m2",
     "positive semidefinite"),
    ("mass_kg = 5.0\ncom_m = [0.0, 0.0, 1e4]", "com_m", ""),
    ("mass_kg = 5.0\ncom_m = [0.0, 0.0]", "com_m", "3 numbers"),
    ("mass = 5.0", "mass", ""),
])
def test_bad_payloads_name_the_file_and_key(tmp_path, text, key, what):
    f = tmp_path / "pay.toml"
    f.write_text("[payload]\n" + text + "\n")
    with pytest.raises(StewartInputError) as exc:
        Payload.from_toml(f)
    msg = str(exc.value)
    assert str(f) in msg and key in msg and what in msg


def test_a_payload_file_reads_the_tensors_own_entries(tmp_path):
    f = tmp_path / "pay.toml"
    f.write_text("[payload]\nmass_kg = 12.0\ncom_m = [0.1, 0.0, 0.2]\n"
                 "inertia_kg_m2 = [2.0, 3.0, 4.0, 0.1, -0.2, 0.3]\n")
    pay = Payload.from_toml(f)
    assert pay.mass_kg == 12.0 and pay.com_m.tolist() == [0.1, 0.0, 0.2]
    assert pay.inertia_kg_m2.tolist() == [[2.0, 0.1, -0.2], [0.1, 3.0, 0.3],
                                          [-0.2, 0.3, 4.0]]
    assert Payload.from_mapping(pay.to_dict()) == pay
    assert Payload.from_toml(tmp_path / "pay.toml") == pay


def test_platform_keys_fill_the_legs_and_limits(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[platform]\npreset = \"none\"\ncylinder_mass_kg = 3.0\nrod_com_m = 0.2\n"
                 "max_push_force_N = 900.0\n")
    p = Platform.from_toml(f)
    assert (p.cylinder_mass, p.rod_com, p.rod_mass, p.max_push_force, p.max_pull_force) == \
        (3.0, 0.2, 0.0, 900.0, None)
    f.write_text("[platform]\nrod_mass_kg = -1.0\n")
    with pytest.raises(StewartInputError, match=r"p.toml.*rod_mass_kg"):
        Platform.from_toml(f)
    off = Platform.preset("offshore")
    assert off.name == "offshore" and 5.5 <= 2 * off.radius_lower <= 6.5
    assert 1.8 <= off.stroke <= 2.2
    assert Platform.from_mapping({"preset": "offshore"}) == off
