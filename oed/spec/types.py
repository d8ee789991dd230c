"""The validated spec: frozen dataclasses, one per section of the YAML (see :mod:`oed.spec.parse`).

Defaults here are the spec's defaults. Imports no CasADi, Pinocchio or coal.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from oed.spec.enums import Criterion, Phase, QuadratureRule, RetimeMode
from oed.spec.shapes import Shape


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


#: The most capsules per body, and capsule pairs per row, the collision proxy may use
#: (``collision.capsules``).
MOST_CAPSULES = 3


@dataclass(frozen=True)
class CollisionSpec:
    """Collision checks of the written trajectories (joint space)."""

    check: bool = True
    margin: float = 0.01  # m, the safety distance every pair must keep
    # keep the capsule proxy (oed.collision.proxy) above the margin at the nodes of the design
    constrain: bool = True
    obstacles: tuple[Shape, ...] = ()  # world frame; planes, boxes, cylinders, spheres
    # the proxy's capsules at most per body and capsule pairs at most per row (1 to MOST_CAPSULES;
    # oed.collision.cover, oed.collision.proxy.pair_sides): more hug the links closer but make
    # the rows longer (slower to compile)
    capsules: int = 3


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
    # sensor effects whose parameters are estimated with the object's (see oed.design.nuisance)
    nuisance: tuple[str, ...] = ()
    # the parameters' characteristic magnitudes (n,), overriding the phase's defaults
    parameter_scales: tuple[float, ...] | None = None
    collision: CollisionSpec = field(default_factory=CollisionSpec)
    source: str = "<spec>"

    @property
    def task_space(self) -> bool:
        return self.excitation.kind == "segments"

