"""The motion of the held object at every sample of a measured log: ω, ω̇ and a − g, sensor frame.

A log (``docs/log-format.md``) gives either joint positions of a robot
(``kinematics: joints``) or the pose of the sensor frame (``kinematics: pose``),
with or without derivatives. This module puts every stream on one uniform grid and
returns what the wrench regressor needs (:mod:`oed.model.wrench`):

* **Sample-and-hold repeats** (a row that repeats the previous value of a stream, as
  loggers reading a key-value store write) are dropped per stream before anything
  else: each stream is interpolated from its own fresh samples only, so a stale value
  is never used at a later time (that would be a delay of up to one update period).
* **Uneven sampling and dropped rows**: the grid is uniform at the median row
  interval; each stream is linearly interpolated onto it (symmetric, no delay).
  Grid times farther than 1.5 row intervals from any row (inside a gap of dropped
  rows) are marked invalid and left out of fits. A stream that repeats its value for
  long is not a gap: it may be at rest.
* **The held-out part** (from ``boundary`` on) is processed on its own: cutoffs, noise
  floors and the choice of sources come from the fitting part, and each part is
  filtered and differentiated separately, so the hold-out cannot reach the fit.
* **Derivatives** that the log lacks come from a smoothing differentiator: a 4th-order
  Butterworth low-pass applied forwards and backwards (zero phase, so no delay),
  then second-order central differences. Its cutoff is the stream's own bandwidth:
  the highest frequency at which its spectrum stands 20 dB above its noise floor
  (:func:`oed.model.signals.signal_bandwidth`), so derivatives keep the motion and drop
  the noise that differentiation would amplify.
* **Errors in variables**: measured kinematics (gyroscope, accelerometer, velocity
  streams) are noisy too, and noise in the regressor biases least squares towards a
  smaller mass. Every kinematic stream is smoothed with the same zero-phase low-pass
  at its own bandwidth, which removes the out-of-band noise (most of it at 1 kHz)
  without touching the motion; where the log has two sources of the same signal (a
  gyroscope and the pose for ω; an accelerometer and the position for a − g), the one
  whose noise inside the motion band is smaller is used, judged from each source's
  own noise floor. The wrench itself is not filtered: its noise is not in the
  regressor, and least squares is unbiased for it.
"""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass, field

import numpy as np

from oed.errors import LogError, ModelError
from oed.identify.logs import MeasuredLog
from oed.model.rotations import quaternion_to_rotation
from oed.model.signals import (
    derivative,
    lowpass,
    noise_floor,
    signal_bandwidth,
    stream_on_grid,
    uniform_grid,
)

#: A grid time inside a gap wider than this many median update intervals of a stream is invalid.
GAP_INTERVALS = 1.5
#: Samples left out at each end of each part (the one-sided stencils of two differences,
#: see :meth:`_Grid.trim_edges`).
EDGE_SAMPLES = 2
#: A grid time where a signal filtered with odd and with even padding differs by more than this
#: fraction of its RMS depends on the padding, not on the log (see :func:`log_motion`).
EDGE_TOLERANCE = 0.01
#: Smoothing cutoffs of an accelerometer tried besides its own bandwidth: each halving of it down
#: to this (Hz); the loop keeps the one that predicts held-out blocks best.
LOWEST_CUTOFF_HZ = 0.5


@dataclass(frozen=True)
class LogMotion:
    """A log on a uniform grid: what the regressor needs and the measured wrench.

    ``t`` (M,) s, uniform at ``rate`` Hz; ``omega`` rad/s, ``domega`` rad/s² and
    ``specific_force`` a − g m/s², each (M, 3) in the sensor frame; ``wrench`` (M, 6)
    [f N; τ N·m] as measured (not filtered); ``valid`` (M,) bool, False inside gaps of
    dropped rows; ``bandwidth_hz`` the motion's bandwidth (the kinematic smoothing
    cutoff); ``sources`` says where each signal came from.
    """

    t: np.ndarray
    rate: float
    omega: np.ndarray
    domega: np.ndarray
    specific_force: np.ndarray
    wrench: np.ndarray
    valid: np.ndarray
    bandwidth_hz: float
    sources: dict = field(default_factory=dict)
    #: every source the log offers for each signal: ``{"omega": {name: (M, 3)}, "domega":
    #: {name: (M, 3)}, "specific_force": {name: (M, 3)}}``; names are the contract's words
    #: (``gyro``/``pose``/``joints``; ``logged``/``differentiated``; ``accelerometer``/``position``/
    #: ``quasi-static``). A differentiated ω̇ is keyed ``differentiated <ω source>``. The loop chooses
    #: among them by held-out prediction (:mod:`oed.identify.sources`).
    alternatives: dict = field(default_factory=dict)
    #: the source of each signal in ``omega``, ``domega``, ``specific_force`` (contract words)
    chosen: dict = field(default_factory=dict)

    #: grid times valid whatever the sources (no gap, not a one-sided difference stencil)
    base_valid: np.ndarray | None = None
    #: for each alternative (as ``alternatives``), the grid times where it does not depend on the
    #: filters' padding (see :func:`log_motion`)
    alternative_valid: dict = field(default_factory=dict)

    def valid_for(self, pairs) -> np.ndarray:
        """Grid times valid for the alternatives ``pairs`` [(signal, name), ...]."""
        valid = (self.valid if self.base_valid is None else self.base_valid).copy()
        for signal, name in pairs:
            mask = self.alternative_valid.get(signal, {}).get(name)
            if mask is not None:
                valid &= mask
        return valid

    def with_sources(self, omega: str, domega: str, specific_force: str) -> LogMotion:
        """The same log with the signals taken from the named alternatives."""
        alt = self.alternatives
        key = domega if domega == "logged" else f"differentiated {omega}"
        valid = self.valid_for([("omega", omega), ("domega", key), ("specific_force", specific_force)])
        return dataclasses.replace(self, omega=alt["omega"][omega], domega=alt["domega"][key],
                                   specific_force=alt["specific_force"][specific_force], valid=valid,
                                   chosen={"omega": omega, "domega": domega,
                                           "specific_force": specific_force})


def robot_for_log(log: MeasuredLog):
    """The RobotModel a ``kinematics: joints`` log names (fingers locked), gravity from its metadata."""
    from oed.model.robot import RobotModel, load_model

    meta = log.metadata
    yaml_path = log.source.rsplit(".", 1)[0] + ".yaml"
    try:
        model = load_model(meta.robot)
    except ModelError as exc:
        raise LogError(f"{yaml_path}: robot: {exc}") from None
    if not model.existFrame(meta.sensor_frame):
        names = [f.name for f in model.frames]
        close = difflib.get_close_matches(meta.sensor_frame, names, n=3)
        hint = f"; closest: {', '.join(close)}" if close else ""
        raise LogError(f"{yaml_path}: sensor_frame: the {meta.robot} model has no frame named "
                       f"{meta.sensor_frame!r}{hint}")
    if log.q.shape[1] != model.nq:
        raise LogError(f"{log.source}: {log.q.shape[1]} joint columns q1 … q{log.q.shape[1]}, "
                       f"expected {model.nq} for the {meta.robot} model")
    return RobotModel(model, meta.sensor_frame, gravity=meta.gravity)


class _Grid:
    """Puts the streams of one log on a common grid, and smooths and differentiates them there.

    ``boundary`` (s): where the held-out part starts. Cutoffs and noise floors are taken from
    the part before it only, and each part is filtered and differentiated on its own, so
    nothing of the held-out part reaches the kinematics of the fitting part.
    """

    def __init__(self, log: MeasuredLog, boundary: float | None, padtype: str = "odd") -> None:
        self.padtype = padtype
        self.t_log = log.t
        self.t = uniform_grid(log.t)
        self.rate = 1.0 / float(self.t[1] - self.t[0]) if len(self.t) > 1 else 1.0
        # dropped rows: grid times far from every row. A stream that repeats its value is not
        # silent (it may be at rest); only missing rows make a gap.
        index = np.clip(np.searchsorted(self.t_log, self.t), 1, len(self.t_log) - 1)
        nearest = np.minimum(np.abs(self.t - self.t_log[index - 1]), np.abs(self.t_log[index] - self.t))
        self.valid = nearest <= GAP_INTERVALS / self.rate
        cut = len(self.t) if boundary is None else int(np.searchsorted(self.t, boundary))
        self.segments = [part for part in (slice(0, cut), slice(cut, len(self.t))) if part.stop > part.start]
        self.fit = self.segments[0]
        self.cutoffs: list[float] = []

    def stream(self, values: np.ndarray) -> np.ndarray:
        """A log stream on the grid, from its fresh samples only
        (:func:`oed.model.signals.stream_on_grid`)."""
        return stream_on_grid(self.t_log, values, self.t)[0]

    def lowpass(self, values: np.ndarray, cutoff: float) -> np.ndarray:
        out = np.empty_like(values)
        for part in self.segments:
            out[part] = lowpass(values[part], self.rate, cutoff, self.padtype)
        return out

    def derivative(self, values: np.ndarray) -> np.ndarray:
        out = np.empty_like(values)
        for part in self.segments:
            out[part] = derivative(values[part], self.rate) if part.stop - part.start > 1 else 0.0
        return out

    def smooth(self, values: np.ndarray) -> tuple[np.ndarray, float]:
        """Zero-phase low-pass at the stream's own bandwidth (of the fitting part): (smoothed, Hz)."""
        cutoff = signal_bandwidth(values[self.fit], self.rate)
        self.cutoffs.append(cutoff)
        return self.lowpass(values, cutoff), cutoff

    def logged_or_derivative(self, logged: np.ndarray | None, parent: np.ndarray, cutoff: float,
                             sources: dict, name: str, parent_name: str) -> np.ndarray:
        """A logged derivative stream, smoothed; or, when the log has none, the smoothed derivative
        of its parent (already on the grid) at the parent's cutoff. ``sources`` records which."""
        if logged is not None:
            sources[name] = "logged, smoothed"
            return self.smooth(self.stream(logged))[0]
        sources[name] = f"differentiated {parent_name}"
        return self.lowpass(self.derivative(parent), cutoff)

    def in_band_noise(self, values: np.ndarray, bandwidth: float, order: int) -> float:
        """Noise power in (0, bandwidth] of the ``order``-th derivative of a stream, from its floor."""
        floor = noise_floor(values[self.fit], self.rate)
        return floor * (2 * np.pi) ** (2 * order) * bandwidth ** (2 * order + 1) / (2 * order + 1)

    def trim_edges(self) -> None:
        """Leave out the samples at the ends of each part where central differences see one side.

        The zero-phase low-pass is padded by a reflection of the signal
        (:func:`oed.model.signals.lowpass`), which continues value and slope; so only the
        one-sided difference stencils at the very ends are left out:
        a log at rest at its ends loses nothing else.
        """
        for part in self.segments:
            length = part.stop - part.start
            edge = min(EDGE_SAMPLES, length // 4)
            self.valid[part.start:part.start + edge] = False
            self.valid[part.stop - edge:part.stop] = False


def _continuous_quaternions(quaternions: np.ndarray) -> np.ndarray:
    """Flip signs so that consecutive quaternions lie in the same hemisphere (q and −q are one rotation)."""
    q = quaternions.copy()
    flips = np.r_[1.0, np.sign(np.einsum("ij,ij->i", q[1:], q[:-1]))]
    flips[flips == 0] = 1.0
    return q * np.cumprod(flips)[:, None]


def _body_rate_from_quaternions(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """ω = 2 vec(q̄ ⊗ q̇) (N, 3) rad/s in the body frame, for unit quaternions [w, x, y, z]."""
    w, v = q[:, 0], q[:, 1:]
    dw, dv = dq[:, 0], dq[:, 1:]
    return 2.0 * (w[:, None] * dv - dw[:, None] * v - np.cross(v, dv))


def log_motion(log: MeasuredLog, robot=None, boundary: float | None = None) -> LogMotion:
    """ω, ω̇, a − g (sensor frame) and the wrench of ``log`` on a uniform grid (see the module doc).

    ``robot``: a :class:`~oed.model.robot.RobotModel` for joint logs (default: the one the
    metadata names). ``boundary`` (s): the start of a held-out part, processed apart.

    **The ends of each part**: every zero-phase filter is padded by an odd reflection (value
    and slope continue). A log at rest at an end is filtered there as if the rest went on; one
    that moves through its end is not, for about a period of the cutoff. Which it is, the data
    tell: the kinematics are computed twice, with odd and with even reflections, and a grid
    time where an alternative's two versions differ by more than :data:`EDGE_TOLERANCE` of its
    RMS over its part depends on the padding, not on the log, and is left out for that
    alternative (``alternative_valid``). At rest the two reflections agree and nothing is lost.
    """
    if len(log.t) < 8:
        raise LogError(f"{log.source}: {len(log.t)} samples; at least 8 are needed to estimate anything")
    steps = np.diff(log.t)
    span = (log.t[-1] - log.t[0]) / np.median(steps) + 1
    if span > 2 * len(log.t):  # more than half of a uniform grid would be empty
        r = int(np.argmax(steps)) + 1
        raise LogError(f"{log.source}: row {r + 2}, column t: time jumps from {log.t[r - 1]:.6g} to "
                       f"{log.t[r]:.6g} s, {steps[r - 1] / np.median(steps):.3g}× the median step; more than "
                       "half the log's time would hold no rows (split the log at the jump)")
    if log.metadata.kinematics == "joints" and robot is None:
        robot = robot_for_log(log)
    motion = _log_motion(log, robot, boundary, "odd")
    mirror = _log_motion(log, robot, boundary, "even")
    cut = len(motion.t) if boundary is None else int(np.searchsorted(motion.t, boundary))
    parts = [part for part in (slice(0, cut), slice(cut, len(motion.t))) if part.stop > part.start]
    masks = {signal: {name: _padding_free(values, mirror.alternatives[signal][name], parts)
                      for name, values in names.items()}
             for signal, names in motion.alternatives.items()}
    out = dataclasses.replace(motion, base_valid=motion.valid.copy(), alternative_valid=masks)
    chosen = motion.chosen
    key = "logged" if chosen["domega"] == "logged" else f"differentiated {chosen['omega']}"
    return dataclasses.replace(out, valid=out.valid_for([("omega", chosen["omega"]), ("domega", key),
                                                         ("specific_force", chosen["specific_force"])]))


def _padding_free(values: np.ndarray, mirrored: np.ndarray, parts: list[slice]) -> np.ndarray:
    """Grid times (M,) bool where a signal (M, 3) and its even-padded twin agree to EDGE_TOLERANCE
    of its RMS over each part."""
    ok = np.ones(len(values), dtype=bool)
    for part in parts:
        scale = np.sqrt(np.mean(np.sum(values[part] ** 2, axis=1)))
        difference = np.linalg.norm(values[part] - mirrored[part], axis=1)
        ok[part] = difference <= EDGE_TOLERANCE * max(scale, np.finfo(float).tiny)
    return ok


def _log_motion(log: MeasuredLog, robot, boundary: float | None, padtype: str) -> LogMotion:
    grid = _Grid(log, boundary, padtype)
    wrench = grid.stream(log.wrench)
    sources: dict[str, str] = {}
    alternatives: dict = {"omega": {}, "domega": {}, "specific_force": {}}
    if log.metadata.kinematics == "joints":
        omega, domega, specific_force, bandwidth, chosen = _joint_motion(log, grid, robot, sources,
                                                                         alternatives)
    else:
        omega, domega, specific_force, bandwidth, chosen = _pose_motion(log, grid, sources, alternatives)
    grid.trim_edges()
    return LogMotion(t=grid.t, rate=grid.rate, omega=omega, domega=domega, specific_force=specific_force,
                     wrench=wrench, valid=grid.valid, bandwidth_hz=bandwidth, sources=sources,
                     alternatives=alternatives, chosen=chosen)


def _moving(values: np.ndarray | None, name: str, sources: dict) -> np.ndarray | None:
    """A logged derivative stream, or None when it never changes (a stream stuck at its first value
    carries nothing; the derivative of its parent is used instead, and the report says so)."""
    if values is None:
        return None
    if np.all(values == values[0]):
        sources[f"{name} ignored"] = "the logged stream never changes"
        return None
    return values


def _joint_motion(log: MeasuredLog, grid: _Grid, robot, sources: dict, alternatives: dict):
    robot = robot_for_log(log) if robot is None else robot
    q, bandwidth = grid.smooth(grid.stream(log.q))
    log = dataclasses.replace(log, dq=_moving(log.dq, "dq", sources), ddq=_moving(log.ddq, "ddq", sources))
    dq = grid.logged_or_derivative(log.dq, q, bandwidth, sources, "dq", "q")
    ddq = grid.logged_or_derivative(log.ddq, dq, bandwidth, sources, "ddq", "dq")
    n = len(grid.t)
    _, omega, domega, specific_force, _ = robot.node_function.map(n)(q.T, dq.T, ddq.T)
    # quasi-static: the same orientation, the linear acceleration neglected (a − g = −Rᵀ g)
    still = np.zeros_like(q.T)
    _, _, _, quasi_static, _ = robot.node_function.map(n)(q.T, still, still)
    sources["kinematics"] = f"forward kinematics of {log.metadata.robot} to {log.metadata.sensor_frame}"
    omega, domega = np.asarray(omega).T, np.asarray(domega).T
    alternatives["omega"]["joints"] = omega
    alternatives["domega"]["differentiated joints"] = domega
    alternatives["specific_force"]["position"] = np.asarray(specific_force).T
    alternatives["specific_force"]["quasi-static"] = np.asarray(quasi_static).T
    chosen = {"omega": "joints", "domega": "differentiated", "specific_force": "position"}
    return omega, domega, alternatives["specific_force"]["position"], bandwidth, chosen


def _pose_motion(log: MeasuredLog, grid: _Grid, sources: dict, alternatives: dict):
    log = dataclasses.replace(log, omega=_moving(log.omega, "omega", sources),
                              acc=_moving(log.acc, "acc", sources),
                              domega=_moving(log.domega, "domega", sources))
    quaternion = grid.stream(_continuous_quaternions(log.quaternion))
    quaternion_smooth, q_band = grid.smooth(quaternion)
    quaternion_smooth /= np.linalg.norm(quaternion_smooth, axis=1, keepdims=True)
    rotations = np.array([quaternion_to_rotation(q) for q in quaternion_smooth])
    omega = _body_rate_from_quaternions(quaternion_smooth, grid.derivative(quaternion_smooth))
    bandwidth = q_band
    chosen = {"omega": "pose", "domega": "differentiated", "specific_force": "position"}
    sources["omega"] = "differentiated pose"
    alternatives["omega"]["pose"] = omega
    alternatives["domega"]["differentiated pose"] = grid.lowpass(grid.derivative(omega), q_band)
    if log.omega is not None:
        gyro = grid.stream(log.omega)
        gyro_smooth, gyro_band = grid.smooth(gyro)
        alternatives["omega"]["gyro"] = gyro_smooth
        alternatives["domega"]["differentiated gyro"] = grid.lowpass(grid.derivative(gyro_smooth), gyro_band)
        band = max(gyro_band, q_band)  # both judged over one band
        # ω = 2 q̄ ⊗ q̇: the quaternion's rate noise counts twice in amplitude (the first guess;
        # the loop chooses by held-out prediction)
        if grid.in_band_noise(gyro, band, 0) <= 4 * grid.in_band_noise(quaternion, band, 1):
            omega, bandwidth = gyro_smooth, gyro_band
            sources["omega"] = "gyroscope, smoothed"
            chosen["omega"] = "gyro"
    domega = grid.logged_or_derivative(log.domega, omega, bandwidth, sources, "domega", "ω")
    if log.domega is not None:
        alternatives["domega"]["logged"] = domega
        # the first guess (the loop's tie-break, which held-out prediction overrides): the logged
        # stream when its in-band noise is below that of the differentiated ω it would replace
        raw = grid.stream(log.domega)
        parent = gyro if chosen["omega"] == "gyro" else quaternion
        factor = 1.0 if chosen["omega"] == "gyro" else 4.0  # ω = 2 q̄ ⊗ q̇, as above
        if grid.in_band_noise(raw, bandwidth, 0) <= factor * grid.in_band_noise(parent, bandwidth, 1):
            chosen["domega"] = "logged"
        else:
            domega = alternatives["domega"][f"differentiated {chosen['omega']}"]
            sources["domega"] = f"differentiated {chosen['omega']} (less in-band noise than the logged ω̇)"
    gravity_world = np.asarray(log.metadata.gravity)
    position = grid.stream(log.position)
    position_smooth, p_band = grid.smooth(position)
    acceleration_world = grid.lowpass(grid.derivative(grid.derivative(position_smooth)), p_band)
    specific_force = np.einsum("kji,kj->ki", rotations, acceleration_world - gravity_world)
    sources["specific_force"] = "differentiated position and pose"
    alternatives["specific_force"]["position"] = specific_force
    alternatives["specific_force"]["quasi-static"] = np.einsum("kji,j->ki", rotations, -gravity_world)
    if log.acc is not None:
        accelerometer = grid.stream(log.acc)
        accelerometer_smooth, a_band = grid.smooth(accelerometer)
        alternatives["specific_force"]["accelerometer"] = accelerometer_smooth
        cutoff = a_band / 2
        while cutoff >= LOWEST_CUTOFF_HZ:  # the smoothing cutoff is a candidate too
            smoothed = grid.lowpass(accelerometer, cutoff)
            alternatives["specific_force"][f"accelerometer {cutoff:.3g} Hz"] = smoothed
            cutoff /= 2
        band = max(a_band, p_band)
        # Rᵀ (p̈ − g): the position's acceleration noise, and the orientation's noise times g
        # (an angle error of 2 |δq| tilts g by it)
        from_pose = (grid.in_band_noise(position, band, 2)
                     + 4 * float(gravity_world @ gravity_world) * grid.in_band_noise(quaternion, band, 0))
        if grid.in_band_noise(accelerometer, band, 0) < from_pose:
            specific_force = accelerometer_smooth
            sources["specific_force"] = "accelerometer, smoothed"
            chosen["specific_force"] = "accelerometer"
    return omega, domega, specific_force, bandwidth, chosen
