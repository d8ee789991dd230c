"""The robot: Pinocchio model from example-robot-data, and CasADi expressions of it.

PyPI's ``pin`` wheels have no ``pinocchio.casadi``, so the symbolic kinematics
and inverse dynamics are written here with CasADi's own algebra, from the
numeric model Pinocchio parsed (joint placements, joint axes, link inertias).
Conventions follow Pinocchio: spatial motions are ``[v; ω]`` and forces
``[f; τ]``, each expressed in the local frame of its body; ``liMi`` places a
joint's frame in its parent's.

The tests compare every expression with Pinocchio's numerical algorithms.
"""

from __future__ import annotations

import glob
import os
import sys
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
import pinocchio as pin

from oed.errors import ModelError

#: Franka Emika Panda joint acceleration (rad/s²) and jerk (rad/s³) limits,
#: from Franka's published robot and interface specifications.
PANDA_ACCELERATION_LIMITS = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
PANDA_JERK_LIMITS = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])
#: The Panda's usual "ready" configuration (rad).
PANDA_HOME = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])

_URDF_FILES = {"panda": ("panda_description", "urdf", "panda.urdf")}
_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}


def find_urdf(robot: str) -> str:
    """Path of the URDF of an example-robot-data robot (only ``"panda"`` is known).

    Looks in ``$EXAMPLE_ROBOT_DATA_MODEL_DIR``, then in the ``cmeel.prefix`` tree
    that the ``example-robot-data`` wheel installs beside the Python packages.
    """
    if robot not in _URDF_FILES:
        raise ModelError(f"unknown robot {robot!r}; known: {sorted(_URDF_FILES)}")
    relative = os.path.join(*_URDF_FILES[robot])
    roots = []
    if os.environ.get("EXAMPLE_ROBOT_DATA_MODEL_DIR"):
        roots.append(os.environ["EXAMPLE_ROBOT_DATA_MODEL_DIR"])
    for entry in sys.path:
        roots += glob.glob(os.path.join(entry, "cmeel.prefix", "share", "example-robot-data", "robots"))
    for root in roots:
        candidate = os.path.join(root, relative)
        if os.path.isfile(candidate):
            return candidate
    raise ModelError(
        f"cannot find {relative} of example-robot-data; install it with "
        "'pip install example-robot-data' or set EXAMPLE_ROBOT_DATA_MODEL_DIR"
    )


def load_model(robot: str = "panda",
               locked_joints: tuple[str, ...] = ("panda_finger_joint1", "panda_finger_joint2"),
               ) -> pin.Model:
    """Pinocchio model of ``robot`` with ``locked_joints`` fixed at their neutral position."""
    urdf = find_urdf(robot)
    full = pin.buildModelFromUrdf(urdf)
    ids = []
    for name in locked_joints:
        if not full.existJointName(name):
            raise ModelError(f"{urdf}: no joint named {name!r} to lock")
        ids.append(full.getJointId(name))
    return pin.buildReducedModel(full, ids, pin.neutral(full)) if ids else full


# --- spatial algebra on CasADi expressions ------------------------------------------------

def _rotation_about(axis: np.ndarray, angle):
    """Rodrigues' rotation (3, 3) about a unit axis by ``angle`` rad."""
    kx = ca.DM([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return ca.DM.eye(3) + ca.sin(angle) * kx + (1 - ca.cos(angle)) * (kx @ kx)


def _act_inv_motion(rotation, translation, linear, angular):
    """Motion expressed in a parent frame → expressed in the child frame (R, p)."""
    angular_child = rotation.T @ angular
    linear_child = rotation.T @ (linear - ca.cross(translation, angular))
    return linear_child, angular_child


def _act_force(rotation, translation, force, torque):
    """Force expressed in a child frame (R, p) → expressed in the parent frame."""
    force_parent = rotation @ force
    return force_parent, rotation @ torque + ca.cross(translation, force_parent)


def _inertia_times(inertia: pin.Inertia, linear, angular):
    """Momentum ``I ν`` of a Pinocchio inertia with a CasADi motion: (force, torque)."""
    c = ca.DM(inertia.lever)
    force = inertia.mass * (linear - ca.cross(c, angular))
    torque = ca.DM(inertia.inertia) @ angular + ca.cross(c, force)
    return force, torque


def closest_frames(model: pin.Model, name: str) -> str:
    """``"; closest: a, b, c"`` for the frames of ``model`` nearest to ``name`` (or "")."""
    import difflib

    close = difflib.get_close_matches(name, [f.name for f in model.frames], n=3)
    return f"; closest: {', '.join(close)}" if close else ""


@dataclass(frozen=True)
class JointLimits:
    """Limits of the actuated joints, each (nq,): rad, rad/s, rad/s², rad/s³, N·m."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    effort: np.ndarray


class RobotModel:
    """A fixed-base serial robot with a sensor frame and a nominal held object.

    Args:
        model: Pinocchio model (1-DoF revolute or prismatic joints only).
        sensor_frame: name of the frame in which the object is held.
        object_parameters: π (10,) of the nominal object about the sensor frame
            (see :mod:`oed.model.wrench`); it is added to the inertia of the sensor's link.
        gravity: (3,) m/s², world frame.
    """

    def __init__(self, model: pin.Model, sensor_frame: str = "panda_hand_tcp",
                 object_parameters: np.ndarray | None = None,
                 gravity=(0.0, 0.0, -9.81)) -> None:
        if not model.existFrame(sensor_frame):
            raise ModelError(f"the robot model has no frame named {sensor_frame!r}"
                             f"{closest_frames(model, sensor_frame)}")
        self.bare_model = model
        self.sensor_frame = sensor_frame
        self.frame_id = model.getFrameId(sensor_frame)
        self.gravity = np.asarray(gravity, dtype=float).reshape(3)
        self.object_parameters = (np.zeros(10) if object_parameters is None
                                  else np.asarray(object_parameters, dtype=float).reshape(10))
        self.model = self._with_object(model)
        self.model.gravity = pin.Motion(self.gravity, np.zeros(3))
        self.nq = model.nq
        self._axes = []
        for j in range(1, model.njoints):
            joint = model.joints[j]
            kind = joint.shortname()
            if kind not in _REVOLUTE | _PRISMATIC:
                raise ModelError(f"joint {model.names[j]!r} of type {kind} is not supported "
                                 "(only 1-DoF revolute and prismatic joints)")
            data = joint.createData()
            joint.calc(data, np.zeros(joint.nq))
            subspace = np.asarray(data.S).reshape(6)
            revolute = kind in _REVOLUTE
            self._axes.append((revolute, subspace[3:] if revolute else subspace[:3]))

    def _with_object(self, model: pin.Model) -> pin.Model:
        augmented = model.copy()
        if self.object_parameters[0] > 0:
            frame = model.frames[self.frame_id]
            obj = pin.Inertia.FromDynamicParameters(self.object_parameters)
            augmented.inertias[frame.parentJoint] = (
                augmented.inertias[frame.parentJoint] + frame.placement.act(obj))
        return augmented

    @cached_property
    def limits(self) -> JointLimits:
        """Joint limits from the URDF, plus the Panda's published acceleration and jerk limits."""
        return JointLimits(
            lower=np.asarray(self.model.lowerPositionLimit, dtype=float).copy(),
            upper=np.asarray(self.model.upperPositionLimit, dtype=float).copy(),
            velocity=np.asarray(self.model.velocityLimit, dtype=float).copy(),
            acceleration=PANDA_ACCELERATION_LIMITS[: self.nq].copy(),
            jerk=PANDA_JERK_LIMITS[: self.nq].copy(),
            effort=np.asarray(self.model.effortLimit, dtype=float).copy(),
        )

    def _joint_placement(self, j: int, angle):
        """Joint j's frame in its parent's at joint coordinate ``angle`` (rad or m): rotation (3, 3),
        translation (3,), and its motion subspace (linear (3,), angular (3,))."""
        revolute, axis = self._axes[j - 1]
        placement = self.model.jointPlacements[j]
        rot_p, pos_p = ca.DM(placement.rotation), ca.DM(placement.translation)
        if revolute:
            rot_j, pos_j = _rotation_about(axis, angle), ca.DM.zeros(3)
            s_lin, s_ang = ca.DM.zeros(3), ca.DM(axis)
        else:
            rot_j, pos_j = ca.DM.eye(3), ca.DM(axis) * angle
            s_lin, s_ang = ca.DM(axis), ca.DM.zeros(3)
        return rot_p @ rot_j, pos_p + rot_p @ pos_j, s_lin, s_ang

    def joint_placements(self, q) -> list:
        """Each joint's frame in the world at q (nq,): a list of (rotation (3, 3), translation (3,) m),
        index 0 the world itself (Pinocchio's ``data.oMi``)."""
        model = self.model
        world = [(ca.DM.eye(3), ca.DM.zeros(3))]
        for j in range(1, model.njoints):
            rot, pos, _, _ = self._joint_placement(j, q[j - 1])
            parent_rot, parent_pos = world[model.parents[j]]
            world.append((parent_rot @ rot, parent_pos + parent_rot @ pos))
        return world

    def _forward(self, q, dq, ddq, base_acceleration):
        """Forward pass: per joint, (R, p) in the world, liMi, local v and a."""
        model = self.model
        n = model.njoints
        world, local, vel, acc = [None] * n, [None] * n, [None] * n, [None] * n
        world[0] = (ca.DM.eye(3), ca.DM.zeros(3))
        vel[0] = (ca.DM.zeros(3), ca.DM.zeros(3))
        acc[0] = (ca.DM(base_acceleration), ca.DM.zeros(3))
        for j in range(1, model.njoints):
            idx = j - 1
            rot, pos, s_lin, s_ang = self._joint_placement(j, q[idx])
            local[j] = (rot, pos)
            parent = model.parents[j]
            world[j] = (world[parent][0] @ rot, world[parent][1] + world[parent][0] @ pos)
            v_lin, v_ang = _act_inv_motion(rot, pos, *vel[parent])
            v_lin, v_ang = v_lin + s_lin * dq[idx], v_ang + s_ang * dq[idx]
            vel[j] = (v_lin, v_ang)
            a_lin, a_ang = _act_inv_motion(rot, pos, *acc[parent])
            # a_i = X a_parent + S ddq + v_i × (S dq)
            sd_lin, sd_ang = s_lin * dq[idx], s_ang * dq[idx]
            a_lin = a_lin + s_lin * ddq[idx] + ca.cross(v_ang, sd_lin) + ca.cross(v_lin, sd_ang)
            a_ang = a_ang + s_ang * ddq[idx] + ca.cross(v_ang, sd_ang)
            acc[j] = (a_lin, a_ang)
        return world, local, vel, acc

    def sensor_kinematics(self, q, dq, ddq):
        """CasADi expressions of the sensor frame's motion.

        Returns ``(position (3,) m world, rotation (3, 3) sensor→world, ω (3,) rad/s,
        ω̇ (3,) rad/s², a (3,) m/s² classical linear acceleration of the origin,
        g (3,) m/s² gravity)``; ω, ω̇, a and g in sensor axes.
        """
        world, _, vel, acc = self._forward(q, dq, ddq, np.zeros(3))
        rotation, position, omega, domega, classical = self._sensor_motion(world, vel, acc)
        gravity = rotation.T @ ca.DM(self.gravity)
        return position, rotation, omega, domega, classical, gravity

    def _sensor_motion(self, world, vel, acc):
        """Sensor frame from a forward pass: rotation, position (world), ω, ω̇, classical acceleration."""
        frame = self.model.frames[self.frame_id]
        joint = frame.parentJoint
        rot_f, pos_f = ca.DM(frame.placement.rotation), ca.DM(frame.placement.translation)
        v_lin, omega = _act_inv_motion(rot_f, pos_f, *vel[joint])
        a_lin, domega = _act_inv_motion(rot_f, pos_f, *acc[joint])
        rotation = world[joint][0] @ rot_f
        position = world[joint][1] + world[joint][0] @ pos_f
        return rotation, position, omega, domega, a_lin + ca.cross(omega, v_lin)

    def inverse_dynamics(self, q, dq, ddq):
        """Joint torques (nq,) N·m of recursive Newton–Euler, nominal object included."""
        _, local, vel, acc = self._forward(q, dq, ddq, -self.gravity)
        return self._backward(local, vel, acc)

    def node_expressions(self, q, dq, ddq):
        """What a design needs at one node, from a single Newton–Euler forward pass.

        With the base accelerating at −g, the sensor frame's classical acceleration is the
        specific force ``a − g`` that the wrench regressor uses. Returns ``(position (3,) m
        world, ω (3,) rad/s, ω̇ (3,) rad/s², a − g (3,) m/s², tau (nq,) N·m)``, sensor axes.
        """
        world, local, vel, acc = self._forward(q, dq, ddq, -self.gravity)
        _, position, omega, domega, specific_force = self._sensor_motion(world, vel, acc)
        return position, omega, domega, specific_force, self._backward(local, vel, acc)

    def _backward(self, local, vel, acc):
        """Backward pass of Newton–Euler: joint torques (nq,) from the forward pass."""
        model = self.model
        forces = [None] * model.njoints
        for j in range(1, model.njoints):
            inertia = model.inertias[j]
            f_a, t_a = _inertia_times(inertia, *acc[j])
            h_f, h_t = _inertia_times(inertia, *vel[j])
            v_lin, v_ang = vel[j]
            # f = I a + v ×* (I v), with [v; ω] ×* [f; τ] = [ω × f; ω × τ + v × f]
            forces[j] = (f_a + ca.cross(v_ang, h_f), t_a + ca.cross(v_ang, h_t) + ca.cross(v_lin, h_f))
        tau = [None] * self.nq
        for j in range(model.njoints - 1, 0, -1):
            revolute, axis = self._axes[j - 1]
            f, t = forces[j]
            tau[j - 1] = ca.dot(ca.DM(axis), t if revolute else f)
            parent = model.parents[j]
            if parent > 0:
                pf, pt = _act_force(*local[j], f, t)
                forces[parent] = (forces[parent][0] + pf, forces[parent][1] + pt)
        return ca.vertcat(*tau)

    @cached_property
    def kinematics_function(self) -> ca.Function:
        """``(q, dq, ddq) ↦ (position, rotation, omega, domega, acc, gravity)``, SX inside."""
        q, dq, ddq = (ca.SX.sym(n, self.nq) for n in ("q", "dq", "ddq"))
        out = self.sensor_kinematics(q, dq, ddq)
        return ca.Function("sensor_kinematics", [q, dq, ddq], list(out),
                           ["q", "dq", "ddq"],
                           ["position", "rotation", "omega", "domega", "acc", "gravity"])

    @cached_property
    def node_function(self) -> ca.Function:
        """``(q, dq, ddq) ↦ (position, omega, domega, specific_force, tau)``, see :meth:`node_expressions`."""
        q, dq, ddq = (ca.SX.sym(n, self.nq) for n in ("q", "dq", "ddq"))
        return ca.Function("node", [q, dq, ddq], list(self.node_expressions(q, dq, ddq)),
                           ["q", "dq", "ddq"], ["position", "omega", "domega", "specific_force", "tau"])

    @cached_property
    def torque_rate_function(self) -> ca.Function:
        """``(q, dq, ddq, dddq) ↦ dτ/dt`` (nq,) N·m/s: the directional derivative of Newton–Euler
        along (dq, ddq, dddq), i.e. ∂τ/∂q dq + ∂τ/∂dq ddq + M(q) dddq, SX inside."""
        q, dq, ddq, dddq = (ca.SX.sym(n, self.nq) for n in ("q", "dq", "ddq", "dddq"))
        state = ca.vertcat(q, dq, ddq)
        rate = ca.jtimes(self.inverse_dynamics(q, dq, ddq), state, ca.vertcat(dq, ddq, dddq))
        return ca.Function("torque_rate", [q, dq, ddq, dddq], [rate], ["q", "dq", "ddq", "dddq"],
                           ["tau_rate"])

    @cached_property
    def motion_rate_function(self) -> ca.Function:
        """``(q, dq, ddq, dddq) ↦ (ω̈, d(a − g)/dt)`` (3,) each, sensor axes: the time derivatives
        of the sensor's ω̇ and specific-force coordinates (the wrench's rate needs them)."""
        q, dq, ddq, dddq = (ca.SX.sym(n, self.nq) for n in ("q", "dq", "ddq", "dddq"))
        _, _, domega, specific_force, _ = self.node_expressions(q, dq, ddq)
        state, rate = ca.vertcat(q, dq, ddq), ca.vertcat(dq, ddq, dddq)
        return ca.Function("motion_rate", [q, dq, ddq, dddq],
                           [ca.jtimes(domega, state, rate), ca.jtimes(specific_force, state, rate)],
                           ["q", "dq", "ddq", "dddq"], ["ddomega", "specific_force_rate"])

    @cached_property
    def dynamics_function(self) -> ca.Function:
        """``(q, dq, ddq) ↦ tau`` (nq,) N·m, SX inside."""
        q, dq, ddq = (ca.SX.sym(n, self.nq) for n in ("q", "dq", "ddq"))
        return ca.Function("inverse_dynamics", [q, dq, ddq], [self.inverse_dynamics(q, dq, ddq)],
                           ["q", "dq", "ddq"], ["tau"])
