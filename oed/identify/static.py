"""Logs of static poses: a few to a few hundred holds, rows far apart in time, no motion between them.

Static poses are how most people calibrate a wrist sensor's payload. At rest the wrench is
``f = −m g_s + b_f``, ``τ = −m c × g_s + b_τ`` (``g_s`` gravity in the sensor frame): it
determines the mass, the COM and the bias, and nothing of the inertia, the timing or the
dynamics. So a static-pose log is read row by row (no grid, no derivatives):

* each row's a − g is −g_s from its orientation alone (quasi-static), ω and ω̇ are zero;
* rows whose gravity directions lie within :data:`SAME_ORIENTATION_DEG` of each other are one
  pose (a hold logged over several rows); the evidence for bias, misalignment and scale is
  leave-one-pose-out cross-validation over those poses;
* the model includes the bias from the start (:data:`STATIC_MODEL`): mass, COM and bias are
  what a static payload calibration estimates, and with a few poses a leave-one-pose-out test
  has little power (7 poses, 5 before the hold-out: a 0.4 N bias gave t = 1.2 while the χ² test
  of the residual gave p = 2e-69); its leave-one-pose-out evidence is still reported;
* delay, drift and a flexible mode cannot be told from static poses, and the report says so;
* at least :data:`MIN_ORIENTATIONS` distinct orientations are needed (the torque needs two
  gravity directions to fix the COM, a third to separate it from the torque bias).

A log reads as static holds (when not told) if its rows are far apart in orientation: the
median rotation between consecutive rows exceeds :data:`HOLD_STEP_DEG`, so that no derivative
between rows can mean anything (a sampled motion changes little from one row to the next).
"""

from __future__ import annotations

import numpy as np

from oed.errors import LogError
from oed.identify.kinematics import LogMotion, robot_for_log
from oed.identify.logs import MeasuredLog
from oed.model.rotations import quaternion_to_rotation

#: Rows whose gravity directions (sensor frame) are closer than this are one pose (degrees).
SAME_ORIENTATION_DEG = 2.0
#: Distinct orientations a static-pose log needs.
MIN_ORIENTATIONS = 3
#: A log whose median rotation between consecutive rows exceeds this (degrees) is read as holds.
HOLD_STEP_DEG = 10.0
#: The effects a static-pose log's model holds from the start (the others are candidates).
STATIC_MODEL = ("bias",)
#: What static poses cannot tell, for the report.
NOT_DETERMINABLE = {
    "delay": "static poses carry no timing: the wrench does not change while a pose is held",
    "drift": "static poses far apart in time cannot separate a drift from the poses' own differences",
    "flexible": "a mode needs motion to excite it",
    "inertia": "at rest the wrench depends on the mass and the COM only",
}


def rest_specific_force(log: MeasuredLog, robot=None) -> np.ndarray:
    """a − g at rest, (N, 3) m/s² in the sensor frame: −g_s, from each row's orientation alone."""
    gravity = np.asarray(log.metadata.gravity, dtype=float)
    if log.metadata.kinematics == "joints":
        robot = robot_for_log(log) if robot is None else robot
        zero = np.zeros_like(log.q.T)
        _, _, _, specific_force, _ = robot.node_function.map(len(log.t))(log.q.T, zero, zero)
        return np.asarray(specific_force).T
    quaternions = log.quaternion / np.linalg.norm(log.quaternion, axis=1, keepdims=True)
    rotations = np.array([quaternion_to_rotation(q) for q in quaternions])
    return np.einsum("kji,j->ki", rotations, -gravity)


def _angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def orientation_groups(specific_force: np.ndarray) -> np.ndarray:
    """Pose labels (N,) int: rows within :data:`SAME_ORIENTATION_DEG` of a pose's first row share it."""
    labels = np.full(len(specific_force), -1)
    centres: list[np.ndarray] = []
    for i, g in enumerate(specific_force):
        if centres:
            angles = _angles_deg(np.array(centres), np.broadcast_to(g, (len(centres), 3)))
            k = int(np.argmin(angles))
            if angles[k] < SAME_ORIENTATION_DEG:
                labels[i] = k
                continue
        centres.append(g)
        labels[i] = len(centres) - 1
    return labels


def reads_as_static(specific_force: np.ndarray) -> bool:
    """True when the median rotation of gravity between consecutive rows exceeds :data:`HOLD_STEP_DEG`."""
    if len(specific_force) < 2:
        return True
    return bool(np.median(_angles_deg(specific_force[1:], specific_force[:-1])) > HOLD_STEP_DEG)


def check_orientations(source: str, labels: np.ndarray, part: str = "the log") -> None:
    """One clear error when ``labels`` hold fewer than :data:`MIN_ORIENTATIONS` distinct poses."""
    count = len(np.unique(labels))
    if count < MIN_ORIENTATIONS:
        more = MIN_ORIENTATIONS - count
        raise LogError(f"{source}: {count} distinct orientation{'s' * (count != 1)} in {part} (poses "
                       f"closer than {SAME_ORIENTATION_DEG:g}° count as one); a static-pose estimate of "
                       f"mass, COM and bias needs at least {MIN_ORIENTATIONS}: hold {more} more "
                       f"orientation{'s' * (more != 1)}")


def static_motion(log: MeasuredLog, specific_force: np.ndarray) -> LogMotion:
    """The rows of a static-pose log as a :class:`LogMotion`: ω = ω̇ = 0, a − g = −g_s, every row valid."""
    t = np.asarray(log.t, dtype=float)
    steps = np.diff(t)
    rate = 1.0 / float(np.median(steps)) if len(steps) else 1.0
    zero = np.zeros_like(specific_force)
    orientation = "joints" if log.metadata.kinematics == "joints" else "pose"
    chosen = {"specific_force": "quasi-static", "inertial_terms": False, "neglected": ["omega", "domega"],
              "note": "static poses: at rest, a − g = −g_s and ω = ω̇ = 0 (taken as 0, from no source)"}
    return LogMotion(t=t, rate=rate, omega=zero, domega=zero, specific_force=specific_force,
                     wrench=log.wrench, valid=np.ones(len(t), dtype=bool), bandwidth_hz=0.0,
                     sources={"kinematics": "static poses, each row on its own"},
                     alternatives={"omega": {orientation: zero},
                                   "domega": {f"differentiated {orientation}": zero},
                                   "specific_force": {"quasi-static": specific_force}},
                     chosen=chosen)
