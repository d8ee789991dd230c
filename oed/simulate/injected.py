"""The effects the simulator injects into a log: bias, drift, delay, misalignment, scale, flexible.

Written independently of the estimator's effect library (:mod:`oed.model.effects`): the
simulator is the test oracle. Names and parameters as in ``docs/outputs.md`` (SI, sensor frame).
The delay is not here: :func:`oed.simulate.measurements.simulate_measurements` evaluates the
motion at t − d, exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oed.errors import SimulationError


def _finite_vector(name: str, values, length: int) -> tuple[float, ...]:
    """``values`` as a tuple of ``length`` finite floats, or a :class:`SimulationError` naming ``name``."""
    try:
        array = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        array = np.array([np.nan])
    if array.size != length or not np.all(np.isfinite(array)):
        raise SimulationError(f"{name}: expected {length} finite number(s), got {values!r}")
    return tuple(float(v) for v in array)


def _finite_number(name: str, value, low: float | None = None, strict: bool = False) -> float:
    number = _finite_vector(name, value, 1)[0]
    if low is not None and (number <= low if strict else number < low):
        raise SimulationError(f"{name}: expected a number {'>' if strict else '≥'} {low:g}, got {value!r}")
    return number


@dataclass(frozen=True)
class InjectedBias:
    """A constant offset added to the wrench (a sensor tared without the object, thermal offset).

    ``force`` (3,) N and ``torque`` (3,) N·m, sensor frame.
    """

    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", _finite_vector("bias.force", self.force, 3))
        object.__setattr__(self, "torque", _finite_vector("bias.torque", self.torque, 3))


@dataclass(frozen=True)
class InjectedDrift:
    """A bias that grows linearly in time (the sensor warming up): logged += rate · (t − t_first_row).

    ``force_rate`` (3,) N/s and ``torque_rate`` (3,) N·m/s, sensor frame.
    """

    force_rate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_rate: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force_rate", _finite_vector("drift.force_rate", self.force_rate, 3))
        object.__setattr__(self, "torque_rate", _finite_vector("drift.torque_rate", self.torque_rate, 3))


@dataclass(frozen=True)
class InjectedDelay:
    """The wrench stream lags the kinematics by ``delay_s`` s.

    Positive when the row at t holds the wrench of t − delay_s. Physically: the sensor's
    filter and transport latency against the robot's joint encoders.
    """

    delay_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "delay_s", _finite_number("delay.delay_s", self.delay_s))


@dataclass(frozen=True)
class InjectedMisalignment:
    """The real sensor axes are rotated from the declared ones by ``rotation_vector`` (3,) rad.

    The logged force is Rᵀ f and the logged torque Rᵀ τ, R = exp(S(rotation_vector)), f and τ
    in the declared axes (a sensor mounted a few degrees off its drawing).
    """

    rotation_vector: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "rotation_vector",
                           _finite_vector("misalignment.rotation_vector", self.rotation_vector, 3))

    @property
    def rotation(self) -> np.ndarray:
        """R (3, 3), real axes → declared axes."""
        from scipy.spatial.transform import Rotation

        return Rotation.from_rotvec(np.array(self.rotation_vector)).as_matrix()


@dataclass(frozen=True)
class InjectedScale:
    """Per-axis gains of the wrench (a wrong calibration matrix diagonal): logged_i = gain_i · wrench_i.

    ``force`` (3,) and ``torque`` (3,), dimensionless; 1 is none.
    """

    force: tuple[float, float, float] = (1.0, 1.0, 1.0)
    torque: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", _finite_vector("scale.force", self.force, 3))
        object.__setattr__(self, "torque", _finite_vector("scale.torque", self.torque, 3))


@dataclass(frozen=True)
class InjectedFlexible:
    """A compliant mode between sensor and object: a spring and a damper in parallel.

    The object's wrench u reaches the sensor through
    ``H(s) = (2ζω s + ω²) / (s² + 2ζω s + ω²)``, ω = 2π ``frequency_hz`` (Hz), ζ =
    ``damping_ratio``; DC gain 1, so it shows only when the motion has energy near the mode
    (a soft grasp, a long tool).
    """

    frequency_hz: float
    damping_ratio: float
    #: the mode's gain on each axis (fx fy fz tx ty tz): logged_a = w_a + g_a (H ∗ w_a − w_a);
    #: None: every axis goes through the mode whole (g = 1)
    gains: tuple[float, float, float, float, float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "frequency_hz",
                           _finite_number("flexible.frequency_hz", self.frequency_hz, 0.0, strict=True))
        object.__setattr__(self, "damping_ratio",
                           _finite_number("flexible.damping_ratio", self.damping_ratio, 0.0))
        if self.gains is not None:
            object.__setattr__(self, "gains", _finite_vector("flexible.gains", self.gains, 6))

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of one channel (controllable canonical form of H)."""
        w, z = 2 * np.pi * self.frequency_hz, self.damping_ratio
        A = np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
        return A, np.array([[0.0], [1.0]]), np.array([[w * w, 2 * z * w]]), np.zeros((1, 1))


@dataclass(frozen=True)
class InjectedModes:
    """Several compliant modes, each with its gain per axis: logged_a = w_a + Σ_k g_ka (H_k ∗ w_a − w_a).

    A grasp compliant about three hinges (:meth:`hinges`) is three lightly damped modes, one per
    axis, each at its own frequency: the torque about a hinge's axis is passed on through the
    hinge's spring and damper, the forces and the other torques rigidly (a hinge stiff in
    translation). ``modes``: :class:`InjectedFlexible` with ``gains``.
    """

    modes: tuple[InjectedFlexible, ...]

    def __post_init__(self) -> None:
        if not self.modes or any(m.gains is None for m in self.modes):
            raise SimulationError("flexible: several modes need their gains, 8 numbers per mode "
                                  "(F, ZETA, six axis gains)")

    @classmethod
    def hinges(cls, values) -> InjectedModes:
        """Three hinges about the sensor's x, y, z axes: ``values`` = F1, ZETA1, F2, ZETA2, F3, ZETA3."""
        values = _finite_vector("hinges", values, 6)
        return cls(tuple(InjectedFlexible(values[2 * i], values[2 * i + 1],
                                          tuple(float(3 + i == a) for a in range(6))) for i in range(3)))


#: Effect name → (type, number of values on the command line), in the order they act.
#: Any one injected effect.
InjectedEffect = (InjectedFlexible | InjectedDelay | InjectedMisalignment | InjectedScale | InjectedBias
                  | InjectedDrift)

#: The injected effects by name: class and number of values, in the order they act (the oracle's
#: own statement of the chain; a test holds it to :data:`oed.model.effects.CHAIN`).
INJECTED: dict[str, tuple[type, int]] = {
    "flexible": (InjectedFlexible, 2), "delay": (InjectedDelay, 1), "misalignment": (InjectedMisalignment, 3),
    "scale": (InjectedScale, 6), "bias": (InjectedBias, 6), "drift": (InjectedDrift, 6),
}


@dataclass(frozen=True)
class Effects:
    """The injected effects, each None when absent (names and parameters: the cli contract's)."""

    flexible: InjectedFlexible | InjectedModes | None = None
    delay: InjectedDelay | None = None
    misalignment: InjectedMisalignment | None = None
    scale: InjectedScale | None = None
    bias: InjectedBias | None = None
    drift: InjectedDrift | None = None

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the effects present, in the order they act."""
        return tuple(name for name in INJECTED if getattr(self, name) is not None)


def effect_from_values(name: str, values) -> InjectedEffect:
    """An effect from its name and a flat list of values (``bias``: fx fy fz tx ty tz, SI units).

    ``bias``, ``drift``, ``scale``: 6 values (force axes, then torque axes); ``delay``: 1 (s);
    ``misalignment``: 3 (rad); ``flexible``: 2 (Hz, damping ratio), or 8 per mode (Hz, damping
    ratio, six axis gains); ``hinges``: 6 (Hz and damping ratio of the hinges about x, y, z).
    """
    if name == "hinges":
        return InjectedModes.hinges(values)
    if name == "flexible" and np.size(values) != 2:
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.size % 8 or not values.size:
            raise SimulationError(f"flexible: expected 2 numbers (F, ZETA) or 8 per mode (F, ZETA, six "
                                  f"axis gains), got {values.size}")
        return InjectedModes(tuple(InjectedFlexible(m[0], m[1], tuple(m[2:])) for m in values.reshape(-1, 8)))
    if name not in INJECTED:
        raise SimulationError(f"unknown effect {name!r}; expected one of {', '.join(INJECTED)}")
    kind, count = INJECTED[name]
    values = _finite_vector(name, values, count)
    if count == 6:
        return kind(values[:3], values[3:])
    if count == 3:
        return kind(values)
    return kind(*values)


def parse_effect(text: str) -> tuple[str, InjectedEffect]:
    """``"NAME=V1,V2,..."`` → (name, effect); e.g. ``"delay=0.004"``, ``"bias=0.5,0,0,0,0,0.01"``."""
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not values.strip():
        raise SimulationError(f"{text!r}: expected NAME=V1,V2,... with NAME one of {', '.join(INJECTED)}")
    if name == "hinges":  # three modes: the flexible effect
        try:
            return "flexible", effect_from_values(name, [float(v) for v in values.split(",")])
        except ValueError:
            raise SimulationError(f"hinges: expected 6 comma-separated numbers, got {values!r}") from None
    if name not in INJECTED:
        raise SimulationError(f"unknown effect {name!r}; expected one of {', '.join(INJECTED)}")
    try:
        numbers = [float(v) for v in values.split(",")]
    except ValueError:
        count = INJECTED[name][1]
        expected = "a number" if count == 1 else f"{count} comma-separated numbers"
        raise SimulationError(f"{name}: expected {expected}, got {values!r}") from None
    return name, effect_from_values(name, numbers)


def parse_effects(texts) -> Effects:
    """:class:`Effects` from ``"NAME=V1,..."`` strings (each name at most once)."""
    found: dict[str, object] = {}
    for text in texts:
        name, effect = parse_effect(text)
        if name in found:
            raise SimulationError(f"{name}: given twice; give each effect at most once")
        found[name] = effect
    return Effects(**found)



def flexible_response(wrench: np.ndarray, t: np.ndarray,
                      mode: InjectedFlexible | InjectedModes) -> np.ndarray:
    """The wrench (N, 6) after the mode ``H(s)`` of :class:`InjectedFlexible`, per channel (with its
    gains: w + g (H ∗ w − w)), or after each mode of :class:`InjectedModes` (w + Σ_k g_k (H_k ∗ w − w)).

    Continuous-time simulation (``scipy.signal.lsim``, input linear between samples) from
    the steady state of the first sample, at the times ``t`` (N,) s, increasing. lsim needs
    even steps, so each run of equal steps is one call, carrying the state to the next
    (a retimed trajectory's last step is often shorter).
    """
    from scipy.signal import lsim

    t = np.asarray(t, dtype=float)
    wrench = np.asarray(wrench, dtype=float)
    if isinstance(mode, InjectedModes):
        return wrench + sum(flexible_response(wrench, t, m) - wrench for m in mode.modes)
    if mode.gains is not None:
        whole = flexible_response(wrench, t, InjectedFlexible(mode.frequency_hz, mode.damping_ratio))
        return wrench + np.asarray(mode.gains) * (whole - wrench)
    A1, B1, C1, D1 = mode.state_space()
    eye = np.eye(wrench.shape[1])
    A, B, C, D = (np.kron(eye, M) for M in (A1, B1, C1, D1))
    state = -np.linalg.solve(A, B @ wrench[0])  # steady state: A x + B u = 0
    out = np.empty_like(wrench)
    out[0] = C @ state + D @ wrench[0]
    for first, last in _even_runs(t):
        _, response, states = lsim((A, B, C, D), wrench[first:last + 1], t[first:last + 1] - t[first],
                                   X0=state)
        out[first + 1:last + 1] = np.asarray(response).reshape(-1, wrench.shape[1])[1:]
        state = np.asarray(states).reshape(-1, A.shape[0])[-1]
    return out


def _even_runs(t: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) sample indices of the runs of equal steps of ``t`` (to 1e-6 of the step)."""
    runs, first = [], 0
    steps = np.diff(t)
    for k in range(1, len(steps)):
        if abs(steps[k] - steps[first]) > 1e-6 * steps[first]:
            runs.append((first, k))
            first = k
    if len(steps):
        runs.append((first, len(steps)))
    return runs


def apply_effects(wrench: np.ndarray, t: np.ndarray, effects: Effects) -> np.ndarray:
    """The effects after the delay, in order: flexible, misalignment, scale, bias and drift.

    ``wrench`` (N, 6) is the rigid wrench at the delayed times t − delay_s already; the mode
    is time invariant, so filtering the delayed wrench is delaying the filtered one.
    """
    out = np.array(wrench, dtype=float)
    if effects.flexible is not None:
        out = flexible_response(out, t, effects.flexible)
    if effects.misalignment is not None:
        R = effects.misalignment.rotation
        out = np.hstack([out[:, :3] @ R, out[:, 3:] @ R])  # rows of Rᵀ w
    if effects.scale is not None:
        out = out * np.r_[effects.scale.force, effects.scale.torque]
    if effects.bias is not None:
        out = out + np.r_[effects.bias.force, effects.bias.torque]
    if effects.drift is not None:
        out = out + np.outer(t - t[0], np.r_[effects.drift.force_rate, effects.drift.torque_rate])
    return out

