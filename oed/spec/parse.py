"""Problem specifications: YAML → frozen, validated dataclasses (:mod:`oed.spec.types`).

A spec is validated once, here; every error names the file and the dotted
key path and says what was expected (unknown keys are errors too, so that a
typo cannot silently fall back to a default). See ``problems/*.yaml`` and the
README for the format.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from oed.errors import SpecError
from oed.spec.enums import Criterion, Phase, QuadratureRule, RetimeMode
from oed.spec.inertia import inertia_matrix, physical_inertia_problem
from oed.spec.section import Section
from oed.spec.shapes import SHAPE_SIZES, Shape
from oed.spec.types import (
    MOST_CAPSULES,
    CollisionSpec,
    ExcitationSpec,
    LimitsSpec,
    MultistartSpec,
    NoiseSpec,
    ObjectSpec,
    QuadratureSpec,
    RobotSpec,
    SolverSpec,
    Spec,
)


def _robot(sec: Section) -> RobotSpec:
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


def _shape(sec: Section, plane: bool = False) -> Shape:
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


def _collision(sec: Section, robot: RobotSpec | None) -> CollisionSpec:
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
    obstacles = tuple(_shape(Section(item, sec.source, sec.key(f"obstacles[{k}]")), plane=True)
                      for k, item in enumerate(raw))
    capsules = _capsules(sec, d.capsules)
    sec.finish()
    return CollisionSpec(check=check and robot is not None, margin=margin, obstacles=obstacles,
                         constrain=constrain and robot is not None, capsules=capsules)


def _capsules(sec: Section, default: int) -> int:
    """``collision.capsules``: the proxy's capsules at most per body and capsule pairs at most per
    row, an integer 1 to MOST_CAPSULES."""
    value = sec.raw("capsules", default)
    allowed = range(1, MOST_CAPSULES + 1)
    if isinstance(value, bool) or not isinstance(value, int) or value not in allowed:
        choices = ", ".join(str(n) for n in allowed[:-1]) + f" or {allowed[-1]}"
        raise sec.error("capsules", f"expected {choices} (the collision proxy's capsules at most per "
                        f"body and capsule pairs per row), got {value!r}")
    return value


def _object(sec: Section) -> ObjectSpec:
    d = ObjectSpec()
    mass = sec.number("mass", d.mass, low=0, strict_low=True)
    shape = _shape(sec.section("shape")) if sec.has("shape") else None
    sec.used.add("shape")
    com_default = list(shape.position) if shape is not None else list(d.com)
    com = sec.vector("com", com_default, 3)
    inertia_default = ([list(r) for r in shape.inertia_about_centre(mass)] if shape is not None
                       else [list(r) for r in d.inertia])
    inertia = inertia_matrix(sec.raw("inertia", inertia_default))
    if inertia is None:
        raise sec.error("inertia", "expected a symmetric 3x3 matrix or its 3 diagonal entries, kg·m²")
    problem = physical_inertia_problem(inertia)
    if problem:
        raise sec.error("inertia", problem)
    size = sec.number("size", None, low=0, strict_low=True)
    sec.finish()
    return ObjectSpec(mass=mass, com=com, inertia=tuple(tuple(r) for r in inertia.tolist()), size=size,
                      shape=shape)


def _excitation(sec: Section) -> ExcitationSpec:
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


def _torque_rate(sec: Section, robot: RobotSpec | None) -> float | None:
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


def _limits(sec: Section, robot: RobotSpec | None = None) -> LimitsSpec:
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


def _parameter_scales(top: Section, phase: Phase) -> tuple[float, ...] | None:
    """``parameter_scales``: n positive magnitudes, one per parameter of the phase, in its order."""
    value = top.vector("parameter_scales", None, phase.n_parameters)
    if value is not None and min(value) <= 0:
        raise top.error("parameter_scales", f"expected {phase.n_parameters} positive magnitudes "
                        f"({', '.join(phase.parameter_names)}), got {list(value)}")
    return value


def _nuisance(top: Section) -> tuple[str, ...]:
    """``nuisance``: a list of distinct sensor-effect names whose parameters the design
    marginalises. Which names a design can marginalise is checked against the effect models by
    :func:`oed.design.validate.validate_spec`, the one validation step that needs them."""
    value = top.raw("nuisance", [])
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
        raise top.error("nuisance", f"expected a list of effect names, got {value!r}")
    if len(set(value)) != len(value):
        raise top.error("nuisance", f"an effect is listed twice: {value!r}")
    return tuple(value)


def parse_spec(data: Any, source: str = "<spec>") -> Spec:
    """Validate a mapping (the parsed YAML) into a :class:`Spec`; raises :class:`SpecError`."""
    top = Section(data, source, "")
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
    num = Section.number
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
        gravity=top.vector("gravity", [0.0, 0.0, -9.81], 3), nuisance=_nuisance(top),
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


def _check_output_size(top: Section, spec: Spec) -> None:
    """``output_rate`` × duration samples must fit in half of this machine's memory."""
    samples = spec.output_rate * spec.duration
    memory = _physical_memory()
    if samples * BYTES_PER_SAMPLE > memory / 2:
        highest = memory / 2 / BYTES_PER_SAMPLE / spec.duration
        raise top.error("output_rate", f"{spec.output_rate:g} Hz × {spec.duration:g} s = {samples:.3g} "
                        f"samples would need about {samples * BYTES_PER_SAMPLE / 2**30:.3g} GiB, more than "
                        f"half of this machine's {memory / 2**30:.0f} GiB; expected at most {highest:.3g} Hz")


class NumberLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's floats: ``1e3`` and ``1.0e9`` are numbers (YAML 1.1
    needs the exponent's sign, so PyYAML reads them as strings), and a key given twice in one
    mapping is an error (PyYAML keeps the last silently, so a typo'd copy would win)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    "while reading a mapping", node.start_mark,
                    f"the key {key!r} is given twice (each key once)", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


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


def parse_shape(data: Any, source: str, path: str = "shape") -> Shape:
    """A solid (not a plane) from a mapping in the spec's ``object.shape`` form, checked with its
    key path: ``{kind: box, size: [x, y, z], position: [...], rpy: [...]}`` (``oed diagnose --shape``)."""
    return _shape(Section(data, source, path))
