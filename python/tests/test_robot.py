"""Robot: kinematics and dynamics against Pinocchio (pip pin) at random
states, to 1e-10; inverse kinematics by its forward kinematics; errors.

Pinocchio reads the URDF cut down to the chain from the root to the tip, as
tools/robot_reference.py does (its `chain_urdf` is reused here)."""

import importlib.util

import numpy as np
import pinocchio as pin
import pytest

import proguide
from conftest import DATA, REPO

_spec = importlib.util.spec_from_file_location("robot_reference", REPO / "tools" / "robot_reference.py")
robot_reference = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(robot_reference)

CASES = [
    ("iiwa14", DATA / "robots" / "kuka_iiwa14.urdf", "lbr_iiwa_link_7"),
    ("panda", DATA / "robots" / "franka_panda.urdf", "panda_link8"),
    ("panda", DATA / "robots" / "franka_panda.urdf", "panda_hand"),
]


def reference(urdf, tip):
    xml, _ = robot_reference.chain_urdf(str(urdf), tip)
    model = pin.buildModelFromXML(xml)
    return model, model.createData(), model.getFrameId(tip)


@pytest.mark.parametrize("name, urdf, tip", CASES)
def test_against_pinocchio(name, urdf, tip):
    robot = proguide.Robot.builtin(name, tip=tip)
    model, data, fid = reference(urdf, tip)
    assert robot.dof == model.nv
    assert robot.joint_names == [model.names[i] for i in range(1, model.njoints)]
    assert np.array_equal(robot.lower, model.lowerPositionLimit)
    rng = np.random.default_rng(5)
    worst = {"fk": 0.0, "jacobian": 0.0, "rnea": 0.0, "mass": 0.0}
    for _ in range(20):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        qd = rng.uniform(-2.0, 2.0, model.nv)
        qdd = rng.uniform(-5.0, 5.0, model.nv)
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        want = data.oMf[fid].homogeneous
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        tau = pin.rnea(model, data, q, qd, qdd)
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        for key, got, ref in [
            ("fk", robot.fk(q), want),
            ("jacobian", robot.jacobian(q), jac),
            ("rnea", robot.rnea(q, qd, qdd), tau),
            ("mass", robot.mass(q), mass),
        ]:
            assert got.shape == ref.shape, key
            worst[key] = max(worst[key], float(np.abs(got - ref).max() / max(1.0, np.abs(ref).max())))
    for key, err in worst.items():
        assert err <= 1e-10, f"{name} {tip} {key}: {err:.2e}"


def test_from_urdf_equals_the_built_in_model():
    q = np.array([0.1, 0.5, -0.2, -1.2, 0.3, 0.9, 0.4])
    a = proguide.Robot.builtin("iiwa14")
    b = proguide.Robot.from_urdf(DATA / "robots" / "kuka_iiwa14.urdf")
    assert np.array_equal(a.fk(q), b.fk(q))
    assert np.array_equal(a.mass(q), b.mass(q))
    assert b.tip == "lbr_iiwa_link_7" and b.base == "lbr_iiwa_link_0"


def test_link_poses_and_tools():
    r = proguide.Robot.builtin("panda")
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    # The flange is panda_link8: the tip; link0 is the base, at the identity.
    assert np.array_equal(r.fk(q, link="panda_link8"), r.fk(q))
    assert np.array_equal(r.fk(q, link="panda_link0"), np.eye(4))
    # A tool 0.1 m along the tip's z axis.
    t = r.fk(q, tool_length=0.1)
    f = r.fk(q)
    assert np.allclose(t[:3, 3], f[:3, 3] + 0.1 * f[:3, 2], atol=1e-15)
    # The Jacobian's linear rows are the derivative of the tip position.
    h = 1e-6
    j = r.jacobian(q)
    for k in range(7):
        dq = np.zeros(7)
        dq[k] = h
        fd = (r.fk(q + dq)[:3, 3] - r.fk(q - dq)[:3, 3]) / (2 * h)
        assert np.allclose(j[:3, k], fd, atol=1e-8)


def test_ik_reaches_poses_it_is_given():
    r = proguide.Robot.builtin("iiwa14")
    q_true = np.array([0.3, 0.7, -0.2, -1.1, 0.4, 0.8, -0.5])
    target = r.fk(q_true, tool_length=0.2)
    sol = r.ik(target, q0=q_true + 0.1, tool_length=0.2)
    assert sol.converged and sol.position_error < 1e-5
    got = r.fk(sol.q, tool_length=0.2)
    assert np.abs(got - target).max() < 1e-4
    assert np.all(sol.q >= r.lower) and np.all(sol.q <= r.upper)
    # Tool pointing down at a position (the arm task's targets).
    down = r.ik([0.55, 0.0, 0.25], tool_length=0.225, tool_down=True)
    assert down.converged
    pose = r.fk(down.q, tool_length=0.225)
    assert np.allclose(pose[:3, 3], [0.55, 0.0, 0.25], atol=1e-5)
    assert np.allclose(pose[:3, 2], [0.0, 0.0, -1.0], atol=1e-4)


def test_errors():
    r = proguide.Robot.builtin("iiwa14")
    with pytest.raises(ValueError, match=r"q: expected 7 values \(one per joint of .*\), got 2"):
        r.fk([0.0, 1.0])
    with pytest.raises(ValueError, match="qd: expected 7 values"):
        r.rnea(np.zeros(7), np.zeros(6), np.zeros(7))
    with pytest.raises(ValueError, match="q: value NaN at index 3 is not finite"):
        r.mass([0, 0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match='link: "hand" is not on the chain'):
        r.fk(np.zeros(7), link="hand")
    with pytest.raises(ValueError, match='unknown robot "ur5"'):
        proguide.Robot.builtin("ur5")
    with pytest.raises(ValueError, match='link "bogus" not found'):
        proguide.Robot.builtin("iiwa14", tip="bogus")
    with pytest.raises(FileNotFoundError, match="nowhere.urdf"):
        proguide.Robot.from_urdf("/nowhere.urdf")
    with pytest.raises(ValueError, match="not a rotation matrix"):
        r.ik(np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match=r"pose: with tool_down=True, expected a position \(3,\)"):
        r.ik([0.5, 0.0], tool_down=True)
