"""Problem specifications: YAML → frozen, validated dataclasses.

A spec is validated once, here; every error names the file and the dotted
key path and says what was expected (unknown keys are errors too, so that a
typo cannot silently fall back to a default). See ``problems/*.yaml`` and the
README for the format.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from oed.errors import SpecError
from oed.spec.enums import Criterion, Phase, QuadratureRule, RetimeMode
from oed.spec.shapes import SHAPE_SIZES, Shape


@dataclass(frozen=True)
class RobotSpec:
    """The arm (joint-space problems only)."""

    model: str = "panda"  # example-robot-data name
    sensor_frame: str = "panda_hand_tcp"  # frame in which the object is held
    locked_joints: tuple[str, ...] = ("panda_finger_joint1", "panda_finger_joint2")
    home: tuple[float, ...] | None = None  # rad; the Panda's ready pose when None
    # rad: where execute.csv's approach starts and its return ends; robot.home when None
    approach_from: tuple[float, ...] | None = None


@dataclass(frozen=True)
class ObjectSpec:
    """Nominal held object: mass kg, COM m and inertia about the COM kg·m², sensor axes."""

    mass: float = 1.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.05)
    inertia: tuple[tuple[float, ...], ...] = ((0.002, 0, 0), (0, 0.002, 0), (0, 0, 0.002))
    # m: the object's characteristic size L for the full phase's parameter scales (m, m L, m L²);
    # None: the radius of gyration sqrt(trace(I_c)/m)
    size: float | None = None
    shape: Shape | None = None  # its solid, for the collision checks (sensor frame)


@dataclass(frozen=True)
class CollisionSpec:
    """Collision checks of the written trajectories (joint space)."""

    check: bool = True
    margin: float = 0.01  # m, the safety distance every pair must keep
    # keep the sphere proxy (oed.collision_proxy) above the margin at the nodes of the design
    constrain: bool = True
    obstacles: tuple[Shape, ...] = ()  # world frame; planes, boxes, cylinders, spheres


@dataclass(frozen=True)
class ExcitationSpec:
    """The trajectory parameterisation.

    ``fourier``: rest-to-rest joint Fourier series (joint space, needs ``robot``);
    ``bspline``: rest-to-rest quintic joint B-splines (joint space, local support);
    ``segments``: the seed paper's sinusoidal ω segments (task space, no robot).
    """

    kind: str = "fourier"
    harmonics: int = 5  # fourier: number of harmonics L (≥ 2)
    control_points: int = 8  # bspline: free interior control points per joint (≥ 1)
    center: str = "free"  # joint space: "free" (optimised) or "home" (q(0) = q(T) = home)
    center_range: float = 0.5  # joint space: random starts draw q_c within home ± this, rad
    segments: int = 20  # segments: number of segments K
    omega_max: float = 1.0  # segments: box bound on control points, rad/s
    rest_to_rest: bool = False  # segments: first and last control point 0
    initial_orientation: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0)  # segments: quaternion wxyz


@dataclass(frozen=True)
class LimitsSpec:
    """Which limits are enforced at the quadrature nodes, and how much margin is kept.

    ``margin`` (0 ≤ margin < 1) shrinks velocity, acceleration, jerk and torque
    limits to (1 - margin) of their value, and the joint range by margin/2 of
    its width at each end.
    """

    margin: float = 0.05
    position: bool = True
    velocity: bool = True
    acceleration: bool = True
    jerk: bool = True
    torque: bool = True
    # N·m/s per joint: None off, or the limit (the robot's published one unless the spec gives a number)
    torque_rate: float | None = None
    table_height: float | None = None  # m, minimum height of the sensor origin (world z)
    grid: int = 0  # evenly spaced times where position…jerk are enforced; 0: at the nodes
    refinements: int = 3  # re-solves that tighten node bounds where the dense check finds excess


@dataclass(frozen=True)
class NoiseSpec:
    """Sensor noise standard deviations per axis: force N, torque N·m."""

    force: float = 0.05
    torque: float = 0.005


@dataclass(frozen=True)
class QuadratureSpec:
    rule: QuadratureRule = QuadratureRule.TRAPEZOID
    nodes: int = 101
    order: int = 3  # gauss-legendre points per interval


@dataclass(frozen=True)
class SolverSpec:
    """Ipopt settings."""

    max_iter: int = 300
    tol: float = 1e-7
    hessian: str = "exact"  # "exact" or "limited-memory"
    max_cpu_time: float = 60.0  # s per start
    # Ipopt's barrier update: "monotone" (from mu_init) or "adaptive"; "auto" is monotone in
    # task space, where it saves about a fifth of the iterations, and adaptive in joint space.
    barrier: str = "auto"
    mu_init: float = 0.01  # initial barrier parameter of the monotone update


@dataclass(frozen=True)
class MultistartSpec:
    starts: int = 8
    seed: int = 0


@dataclass(frozen=True)
class Spec:
    """A validated design problem."""

    name: str
    phase: Phase
    criterion: Criterion
    duration: float  # s
    excitation: ExcitationSpec
    robot: RobotSpec | None = None
    object: ObjectSpec = field(default_factory=ObjectSpec)
    limits: LimitsSpec = field(default_factory=LimitsSpec)
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    quadrature: QuadratureSpec = field(default_factory=QuadratureSpec)
    solver: SolverSpec = field(default_factory=SolverSpec)
    multistart: MultistartSpec = field(default_factory=MultistartSpec)
    output_rate: float = 1000.0  # Hz, of trajectory.csv
    retime: RetimeMode = RetimeMode.AUTO  # joint space: how trajectory.csv is timed
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)  # m/s², world
    # sensor effects whose parameters are estimated with the object's (see oed.nuisance)
    nuisance: tuple[str, ...] = ()
    # the parameters' characteristic magnitudes (n,), overriding the phase's defaults
    parameter_scales: tuple[float, ...] | None = None
    collision: CollisionSpec = field(default_factory=CollisionSpec)
    source: str = "<spec>"

    @property
    def task_space(self) -> bool:
        return self.excitation.kind == "segments"

    @property
    def scales(self):
        """The parameters' characteristic magnitudes (n,): ``parameter_scales``, or the phase's
        defaults from the nominal object (:func:`oed.gramian.parameter_scales`)."""
        from oed.model.gramian import characteristic_size, parameter_scales

        if self.parameter_scales is not None:
            return np.asarray(self.parameter_scales, dtype=float)
        size = self.object.size or characteristic_size(self.object.mass, self.object.inertia)
        return parameter_scales(self.phase, self.object.mass, size)


class _Section:
    """Reads one mapping of the YAML, tracking the key path and the keys used."""

    def __init__(self, data: Any, source: str, path: str) -> None:
        if not isinstance(data, dict):
            raise SpecError(source, path, f"expected a mapping, got {type(data).__name__}")
        self.data, self.source, self.path, self.used = data, source, path, set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, message: str) -> SpecError:
        return SpecError(self.source, self.key(name), message)

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: Any = None) -> Any:
        self.used.add(name)
        return self.data.get(name, default)

    def number(self, name: str, default: float | None, *, low: float | None = None,
               high: float | None = None, strict_low: bool = False, integer: bool = False):
        value = self.raw(name, default)
        if value is None and default is None and name not in self.data:
            return None
        kind = "an integer" if integer else "a number"
        if isinstance(value, bool) or not isinstance(value, int | float) or (
                integer and not isinstance(value, int)) or not math.isfinite(value):
            raise self.error(name, f"expected {kind}, got {value!r}")
        if low is not None and (value <= low if strict_low else value < low):
            raise self.error(name, f"expected {kind} {'>' if strict_low else '≥'} {low}, got {value!r}")
        if high is not None and value > high:
            raise self.error(name, f"expected {kind} ≤ {high}, got {value!r}")
        return int(value) if integer else float(value)

    def flag(self, name: str, default: bool) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {value!r}")
        return value

    def choice(self, name: str, default: str, options) -> str:
        value = self.raw(name, default)
        valid = [str(o) for o in options]
        if value not in valid:
            raise self.error(name, f"expected one of {', '.join(valid)}, got {value!r}")
        return value

    def vector(self, name: str, default, length: int | None):
        if name not in self.data and default is None:
            self.used.add(name)
            return None
        value = self.raw(name, default)
        if (not isinstance(value, list | tuple) or (length is not None and len(value) != length)
                or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                           for v in value)):
            size = f"{length} numbers" if length else "numbers"
            raise self.error(name, f"expected a list of {size}, got {value!r}")
        return tuple(float(v) for v in value)

    def text(self, name: str, default: str) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str) or not value:
            raise self.error(name, f"expected a non-empty string, got {value!r}")
        return value

    def section(self, name: str) -> _Section:
        return _Section(self.raw(name, {}) or {}, self.source, self.key(name))

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used, key=str)
        if unknown:
            raise SpecError(self.source, self.key(str(unknown[0])),
                            f"unknown key; valid keys here: {', '.join(sorted(self.used))}")


def _robot(sec: _Section) -> RobotSpec:
    d = RobotSpec()
    locked = sec.raw("locked_joints", list(d.locked_joints))
    if not isinstance(locked, list) or not all(isinstance(v, str) for v in locked):
        raise sec.error("locked_joints", f"expected a list of joint names, got {locked!r}")
    spec = RobotSpec(model=sec.choice("model", d.model, ["panda"]),
                     sensor_frame=sec.text("sensor_frame", d.sensor_frame),
                     locked_joints=tuple(locked), home=sec.vector("home", None, 7),
                     approach_from=sec.vector("approach_from", None, 7))
    sec.finish()
    return spec


def _shape(sec: _Section, plane: bool = False) -> Shape:
    """One solid: kind, size, position, rpy (or, for an obstacle, a plane at a height)."""
    kinds = [*SHAPE_SIZES, *(["plane"] if plane else [])]
    kind = sec.choice("kind", "box", kinds)
    if kind == "plane":
        height = sec.number("height", 0.0)
        sec.finish()
        return Shape.plane(height)
    count = SHAPE_SIZES[kind]
    what = {"box": "edge lengths x, y, z", "cylinder": "radius and length", "sphere": "radius"}[kind]
    if not sec.has("size"):
        raise sec.error("size", f"missing; a {kind} needs {count} positive "
                        f"number{'s' if count > 1 else ''} ({what}, m)")
    size = sec.vector("size", None, count)
    if min(size) <= 0:
        raise sec.error("size", f"expected {count} positive numbers ({what}, m), got {list(size)}")
    shape = Shape(kind, size, sec.vector("position", [0.0, 0.0, 0.0], 3),
                  sec.vector("rpy", [0.0, 0.0, 0.0], 3))
    sec.finish()
    return shape


def _collision(sec: _Section, robot: RobotSpec | None) -> CollisionSpec:
    d = CollisionSpec()
    check = sec.flag("check", robot is not None)
    if check and robot is None and sec.has("check"):
        raise sec.error("check", "a task-space problem has no arm to collide; remove this key")
    margin = sec.number("margin", d.margin, low=0)
    constrain = sec.flag("constrain", check)
    if constrain and robot is None and sec.has("constrain"):
        raise sec.error("constrain", "a task-space problem has no arm to collide; remove this key")
    if constrain and not check:
        raise sec.error("constrain", "collision constraints need collision.check: true (the written "
                        "trajectory is always checked against the meshes when the design avoids them)")
    raw = sec.raw("obstacles", [])
    if not isinstance(raw, list):
        raise sec.error("obstacles", f"expected a list of obstacles, got {raw!r}")
    obstacles = tuple(_shape(_Section(item, sec.source, sec.key(f"obstacles[{k}]")), plane=True)
                      for k, item in enumerate(raw))
    sec.finish()
    return CollisionSpec(check=check and robot is not None, margin=margin, obstacles=obstacles,
                         constrain=constrain and robot is not None)


def _object(sec: _Section) -> ObjectSpec:
    d = ObjectSpec()
    mass = sec.number("mass", d.mass, low=0, strict_low=True)
    shape = _shape(sec.section("shape")) if sec.has("shape") else None
    sec.used.add("shape")
    com_default = list(shape.position) if shape is not None else list(d.com)
    com = sec.vector("com", com_default, 3)
    inertia_default = ([list(r) for r in shape.inertia_about_centre(mass)] if shape is not None
                       else [list(r) for r in d.inertia])
    inertia_raw = sec.raw("inertia", inertia_default)
    try:
        inertia = np.array(inertia_raw, dtype=float)
        if inertia.shape == (3,):
            inertia = np.diag(inertia)
        ok = inertia.shape == (3, 3) and np.allclose(inertia, inertia.T)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise sec.error("inertia", "expected a symmetric 3x3 matrix or its 3 diagonal entries, kg·m²")
    eig = np.linalg.eigvalsh(inertia)
    if eig[0] <= 0 or eig[2] > eig[0] + eig[1] + 1e-12:
        raise sec.error("inertia", f"expected a physical inertia (positive, triangle inequality); "
                        f"eigenvalues {eig.round(6).tolist()}")
    size = sec.number("size", None, low=0, strict_low=True)
    sec.finish()
    return ObjectSpec(mass=mass, com=com, inertia=tuple(tuple(r) for r in inertia.tolist()), size=size,
                      shape=shape)


def _excitation(sec: _Section) -> ExcitationSpec:
    d = ExcitationSpec()
    kind = sec.choice("kind", d.kind, ["fourier", "bspline", "segments"])
    if kind == "fourier":
        spec = ExcitationSpec(kind=kind, harmonics=sec.number("harmonics", d.harmonics, low=2, integer=True),
                              center=sec.choice("center", d.center, ["free", "home"]),
                              center_range=sec.number("center_range", d.center_range, low=0))
    elif kind == "bspline":
        spec = ExcitationSpec(kind=kind, control_points=sec.number("control_points", d.control_points,
                                                                   low=1, integer=True),
                              center=sec.choice("center", d.center, ["free", "home"]),
                              center_range=sec.number("center_range", d.center_range, low=0))
    else:
        q = sec.vector("initial_orientation", list(d.initial_orientation), 4)
        if abs(np.linalg.norm(q) - 1) > 1e-6:
            raise sec.error("initial_orientation", f"expected a unit quaternion [w, x, y, z], got {list(q)}")
        spec = ExcitationSpec(kind=kind, segments=sec.number("segments", d.segments, low=1, integer=True),
                              omega_max=sec.number("omega_max", d.omega_max, low=0, strict_low=True),
                              rest_to_rest=sec.flag("rest_to_rest", d.rest_to_rest),
                              initial_orientation=q)
        if spec.rest_to_rest and spec.segments < 2:
            raise sec.error("segments", "expected at least 2 segments with rest_to_rest")
    sec.finish()
    return spec


#: Franka's published limit on the rate of change of a commanded joint torque, N·m/s (every joint).
PANDA_TORQUE_RATE_LIMIT = 1000.0


def _torque_rate(sec: _Section, robot: RobotSpec | None) -> float | None:
    """``limits.torque_rate``: true (the robot's published limit; the default for the Panda),
    false, or a number N·m/s."""
    default = robot is not None and robot.model == "panda"
    value = sec.raw("torque_rate", default)
    if isinstance(value, bool):
        if value and robot is None:
            raise sec.error("torque_rate", "a task-space problem has no joint torques; remove this key")
        if value and robot.model != "panda":
            raise sec.error("torque_rate", f"no published torque-rate limit is known for {robot.model!r}; "
                            "give the limit in N·m/s, or false")
        return PANDA_TORQUE_RATE_LIMIT if value else None
    if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
        raise sec.error("torque_rate", f"expected true, false or a limit in N·m/s (> 0), got {value!r}")
    if robot is None:
        raise sec.error("torque_rate", "a task-space problem has no joint torques; remove this key")
    return float(value)


def _limits(sec: _Section, robot: RobotSpec | None = None) -> LimitsSpec:
    d = LimitsSpec()
    spec = LimitsSpec(margin=sec.number("margin", d.margin, low=0, high=0.9),
                      position=sec.flag("position", d.position), velocity=sec.flag("velocity", d.velocity),
                      acceleration=sec.flag("acceleration", d.acceleration), jerk=sec.flag("jerk", d.jerk),
                      torque=sec.flag("torque", d.torque), torque_rate=_torque_rate(sec, robot),
                      table_height=sec.number("table_height", None),
                      grid=sec.number("grid", d.grid, low=0, integer=True),
                      refinements=sec.number("refinements", d.refinements, low=0, high=20, integer=True))
    if spec.grid == 1:
        raise sec.error("grid", "expected 0 (at the quadrature nodes) or at least 2 times")
    sec.finish()
    return spec


def _parameter_scales(top: _Section, phase: Phase) -> tuple[float, ...] | None:
    """``parameter_scales``: n positive magnitudes, one per parameter of the phase, in its order."""
    value = top.vector("parameter_scales", None, phase.n_parameters)
    if value is not None and min(value) <= 0:
        raise top.error("parameter_scales", f"expected {phase.n_parameters} positive magnitudes "
                        f"({', '.join(phase.parameter_names)}), got {list(value)}")
    return value


def _nuisance(top: _Section, phase: Phase) -> tuple[str, ...]:
    """``nuisance``: a list of sensor effects whose parameters the design marginalises."""
    from oed.design.nuisance import NUISANCE_EFFECTS

    value = top.raw("nuisance", [])
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
        raise top.error("nuisance", f"expected a list of effect names ({', '.join(NUISANCE_EFFECTS)}), "
                        f"got {value!r}")
    for name in value:
        if name not in NUISANCE_EFFECTS:
            hint = (" (a flexible mode is not linear in a parameter the design can marginalise)"
                    if name == "flexible" else "")
            raise top.error("nuisance", f"unknown effect {name!r}{hint}; expected some of "
                            f"{', '.join(NUISANCE_EFFECTS)}")
    if len(set(value)) != len(value):
        raise top.error("nuisance", f"an effect is listed twice: {value!r}")
    # The columns follow one fixed order, whatever the spec's.
    return tuple(name for name in NUISANCE_EFFECTS if name in value)


def parse_spec(data: Any, source: str = "<spec>") -> Spec:
    """Validate a mapping (the parsed YAML) into a :class:`Spec`; raises :class:`SpecError`."""
    top = _Section(data, source, "")
    name = top.text("name", Path(source).stem if source != "<spec>" else "problem")
    phase = Phase(top.choice("phase", "com", [p.value for p in Phase]))
    criterion = Criterion(top.choice("criterion", "E", [c.value for c in Criterion]))
    duration = top.number("duration", 10.0, low=0, strict_low=True)
    excitation = _excitation(top.section("excitation"))
    task_space = excitation.kind == "segments"
    if task_space and top.has("robot"):
        raise top.error("robot", "a task-space problem (excitation.kind: segments) uses no robot; "
                        "remove this key or use excitation.kind: fourier or bspline")
    robot = None if task_space else _robot(top.section("robot"))
    num = _Section.number
    quad = top.section("quadrature")
    quadrature = QuadratureSpec(
        rule=QuadratureRule(quad.choice("rule", QuadratureSpec.rule.value,
                                        [r.value for r in QuadratureRule])),
        nodes=quad.number("nodes", QuadratureSpec.nodes, low=3, integer=True),
        order=quad.number("order", QuadratureSpec.order, low=1, high=10, integer=True))
    quad.finish()
    if quadrature.rule is QuadratureRule.SIMPSON and quadrature.nodes % 2 == 0:
        raise quad.error("nodes", f"Simpson's rule needs an odd number of nodes, got {quadrature.nodes}")
    if quadrature.rule is QuadratureRule.GAUSS_LEGENDRE and quadrature.nodes % quadrature.order:
        raise quad.error("nodes", f"expected a multiple of order={quadrature.order}, got {quadrature.nodes}")
    solver_sec = top.section("solver")
    solver = SolverSpec(
        max_iter=solver_sec.number("max_iter", SolverSpec.max_iter, low=1, integer=True),
        tol=solver_sec.number("tol", SolverSpec.tol, low=0, strict_low=True),
        hessian=solver_sec.choice("hessian", SolverSpec.hessian, ["exact", "limited-memory"]),
        max_cpu_time=solver_sec.number("max_cpu_time", SolverSpec.max_cpu_time, low=0, strict_low=True),
        barrier=solver_sec.choice("barrier", SolverSpec.barrier, ["auto", "monotone", "adaptive"]),
        mu_init=solver_sec.number("mu_init", SolverSpec.mu_init, low=0, strict_low=True))
    solver_sec.finish()
    ms = top.section("multistart")
    multistart = MultistartSpec(starts=ms.number("starts", MultistartSpec.starts, low=1, integer=True),
                                seed=ms.number("seed", MultistartSpec.seed, low=0, integer=True))
    ms.finish()
    noise_sec = top.section("noise")
    noise = NoiseSpec(force=num(noise_sec, "force", NoiseSpec.force, low=0, strict_low=True),
                      torque=num(noise_sec, "torque", NoiseSpec.torque, low=0, strict_low=True))
    noise_sec.finish()
    spec = Spec(
        name=name, phase=phase, criterion=criterion, duration=duration, excitation=excitation,
        robot=robot, object=_object(top.section("object")),
        limits=_limits(top.section("limits"), robot), noise=noise, quadrature=quadrature, solver=solver,
        multistart=multistart,
        output_rate=top.number("output_rate", 1000.0, low=0, strict_low=True),
        retime=RetimeMode(top.choice("retime", RetimeMode.AUTO.value, [m.value for m in RetimeMode])),
        gravity=top.vector("gravity", [0.0, 0.0, -9.81], 3), nuisance=_nuisance(top, phase),
        parameter_scales=_parameter_scales(top, phase), collision=_collision(top.section("collision"), robot),
        source=source)
    top.finish()
    _check_output_size(top, spec)
    return spec


#: Bytes that one output sample takes through sampling, checks and writing (about 100 doubles).
BYTES_PER_SAMPLE = 800


def _physical_memory() -> int:
    """This machine's memory in bytes (a generous 64 GiB where the OS does not tell)."""
    import os

    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 64 << 30


def _check_output_size(top: _Section, spec: Spec) -> None:
    """``output_rate`` × duration samples must fit in half of this machine's memory."""
    samples = spec.output_rate * spec.duration
    memory = _physical_memory()
    if samples * BYTES_PER_SAMPLE > memory / 2:
        highest = memory / 2 / BYTES_PER_SAMPLE / spec.duration
        raise top.error("output_rate", f"{spec.output_rate:g} Hz × {spec.duration:g} s = {samples:.3g} "
                        f"samples would need about {samples * BYTES_PER_SAMPLE / 2**30:.3g} GiB, more than "
                        f"half of this machine's {memory / 2**30:.0f} GiB; expected at most {highest:.3g} Hz")


def spec_to_dict(spec: Spec) -> dict:
    """The spec as the YAML mapping it could have been read from: ``parse_spec(spec_to_dict(s))``
    gives ``s`` back (every value explicit, so a run is reproducible from its own result.json)."""
    ex = spec.excitation
    if ex.kind == "segments":
        excitation = {"kind": ex.kind, "segments": ex.segments, "omega_max": ex.omega_max,
                      "rest_to_rest": ex.rest_to_rest, "initial_orientation": list(ex.initial_orientation)}
    else:
        count = {"harmonics": ex.harmonics} if ex.kind == "fourier" else {"control_points": ex.control_points}
        excitation = {"kind": ex.kind, **count, "center": ex.center, "center_range": ex.center_range}
    limits = spec.limits
    data = {
        "name": spec.name, "phase": spec.phase.value, "criterion": spec.criterion.value,
        "duration": spec.duration, "excitation": excitation,
        "object": {"mass": spec.object.mass, "com": list(spec.object.com),
                   "inertia": [list(row) for row in spec.object.inertia],
                   **({"size": spec.object.size} if spec.object.size is not None else {}),
                   **({"shape": _shape_dict(spec.object.shape)} if spec.object.shape is not None else {})},
        "limits": {"margin": limits.margin, "position": limits.position, "velocity": limits.velocity,
                   "acceleration": limits.acceleration, "jerk": limits.jerk, "torque": limits.torque,
                   **({} if spec.robot is None else
                      {"torque_rate": limits.torque_rate if limits.torque_rate is not None else False}),
                   **({"table_height": limits.table_height} if limits.table_height is not None else {}),
                   "grid": limits.grid, "refinements": limits.refinements},
        "noise": {"force": spec.noise.force, "torque": spec.noise.torque},
        "quadrature": {"rule": spec.quadrature.rule.value, "nodes": spec.quadrature.nodes,
                       "order": spec.quadrature.order},
        "solver": {"max_iter": spec.solver.max_iter, "tol": spec.solver.tol, "hessian": spec.solver.hessian,
                   "max_cpu_time": spec.solver.max_cpu_time, "barrier": spec.solver.barrier,
                   "mu_init": spec.solver.mu_init},
        "multistart": {"starts": spec.multistart.starts, "seed": spec.multistart.seed},
        "output_rate": spec.output_rate, "retime": spec.retime.value, "gravity": list(spec.gravity),
        "nuisance": list(spec.nuisance),
    }
    if spec.robot is not None:
        data["robot"] = {"model": spec.robot.model, "sensor_frame": spec.robot.sensor_frame,
                         "locked_joints": list(spec.robot.locked_joints),
                         **({"home": list(spec.robot.home)} if spec.robot.home is not None else {}),
                         **({"approach_from": list(spec.robot.approach_from)}
                            if spec.robot.approach_from is not None else {})}
    if spec.parameter_scales is not None:
        data["parameter_scales"] = list(spec.parameter_scales)
    if spec.robot is not None:
        data["collision"] = {"check": spec.collision.check, "constrain": spec.collision.constrain,
                             "margin": spec.collision.margin,
                             "obstacles": [_shape_dict(o) for o in spec.collision.obstacles]}
    return data


def _shape_dict(shape: Shape) -> dict:
    """A shape as the spec spells it (a plane by its height)."""
    if shape.kind == "plane":
        return {"kind": "plane", "height": shape.height}
    return {"kind": shape.kind, "size": list(shape.size), "position": list(shape.position),
            "rpy": list(shape.rpy)}


class NumberLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's floats: ``1e3`` and ``1.0e9`` are numbers (YAML 1.1
    needs the exponent's sign, so PyYAML reads them as strings)."""


NumberLoader.yaml_implicit_resolvers = {
    key: list(value) for key, value in yaml.SafeLoader.yaml_implicit_resolvers.items()}
NumberLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def load_spec(path: str | Path) -> Spec:
    """Read and validate a YAML spec file; raises :class:`SpecError` naming the file and key."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(source, "", f"cannot read the file ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise SpecError(source, "", f"not UTF-8 text (byte {exc.start}); expected a YAML file") from None
    try:
        data = yaml.load(text, Loader=NumberLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise SpecError(source, "", f"not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if data is None:
        raise SpecError(source, "", "the file is empty; expected a mapping of spec keys")
    return parse_spec(data, source)
