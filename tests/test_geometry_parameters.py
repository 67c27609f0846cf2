"""The geometry as the compiled kernels' parameters: one build for every platform, the
numbers of the geometry-constant build, and each platform's own kinematics.

The references are independent of the package's kinematics: the benchmark's plain-numpy
IK (``reference_ik.numpy_legs``, itself checked against scipy in test_kinematics), the leg
vector written out from its definition, and central differences.
"""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stewart_plan import cbuild
from stewart_plan.bench import random_pose_pairs
from stewart_plan.errors import StewartInputError
from stewart_plan.geometry import (N_PARAMETERS, PARAMETER_BLOCKS, Platform, parameter_slices,
                                   platform_parameters)
from stewart_plan.kinematics import Kinematics
from stewart_plan.planner.rows import KnotModel
from stewart_plan.reference_ik import numpy_legs

#: a platform unlike the paper's in every number the kernels read: radii, both anchor
#: sets (no symmetry), the shortest leg
SKEWED = Platform.paper(radius_upper=0.151, radius_lower=0.213, min_length=0.452,
                        anchors_upper=tuple(np.radians([12, 99, 140, 221, 262, 338])),
                        anchors_lower=tuple(np.radians([41, 79, 160, 199, 281, 322])),
                        name="skewed")
FIELDS = ("length", "stroke", "psi", "gamma", "tilt")


def _states(platform, n, rng):
    """Upper states (n, 18) near home, base states (n, 18), both moving."""
    Y = np.zeros((n, 18))
    Y[:, :6] = platform.home_pose() + 0.02 * rng.standard_normal((n, 6))
    Y[:, 6:] = 0.1 * rng.standard_normal((n, 12))
    return Y, 0.02 * rng.standard_normal((n, 18))


def test_parameter_vector_holds_the_documented_blocks():
    """p is the blocks of PARAMETER_BLOCKS end to end, each the platform's numbers."""
    p = platform_parameters(SKEWED)
    sl = parameter_slices()
    assert p.shape == (N_PARAMETERS,) == (sum(b[1] for b in PARAMETER_BLOCKS),)
    assert [sl[b[0]].start for b in PARAMETER_BLOCKS] == \
        list(np.cumsum([0] + [b[1] for b in PARAMETER_BLOCKS])[:-1])
    a_u, a_b = np.asarray(SKEWED.anchors_upper), np.asarray(SKEWED.anchors_lower)
    np.testing.assert_allclose(p[sl["upper_xy"]].reshape(6, 2),
                               0.151 * np.stack([np.cos(a_u), np.sin(a_u)], 1), rtol=1e-15)
    np.testing.assert_allclose(p[sl["lower_xy"]].reshape(6, 2),
                               0.213 * np.stack([np.cos(a_b), np.sin(a_b)], 1), rtol=1e-15)
    np.testing.assert_allclose(p[sl["lower_axes"]].reshape(6, 2),
                               np.stack([np.cos(a_b), np.sin(a_b)], 1), rtol=1e-15)
    assert p[sl["min_length"]][0] == 0.452
    assert not np.array_equal(p, platform_parameters(Platform.paper()))


def test_two_geometries_share_one_compiled_library(tmp_path, monkeypatch):
    """In an empty kernel cache, the IK of two platforms (other radii, other anchor
    angles) compiles once: one library, one compiler run; the second platform's kernels
    are the first's."""
    monkeypatch.setenv("STEWART_PLAN_CACHE", str(tmp_path))
    runs = []
    compile_ = cbuild.compile_library

    def counted(*args, **kw):
        runs.append(args[3])                     # the tag
        return compile_(*args, **kw)

    monkeypatch.setattr(cbuild, "compile_library", counted)
    a = Kinematics(Platform.paper(), mode="compiled")
    b = Kinematics(SKEWED, mode="compiled")
    c = Kinematics(Platform.paper(radius_upper=0.17, radius_lower=0.17), mode="compiled")
    assert runs == ["sp_kin"]
    assert len(list(tmp_path.glob("sp_kin*.so"))) == 1
    assert a.kernels["sp_legs_fast"]._lib is b.kernels["sp_legs_fast"]._lib \
        is c.kernels["sp_legs_fast"]._lib
    # each Kinematics has kernels of its own (their threads are its own)
    b.kernels["sp_legs_fast"].threads = 1
    assert a.kernels["sp_legs_fast"].threads == 0


@pytest.mark.parametrize("joint_model", ["paper", "hardware"])
def test_knot_model_source_does_not_depend_on_the_geometry(monkeypatch, joint_model):
    """The knot model's kernels are generated from the same C source for every platform
    of a joint model (so the source-keyed cache holds one library for them all)."""
    built = []
    build = cbuild.build_library

    def recorded(src, tag, *args, **kw):
        built.append((tag, src))
        return build(src, tag, *args, **kw)

    monkeypatch.setattr(cbuild, "build_library", recorded)
    for p in (Platform.paper(), SKEWED):
        monkeypatch.setattr(cbuild, "KERNEL_LIBS", {})      # generate the source again
        KnotModel(p.with_joint_model(joint_model))
    built = [b for b in built if b[0].startswith("sp_plan_")]   # (the dynamics' own kernel aside)
    assert len(built) == 2
    # one tag per joint model (and set of force blocks: the paper preset's three, "_flt")
    assert {t for t, _ in built} == {"sp_plan_" + ("p" if joint_model == "paper" else "h")
                                     + "_flt"}
    assert built[0][1] == built[1][1] and "sp_knot_g" in built[0][1]


def test_second_geometry_matches_numpy_and_the_direct_formula(rng):
    """The shared kernels at SKEWED's parameters: the fast path equals the numpy IK and
    the full path's lengths the leg vector's norm, its Jacobian central differences."""
    kin = Kinematics(SKEWED, mode="compiled")
    qU, qB = random_pose_pairs(SKEWED, 257, seed=3)
    got = kin.legs(qU, qB)
    ref = numpy_legs(SKEWED, qU, qB)
    for k in FIELDS:
        np.testing.assert_allclose(getattr(got, k), ref[k], rtol=0, atol=1e-12, err_msg=k)
    full = kin.inverse(qU, qB)
    RU = Rotation.from_euler("XYZ", qU[:, 3:]).as_matrix()
    RB = Rotation.from_euler("ZYX", qB[:, 3:][:, ::-1]).as_matrix()
    r = (qU[:, None, :3] + np.einsum("nij,kj->nki", RU, SKEWED.upper_points)
         - qB[:, None, :3] - np.einsum("nij,kj->nki", RB, SKEWED.lower_points))
    np.testing.assert_allclose(full.length, np.linalg.norm(r, axis=-1), rtol=0, atol=1e-14)
    np.testing.assert_allclose(full.stroke, np.linalg.norm(r, axis=-1) - 0.452, atol=1e-14)
    h = 1e-6
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        fd = (kin.legs(qU[:5] + dq, qB[:5]).length - kin.legs(qU[:5] - dq, qB[:5]).length) / (2 * h)
        np.testing.assert_allclose(full.jacobian_upper[:5, :, j], fd, atol=1e-8)
    # and it is not the paper's answer
    assert np.max(np.abs(got.length - Kinematics(Platform.paper()).legs(qU, qB).length)) > 1e-3


@pytest.mark.parametrize("mode", ["compiled", "map"])
def test_parameters_give_the_bits_of_the_geometry_constant_build(mode, rng):
    """Every IK output of the shared kernels equals the geometry-constant build's (the
    platform's numbers compiled in) bit for bit, for a platform other than the paper's."""
    par = Kinematics(SKEWED, mode=mode)
    con = Kinematics(SKEWED, mode=mode, geometry="constant")
    assert (par.geometry, con.geometry) == ("parameter", "constant")
    qU, qB = random_pose_pairs(SKEWED, 101, seed=5)
    rates = [0.1 * rng.standard_normal((101, 6)) for _ in range(4)]
    a, b = par.legs(qU, qB), con.legs(qU, qB)
    for k in FIELDS:
        assert getattr(a, k).tobytes() == getattr(b, k).tobytes(), k
    a, b = par.inverse(qU, qB, *rates), con.inverse(qU, qB, *rates)
    for k in ("length", "psi", "gamma", "tilt", "velocity", "acceleration", "unit",
              "jacobian_upper", "jacobian_lower"):
        assert getattr(a, k).tobytes() == getattr(b, k).tobytes(), k
    q = par.forward(a.length[:7], qB[:7])
    np.testing.assert_allclose(q, qU[:7], atol=1e-10)
    np.testing.assert_allclose(q, con.forward(a.length[:7], qB[:7]), rtol=0, atol=1e-12)


def test_knot_model_at_the_parameters_is_the_constant_build_and_plans_alike(rng):
    """The knot model's rows and Jacobians at SKEWED's parameters are the constant
    build's bits (hardware joints: with the tilt rows), its rows the IK's, and a plan
    with either build is the same plan."""
    import tomllib

    from stewart_plan.bench import BENCH_PROBLEM_TOML
    from stewart_plan.pipeline import plan_problem
    from stewart_plan.planner.rows import knot_model, use_knot_model
    from stewart_plan.problem import parse_problem
    p = SKEWED.with_joint_model("hardware")
    par, con = KnotModel(p), KnotModel(p, geometry="constant")
    Y, B = _states(p, 23, rng)
    for x, y in zip(par(Y, B), con(Y, B)):
        assert x.tobytes() == y.tobytes()
    assert par.values(Y, B).tobytes() == con.values(Y, B).tobytes()
    assert par.length_jacobian(Y, B).tobytes() == con.length_jacobian(Y, B).tobytes()
    legs = Kinematics(p).inverse(Y[:, :6], B[:, :6], Y[:, 6:12], B[:, 6:12], Y[:, 12:],
                                 B[:, 12:])
    g = par.values(Y, B)
    rows = par.rows
    for name, v in (("length", legs.length), ("psi", legs.psi), ("gamma", legs.gamma),
                    ("speed", legs.velocity), ("accel", legs.acceleration),
                    ("cos_tilt", np.cos(legs.tilt))):
        np.testing.assert_allclose(g[:, rows[name].cols], v, rtol=0, atol=1e-12, err_msg=name)

    data = tomllib.loads(BENCH_PROBLEM_TOML)
    data["base"]["duration_s"] = 3.0
    data["platform"] = {"radius_upper_mm": 151, "radius_lower_mm": 213,
                        "min_length_mm": 452, "joint_model": "hardware",
                        "anchors_upper_deg": [12, 99, 140, 221, 262, 338],
                        "anchors_lower_deg": [41, 79, 160, 199, 281, 322]}
    pr = parse_problem(data, "skewed")
    assert np.array_equal(platform_parameters(pr.platform), platform_parameters(p))
    a = plan_problem(pr, Kinematics(pr.platform), with_baseline=False)
    with use_knot_model(KnotModel(pr.platform, geometry="constant")) as m:
        assert knot_model(pr.platform) is m
        b = plan_problem(pr, Kinematics(pr.platform, geometry="constant"), with_baseline=False)
    assert knot_model(pr.platform) is not m
    assert a.plan.upper.tobytes() == b.plan.upper.tobytes()
    assert a.check.feasible


def test_shared_input_is_one_row(rng):
    """A kernel's parameter input is one row: (n_p,) or (1, n_p); anything else is refused."""
    kin = Kinematics(SKEWED, mode="compiled")
    ker = kin.kernels["sp_legs_fast"]
    qU, qB = random_pose_pairs(SKEWED, 9, seed=1)
    p = platform_parameters(SKEWED)
    one = ker(qU, qB, p)
    assert all(x.tobytes() == y.tobytes() for x, y in zip(one, ker(qU, qB, p[None, :])))
    for bad in (np.tile(p, (9, 1)), p[:-1]):
        with pytest.raises(ValueError, match="shared input"):
            ker(qU, qB, bad)


def test_bad_geometry_build_is_an_input_error():
    with pytest.raises(StewartInputError, match="geometry"):
        Kinematics(SKEWED, geometry="baked")


def test_bench_row_of_the_constant_build_times_the_same_plan():
    """The planner benchmark's baseline row: the same solves with the geometry-constant
    build, alternating with the default build's, and the same plan."""
    from stewart_plan.bench import bench_problem, constant_geometry_row
    row = constant_geometry_row(bench_problem(1.99), 200, 2, None)
    assert row["solver"] == "sqp_constant" and row["repeats"] == 2 and row["same_plan"] == 1
    assert row["solve_s"] > 0 and row["parameter_solve_s"] > 0
    assert row["time_over_constant"] == pytest.approx(row["parameter_solve_s"] / row["solve_s"])
