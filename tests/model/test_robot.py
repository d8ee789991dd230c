"""oed.model.robot's CasADi kinematics and dynamics against Pinocchio's numerical algorithms."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from oed.errors import ModelError
from oed.model.robot import (
    PANDA_ACCELERATION_LIMITS,
    PANDA_HOME,
    PANDA_JERK_LIMITS,
    RobotModel,
    find_urdf,
    load_model,
)
from oed.model.wrench import body_regressor, regressor_samples

ATOL = 1e-9
ARM_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def _np(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _tau(robot: RobotModel, q, dq, ddq) -> np.ndarray:
    return _np(robot.dynamics_function(q, dq, ddq)).reshape(-1)


def _pin_frame_motion(model, data, frame_id, q, dq, ddq):
    """(ω, ω̇, a classical) of a frame, local axes, by Pinocchio."""
    pin.forwardKinematics(model, data, q, dq, ddq)
    pin.updateFramePlacements(model, data)
    omega = pin.getFrameVelocity(model, data, frame_id, pin.LOCAL).angular
    domega = pin.getFrameAcceleration(model, data, frame_id, pin.LOCAL).angular
    acc = pin.getFrameClassicalAcceleration(model, data, frame_id, pin.LOCAL).linear
    return omega, domega, acc


# --- model loading ---------------------------------------------------------------------------

def test_load_model_locks_the_fingers(bare_model):
    assert bare_model.nq == bare_model.nv == 7
    assert list(bare_model.names)[1:] == ARM_JOINTS
    assert bare_model.existFrame("panda_hand_tcp")
    full = pin.buildModelFromUrdf(find_urdf("panda"))
    assert full.nq == 9
    assert load_model(locked_joints=()).nq == 9


def test_model_errors(bare_model):
    with pytest.raises(ModelError):
        find_urdf("nonexistent")
    with pytest.raises(ModelError):
        load_model(locked_joints=("no_such_joint",))
    with pytest.raises(ModelError):
        RobotModel(bare_model, sensor_frame="no_such_frame")
    spherical = pin.Model()
    joint = spherical.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    spherical.addFrame(pin.Frame("tip", joint, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(ModelError):
        RobotModel(spherical, sensor_frame="tip")


def test_limits_from_urdf(robot):
    root = ET.parse(find_urdf("panda")).getroot()
    urdf = {j.get("name"): j.find("limit") for j in root.iter("joint")}
    expected = {key: np.array([float(urdf[name].get(key)) for name in ARM_JOINTS])
                for key in ("lower", "upper", "velocity", "effort")}
    limits = robot.limits
    np.testing.assert_allclose(limits.lower, expected["lower"])
    np.testing.assert_allclose(limits.upper, expected["upper"])
    np.testing.assert_allclose(limits.velocity, expected["velocity"])
    np.testing.assert_allclose(limits.effort, expected["effort"])
    np.testing.assert_array_equal(limits.acceleration, [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
    np.testing.assert_array_equal(limits.jerk, PANDA_JERK_LIMITS)
    np.testing.assert_array_equal(limits.jerk, 500.0 * PANDA_ACCELERATION_LIMITS)
    assert np.all((limits.lower < PANDA_HOME) & (limits.upper > PANDA_HOME))


# --- kinematics ------------------------------------------------------------------------------

def test_kinematics_function_matches_pinocchio(robot, states):
    model = robot.model
    data = model.createData()
    fid = robot.frame_id
    assert fid == model.getFrameId("panda_hand_tcp")
    gravity_w = model.gravity.linear
    np.testing.assert_allclose(gravity_w, [0.0, 0.0, -9.81])
    for q, dq, ddq in states:
        position, rotation, omega, domega, acc, gravity = (
            _np(x) for x in robot.kinematics_function(q, dq, ddq))
        ref_omega, ref_domega, ref_acc = _pin_frame_motion(model, data, fid, q, dq, ddq)
        placement = data.oMf[fid]
        np.testing.assert_allclose(position.reshape(3), placement.translation, rtol=0, atol=ATOL)
        np.testing.assert_allclose(rotation, placement.rotation, rtol=0, atol=ATOL)
        np.testing.assert_allclose(omega.reshape(3), ref_omega, rtol=0, atol=ATOL)
        np.testing.assert_allclose(domega.reshape(3), ref_domega, rtol=0, atol=ATOL)
        np.testing.assert_allclose(acc.reshape(3), ref_acc, rtol=0, atol=ATOL)
        np.testing.assert_allclose(gravity.reshape(3), placement.rotation.T @ gravity_w,
                                   rtol=0, atol=ATOL)


def test_kinematics_with_custom_gravity(bare_model, states):
    tilted = np.array([0.4, -0.3, -9.79])
    robot = RobotModel(bare_model, gravity=tilted)
    np.testing.assert_allclose(robot.model.gravity.linear, tilted)
    data = bare_model.createData()
    for q, dq, ddq in states[:5]:
        rotation, gravity = (_np(robot.kinematics_function(q, dq, ddq)[i]) for i in (1, 5))
        pin.framesForwardKinematics(bare_model, data, q)
        np.testing.assert_allclose(gravity.reshape(3), data.oMf[robot.frame_id].rotation.T @ tilted,
                                   rtol=0, atol=ATOL)


# --- dynamics --------------------------------------------------------------------------------

def test_dynamics_function_matches_rnea(robot, states):
    data = robot.model.createData()
    for q, dq, ddq in states:
        np.testing.assert_allclose(_tau(robot, q, dq, ddq), pin.rnea(robot.model, data, q, dq, ddq),
                                   rtol=0, atol=ATOL)


def test_dynamics_without_object_matches_rnea_on_bare_model(empty_robot, bare_model, states):
    data = bare_model.createData()
    for q, dq, ddq in states[:10]:
        np.testing.assert_allclose(_tau(empty_robot, q, dq, ddq), pin.rnea(bare_model, data, q, dq, ddq),
                                   rtol=0, atol=ATOL)


def test_dynamics_with_custom_gravity_matches_rnea(bare_model, object_parameters, states):
    tilted = np.array([0.4, -0.3, -9.79])
    robot = RobotModel(bare_model, object_parameters=object_parameters, gravity=tilted)
    reference = robot.model.copy()
    reference.gravity = pin.Motion(tilted, np.zeros(3))
    data = reference.createData()
    for q, dq, ddq in states[:5]:
        np.testing.assert_allclose(_tau(robot, q, dq, ddq), pin.rnea(reference, data, q, dq, ddq),
                                   rtol=0, atol=ATOL)


def test_object_is_attached_at_the_sensor_frame(robot, empty_robot, bare_model, object_parameters,
                                                states):
    """τ(with object) − τ(bare) = J_sensor(q)ᵀ Y(ω, ω̇, a, g) π (the wrench the sensor supplies)."""
    assert object_parameters[0] == pytest.approx(1.2)
    assert robot.bare_model is bare_model
    data_obj, data_bare = robot.model.createData(), bare_model.createData()
    fid = robot.frame_id
    gravity_w = bare_model.gravity.linear
    motions, deltas, jacobians = [], [], []
    for q, dq, ddq in states:
        delta_pin = pin.rnea(robot.model, data_obj, q, dq, ddq) - pin.rnea(bare_model, data_bare, q, dq, ddq)
        delta_ours = _tau(robot, q, dq, ddq) - _tau(empty_robot, q, dq, ddq)
        omega, domega, acc = _pin_frame_motion(bare_model, data_bare, fid, q, dq, ddq)
        gravity = data_bare.oMf[fid].rotation.T @ gravity_w
        jacobian = pin.computeFrameJacobian(bare_model, data_bare, q, fid, pin.LOCAL)
        wrench = _np(body_regressor(omega, domega, acc, gravity)) @ object_parameters
        assert np.linalg.norm(jacobian.T @ wrench) > 1.0  # the object matters
        np.testing.assert_allclose(delta_pin, jacobian.T @ wrench, rtol=0, atol=ATOL)
        np.testing.assert_allclose(delta_ours, jacobian.T @ wrench, rtol=0, atol=ATOL)
        motions.append((omega, domega, acc, gravity))
        deltas.append(delta_pin)
        jacobians.append(jacobian)
    # The same through the batched regressor.
    batch = regressor_samples(*(np.array(column) for column in zip(*motions, strict=True)))
    for jacobian, regressor, delta in zip(jacobians, batch, deltas, strict=True):
        np.testing.assert_allclose(jacobian.T @ regressor @ object_parameters, delta, rtol=0, atol=ATOL)


def test_static_torques_at_home(robot, empty_robot):
    """At rest, the object's torque is J_tcpᵀ [-m g; m c × (-g)]: a simple sanity anchor."""
    zero = np.zeros(7)
    delta = _tau(robot, PANDA_HOME, zero, zero) - _tau(empty_robot, PANDA_HOME, zero, zero)
    model, data = robot.bare_model, robot.bare_model.createData()
    pin.framesForwardKinematics(model, data, PANDA_HOME)
    jacobian = pin.computeFrameJacobian(model, data, PANDA_HOME, robot.frame_id, pin.LOCAL)
    rotation = data.oMf[robot.frame_id].rotation
    g = rotation.T @ np.array([0.0, 0.0, -9.81])
    m, mc = robot.object_parameters[0], robot.object_parameters[1:4]
    np.testing.assert_allclose(delta, jacobian.T @ np.concatenate([-m * g, np.cross(mc, -g)]),
                               rtol=0, atol=ATOL)
    # Joint 1 carries no gravity torque (vertical axis); the shoulder does.
    assert abs(delta[0]) < 1e-9 and abs(delta[1]) > 0.1


def test_prismatic_and_unaligned_joints():
    """A small chain with X-prismatic, unaligned revolute and unaligned prismatic joints."""
    model = pin.Model()
    rng = np.random.default_rng(3)
    parent = 0
    axis_r = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    axis_p = np.array([-0.3, 0.4, 1.0]) / np.linalg.norm([-0.3, 0.4, 1.0])
    joints = [pin.JointModelPX(), pin.JointModelRevoluteUnaligned(axis_r), pin.JointModelRY(),
              pin.JointModelPrismaticUnaligned(axis_p), pin.JointModelRZ()]
    for k, joint_model in enumerate(joints):
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(scale=0.2, size=3))
        parent = model.addJoint(parent, joint_model, placement, f"j{k}")
        inertia = pin.Inertia(rng.uniform(0.5, 2.0), rng.normal(scale=0.1, size=3),
                              np.diag(rng.uniform(1e-3, 1e-2, size=3)))
        model.appendBodyToJoint(parent, inertia, pin.SE3(pin.exp3(rng.normal(size=3)), np.zeros(3)))
    tip = pin.SE3(pin.exp3(np.array([0.2, -0.1, 0.3])), np.array([0.05, 0.0, 0.1]))
    model.addFrame(pin.Frame("tip", parent, tip, pin.FrameType.OP_FRAME))
    pi = pin.Inertia(0.8, np.array([0.01, 0.02, -0.03]), np.diag([1e-3, 2e-3, 3e-3])).toDynamicParameters()
    robot = RobotModel(model, sensor_frame="tip", object_parameters=pi)
    data = robot.model.createData()
    fid = robot.frame_id
    for _ in range(5):
        q, dq, ddq = (rng.normal(size=model.nq) for _ in range(3))
        position, rotation, omega, domega, acc, _ = (_np(x) for x in robot.kinematics_function(q, dq, ddq))
        ref_omega, ref_domega, ref_acc = _pin_frame_motion(robot.model, data, fid, q, dq, ddq)
        np.testing.assert_allclose(position.reshape(3), data.oMf[fid].translation, rtol=0, atol=ATOL)
        np.testing.assert_allclose(rotation, data.oMf[fid].rotation, rtol=0, atol=ATOL)
        np.testing.assert_allclose(omega.reshape(3), ref_omega, rtol=0, atol=ATOL)
        np.testing.assert_allclose(domega.reshape(3), ref_domega, rtol=0, atol=ATOL)
        np.testing.assert_allclose(acc.reshape(3), ref_acc, rtol=0, atol=ATOL)
        np.testing.assert_allclose(_tau(robot, q, dq, ddq), pin.rnea(robot.model, data, q, dq, ddq),
                                   rtol=0, atol=ATOL)


def test_functions_are_symbolic(robot):
    """The functions accept symbols, so they can be embedded in an optimisation problem."""
    assert robot.dynamics_function.name_in() == ["q", "dq", "ddq"]
    assert robot.kinematics_function.name_out() == ["position", "rotation", "omega", "domega", "acc",
                                                    "gravity"]
    q = ca.MX.sym("q", 7)
    tau = robot.dynamics_function(q, ca.MX.zeros(7), ca.MX.zeros(7))
    assert tau.shape == (7, 1)
    jac = ca.Function("j", [q], [ca.jacobian(tau, q)])
    assert np.all(np.isfinite(_np(jac(PANDA_HOME))))


def test_against_pinocchio_casadi(robot, states):
    """Cross-check with pinocchio.casadi (absent from the PyPI wheels, hence usually skipped)."""
    cpin = pytest.importorskip("pinocchio.casadi")
    cmodel = cpin.Model(robot.model)
    cdata = cmodel.createData()
    q, dq, ddq = (ca.SX.sym(n, robot.nq) for n in ("q", "dq", "ddq"))
    reference = ca.Function("rnea", [q, dq, ddq], [cpin.rnea(cmodel, cdata, q, dq, ddq)])
    for state in states[:5]:
        np.testing.assert_allclose(_tau(robot, *state), _np(reference(*state)).reshape(-1),
                                   rtol=0, atol=ATOL)


def test_node_function_matches_pinocchio(robot, states):
    """One forward pass gives the frame position, ω, ω̇, a − g (specific force) and rnea's torques."""
    model, data = robot.model, robot.model.createData()
    for q, dq, ddq in states:
        position, omega, domega, specific_force, tau = (
            np.asarray(v).reshape(-1) for v in robot.node_function(q, dq, ddq))
        np.testing.assert_allclose(tau, pin.rnea(model, data, q, dq, ddq), atol=1e-9)
        pin.forwardKinematics(model, data, q, dq, ddq)
        pin.updateFramePlacements(model, data)
        frame = data.oMf[robot.frame_id]
        np.testing.assert_allclose(position, frame.translation, atol=1e-9)
        np.testing.assert_allclose(
            omega, pin.getFrameVelocity(model, data, robot.frame_id, pin.LOCAL).angular, atol=1e-9)
        np.testing.assert_allclose(
            domega, pin.getFrameAcceleration(model, data, robot.frame_id, pin.LOCAL).angular, atol=1e-9)
        classical = pin.getFrameClassicalAcceleration(model, data, robot.frame_id, pin.LOCAL).linear
        np.testing.assert_allclose(specific_force, classical - frame.rotation.T @ model.gravity.linear,
                                   atol=1e-9)
