"""Collision checks of written trajectories: the arm's meshes (SRDF-pruned pairs), the held object
and the workspace, against Pinocchio's own collision algorithms; the spec's shapes and their errors."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from support import JOINT_SPACE, TASK_SPACE, tiny_spec

from oed.collision.check import CollisionModel, for_spec
from oed.collision.cover import box_surface
from oed.collision.proxy import proxy_for_spec
from oed.errors import ModelError, SpecError
from oed.model.robot import PANDA_HOME, load_model
from oed.spec import Shape

LOCKED = ("panda_finger_joint1", "panda_finger_joint2")


@pytest.fixture(scope="module")
def arm_only():
    return CollisionModel("panda", LOCKED, "panda_hand_tcp", None, (), 0.01)


def test_pairs_are_the_srdf_pruned_pairs_plus_object_and_obstacles(arm_only):
    names = {frozenset(pair) for pair in arm_only.names}
    assert frozenset(("panda_link0_0", "panda_link1_0")) not in names  # adjacent links: disabled
    assert frozenset(("panda_link1_0", "panda_hand_0")) in names
    with_object = CollisionModel("panda", LOCKED, "panda_hand_tcp", Shape("sphere", (0.05,)), (Shape.plane(0.0),), 0.01)
    extra = [pair for pair in with_object.names if "object" in pair or "obstacle0" in pair]
    assert ("object", "obstacle0") in extra
    # nothing that moves with the object is paired with it; the base (on the universe) not with the table
    for first, second in extra:
        other = first if second in ("object", "obstacle0") else second
        assert not (second == "object" and other in ("panda_hand_0", "panda_link7_0"))
        assert not (second == "obstacle0" and other == "panda_link0_0")


def test_the_margin_test_agrees_with_pinocchio_distances(arm_only):
    """Over random configurations, coal's inflated collision test fires exactly where some pair's
    distance (pin.computeDistances) is below the safety distance (up to a thin band at the edge)."""
    model = arm_only.model
    pin.seed(3)
    agree, total = 0, 0
    for _ in range(150):
        q = pin.randomConfiguration(model)
        flagged = arm_only.within_margin(q)
        distances = arm_only.distances(q)
        clear = np.abs(distances - arm_only.margin) > 1e-3
        agree += int(np.all(flagged[clear] == (distances[clear] < arm_only.margin)))
        total += 1
    assert agree == total


def test_a_long_object_into_the_table_is_found_with_its_pair_and_time(arm_only):
    """The hand pointing down at home: a 0.6 m rod below the TCP reaches through a table at z = 0.2 m."""
    rod = Shape("cylinder", (0.02, 0.6), (0.0, 0.0, 0.3))
    model = CollisionModel("panda", LOCKED, "panda_hand_tcp", rod, (Shape.plane(0.2),), 0.01)
    t = np.linspace(0, 1, 11)
    q = np.tile(PANDA_HOME, (11, 1))
    q[:, 3] += np.linspace(0, 0.6, 11)  # the elbow opens: the hand goes down
    closest = model.closest(t, q)
    assert closest.pair == ("object", "obstacle0") and closest.violation_m > 0
    pin.framesForwardKinematics(model.model, model.data, q[np.searchsorted(t, closest.time_s)])
    tcp = model.data.oMf[model.model.getFrameId("panda_hand_tcp")]
    tip = tcp.act(np.array([0.0, 0.0, 0.6]))
    np.testing.assert_allclose(closest.distance_m, tip[2] - 0.2, atol=0.02)  # the rod's tip against the top


def test_the_closest_approach_is_the_brute_force_minimum(arm_only):
    """Measuring only the flagged pairs finds the same closest approach (pair, time, distance) as
    every pair's distance on every sample, on a sweep that stays near contact for many samples."""
    rod = Shape("cylinder", (0.02, 0.5), (0.0, 0.0, 0.25))
    model = CollisionModel("panda", LOCKED, "panda_hand_tcp", rod, (Shape.plane(0.2),), 0.05)
    t = np.linspace(0, 1, 120)
    q = np.tile(PANDA_HOME, (t.size, 1))
    q[:, 3] += 0.6 * np.sin(np.pi * t)  # down into the table and back
    q[:, 0] += 0.8 * t
    closest = model.closest(t, q)
    every = np.array([model.distances(qk) for qk in q])
    k, pair = np.unravel_index(np.argmin(every), every.shape)
    assert (closest.time_s, closest.pair) == (t[k], model.names[pair])
    assert closest.distance_m == pytest.approx(every[k, pair], abs=1e-9)  # coal, one pair or all
    assert np.sum(every.min(axis=1) < model.margin) > 30  # near contact on many samples


def test_the_spec_builds_the_model_and_the_task_space_has_none():
    spec = tiny_spec(JOINT_SPACE, object={"mass": 1.0, "shape": {"kind": "box", "size": [0.05, 0.05, 0.25],
                                                             "position": [0, 0, 0.125]}},
                 collision={"margin": 0.02, "obstacles": [{"kind": "plane", "height": 0.0},
                                                         {"kind": "box", "size": [0.3, 0.3, 0.3],
                                                          "position": [0.6, 0, 0.15]}]})
    model = for_spec(spec)
    assert model.margin == 0.02 and sum("obstacle1" in pair for pair in model.names) > 0
    assert for_spec(tiny_spec(TASK_SPACE)) is None


def _coal_distance(first, first_at: pin.SE3, second, second_at: pin.SE3) -> float:
    """coal's own distance between two geometries placed in the world."""
    return coal.distance(first, coal.Transform3s(first_at.rotation, first_at.translation), second,
                         coal.Transform3s(second_at.rotation, second_at.translation),
                         coal.DistanceRequest(), coal.DistanceResult())


def test_a_plane_is_coals_half_space_at_its_height():
    """A plane obstacle is the half-space z ≤ h. Over random configurations a held ball's distance
    to it is the height difference (its centre's z − h − radius) and coal's own sphere–Halfspace
    distance; an arm geometry's is its lowest vertex's height above h where that is positive
    (inside, coal's mesh depth is not the deepest vertex's, but it is negative too)."""
    height, radius = 0.3, 0.04
    model = CollisionModel("panda", LOCKED, "panda_hand_tcp", Shape("sphere", (radius,), (0.0, 0.0, 0.1)),
                           (Shape.plane(height),), 0.0)
    table = model.geometry.getGeometryId("obstacle0")
    assert isinstance(model.geometry.geometryObjects[table].geometry, coal.Halfspace)
    half_space = coal.Halfspace(np.array([0.0, 0.0, 1.0]), height)
    pin.seed(4)
    counts = {"ball": 0, "above": 0, "below": 0}
    for _ in range(40):
        q = pin.randomConfiguration(model.model)
        distances = model.distances(q)  # places the geometries at q too
        for pair, (name, other) in enumerate(model.names):
            if other != "obstacle0":
                continue
            k = model.geometry.getGeometryId(name)
            placed, geometry = model.geometry_data.oMg[k], model.geometry.geometryObjects[k].geometry
            if name == "object":
                assert distances[pair] == pytest.approx(placed.translation[2] - height - radius, abs=1e-9)
                assert distances[pair] == pytest.approx(
                    _coal_distance(coal.Sphere(radius), placed, half_space, pin.SE3.Identity()), abs=1e-12)
                counts["ball"] += 1
                continue
            vertices = (np.asarray(geometry.vertices()) if hasattr(geometry, "vertices")
                        else box_surface(np.asarray(geometry.halfSide))[0])
            lowest = (vertices @ placed.rotation.T + placed.translation)[:, 2].min() - height
            if lowest > 0:
                assert distances[pair] == pytest.approx(lowest, abs=1e-9), name
                counts["above"] += 1
            else:
                assert distances[pair] < 1e-9, name
                counts["below"] += 1
    assert counts["ball"] == 40 and counts["above"] > 100 and counts["below"] > 40


def test_a_users_20_by_20_by_1_box_stays_a_box():
    """The box a plane once travelled as (20 × 20 × 1 m, unrotated), placed by a user as a wall
    beside the robot (near face at x = 0.3 m, 1 m tall): the spec keeps it a box, coal's distance
    of a held ball to it is coal's sphere–box distance, not that to the half-space below its top,
    and so is the proxy's exact row. The check and the proxy share one loaded geometry."""
    radius = 0.04
    spec = tiny_spec(JOINT_SPACE, object={"mass": 1.0, "shape": {"kind": "sphere", "size": [radius],
                                                              "position": [0, 0, 0.1]}},
                     collision={"constrain": True, "obstacles": [
                         {"kind": "box", "size": [20.0, 20.0, 1.0], "position": [10.3, 0.0, 0.5]}]})
    assert spec.collision.obstacles == (Shape("box", (20.0, 20.0, 1.0), (10.3, 0.0, 0.5)),)
    model, proxy = for_spec(spec), proxy_for_spec(spec)
    assert proxy.collision_model.geometry is model.geometry  # the meshes are read once
    pair, row = model.names.index(("object", "obstacle0")), proxy.names.index("object–obstacle0")
    box_at = pin.SE3(np.eye(3), np.array([10.3, 0.0, 0.5]))
    top = coal.Halfspace(np.array([0.0, 0.0, 1.0]), 1.0)
    pin.seed(5)
    unlike_a_plane = 0
    for _ in range(40):
        q = pin.randomConfiguration(model.model)
        mine = model.distances(q)[pair]
        ball_at = model.geometry_data.oMg[model.object_index]
        as_box = _coal_distance(coal.Sphere(radius), ball_at, coal.Box(20.0, 20.0, 1.0), box_at)
        assert mine == pytest.approx(as_box, abs=1e-9)
        if as_box > 0:
            assert proxy.distances(q)[row] == pytest.approx(as_box, abs=1e-9)
        as_plane = _coal_distance(coal.Sphere(radius), ball_at, top, pin.SE3.Identity())
        unlike_a_plane += abs(as_box - as_plane) > 0.1
    assert unlike_a_plane > 20


def test_an_unknown_locked_joint_is_refused_as_load_model_refuses_it():
    with pytest.raises(ModelError, match=r"panda\.urdf: no joint named 'panda_finger_joint9' to lock") as robot:
        load_model("panda", ("panda_finger_joint1", "panda_finger_joint9"))
    with pytest.raises(ModelError, match=r"no joint named 'panda_finger_joint9' to lock") as collisions:
        CollisionModel("panda", ("panda_finger_joint1", "panda_finger_joint9"), "panda_hand_tcp", None, (), 0.01)
    assert str(collisions.value) == str(robot.value)
    spec = tiny_spec(JOINT_SPACE, robot={"model": "panda", "sensor_frame": "panda_hand_tcp",
                                         "locked_joints": ["panda_finger_joint9"]})
    with pytest.raises(ModelError, match=r"no joint named 'panda_finger_joint9' to lock"):
        for_spec(spec)


def test_the_nominal_inertia_defaults_from_the_shape():
    """A uniform box about its centre, m/12 (b² + c², …), rotated by rpy; the COM at its centre."""
    spec = tiny_spec(JOINT_SPACE, object={"mass": 2.0, "shape": {"kind": "box", "size": [0.1, 0.2, 0.3],
                                                             "position": [0.01, 0.0, 0.15],
                                                             "rpy": [0.0, 0.0, np.pi / 2]}})
    expected = 2.0 / 12 * np.diag([0.1**2 + 0.3**2, 0.2**2 + 0.3**2, 0.1**2 + 0.2**2])  # x and y swapped
    np.testing.assert_allclose(np.asarray(spec.object.inertia), expected, atol=1e-12)
    assert spec.object.com == (0.01, 0.0, 0.15)
    cylinder = Shape("cylinder", (0.05, 0.4)).inertia_about_centre(3.0)
    np.testing.assert_allclose(np.diag(cylinder), [3 * (3 * 0.05**2 + 0.4**2) / 12] * 2 + [3 * 0.05**2 / 2])


@pytest.mark.parametrize(("shape", "key", "pattern"), [
    ({"kind": "cone", "size": [1]}, "object.shape.kind", "expected one of box, cylinder, sphere"),
    ({"kind": "box", "size": [0.1, 0.2]}, "object.shape.size", "expected a list of 3 numbers"),
    ({"kind": "cylinder", "size": [0.1, -0.2]}, "object.shape.size", "radius and length"),
    ({"kind": "sphere"}, "object.shape.size", "missing; a sphere needs 1 positive number"),
    ({"kind": "box", "size": [0.1, 0.1, 0.1], "colour": "red"}, "object.shape.colour", "unknown key"),
    ({"kind": "plane", "height": 0.0}, "object.shape.kind", "expected one of box, cylinder, sphere, got 'plane'")])
def test_bad_shapes_are_named(shape, key, pattern):
    with pytest.raises(SpecError, match=pattern) as error:
        tiny_spec(JOINT_SPACE, object={"mass": 1.0, "shape": shape})
    assert error.value.key == key


def test_bad_obstacles_and_collision_keys_are_named():
    with pytest.raises(SpecError, match="expected one of box, cylinder, sphere, plane") as error:
        tiny_spec(JOINT_SPACE, collision={"obstacles": [{"kind": "wall"}]})
    assert error.value.key == "collision.obstacles[0].kind"
    with pytest.raises(SpecError, match="task-space problem has no arm") as error:
        tiny_spec(TASK_SPACE, collision={"check": True})
    assert error.value.key == "collision.check"


#: 25 nodes, not the small spec's 41: this checks the mechanism, and the refinement keeps the
#: margin between the nodes (a design a third as long)
NODES_25 = {"rule": "trapezoid", "nodes": 25}


@pytest.fixture(scope="module")
def constrained_and_free():
    """The small Panda spec (one start) holding a 30 cm rod over a table 10 cm above the base,
    designed with collision constraints on and off."""
    from oed.design.multistart import design
    from oed.design.problem import DesignProblem
    from oed.design.sampling import proxy_samples, sample

    rod = {"mass": 1.0, "com": [0, 0, 0.05], "inertia": [0.002, 0.002, 0.002],
           "shape": {"kind": "cylinder", "size": [0.03, 0.3], "position": [0, 0, 0.15]}}
    out = {}
    for constrain in (True, False):
        spec = tiny_spec({**JOINT_SPACE, "multistart": {"starts": 1, "seed": 0}, "quadrature": NODES_25},
                     object=rod, collision={"constrain": constrain, "obstacles": [{"kind": "plane", "height": 0.1}]})
        problem = DesignProblem(spec)
        result = design(spec, problem=problem)
        trajectory = sample(problem, result.best.x, spec.output_rate)
        out[constrain] = (spec, problem, result, trajectory, proxy_samples(problem, trajectory))
    return out


def test_the_collision_constraints_do_work(constrained_and_free):
    """Without the constraints the optimum drives the rod into the table (coal's meshes, at the
    output rate); with them the same spec and start give a design that keeps the safety distance
    for every pair, its proxy above the margin at every sample, at a λ_min of the same order."""
    spec, problem, result, trajectory, proxy = constrained_and_free[True]
    _, _, free_result, free_trajectory, free_proxy = constrained_and_free[False]
    meshes = for_spec(spec)
    assert free_proxy == {}  # off: the design has no proxy rows
    collided = meshes.closest(free_trajectory.t, free_trajectory.q)
    assert collided.distance_m < 0 and "object" in collided.pair
    closest = meshes.closest(trajectory.t, trajectory.q)
    assert closest.distance_m >= spec.collision.margin
    values, lower, _ = proxy["collision_proxy"]
    assert values.min() >= lower.min() - 1e-6
    # the proxy never exceeds the meshes: at the closest approach it is below coal's distance
    k = int(np.argmin(np.abs(trajectory.t - closest.time_s)))
    assert values[k].min() <= meshes.distances(trajectory.q[k]).min() + 1e-9
    assert result.best.success and result.best.dense_violation <= 0
    assert 0.3 * free_result.best.criteria["lambda_min"] < result.best.criteria["lambda_min"]


def test_constrain_needs_check_and_round_trips():
    with pytest.raises(SpecError, match=r"collision\.constrain.*check"):
        tiny_spec(JOINT_SPACE, collision={"check": False, "constrain": True})
    spec = tiny_spec(JOINT_SPACE, collision={"check": False})
    assert not spec.collision.constrain  # off with the check, unless asked
    from oed.spec import parse_spec, spec_to_dict

    again = parse_spec(spec_to_dict(tiny_spec(JOINT_SPACE, collision={"constrain": False})), "<again>")
    assert again.collision.check and not again.collision.constrain


def test_a_home_the_proxy_cannot_clear_is_named():
    """A table plane 0.45 m up cuts through the arm at home: centred at home no design can clear it,
    and the error names the pair and the keys to change."""
    from oed.design.problem import DesignProblem

    table = {"obstacles": [{"kind": "plane", "height": 0.45}], "constrain": True}
    fixed = {**JOINT_SPACE["excitation"], "center": "home"}
    with pytest.raises(SpecError, match=r"collision: at robot\.home the collision proxy of panda_\w+–obstacle0 "
                                        r"is -?\d+\.\d mm.*collision\.constrain: false"):
        DesignProblem(tiny_spec(JOINT_SPACE, excitation=fixed, collision=table))
    with pytest.raises(SpecError, match=r"constrain: a task-space problem has no arm"):
        tiny_spec(TASK_SPACE, collision={"constrain": True})


@pytest.mark.parametrize(("distance", "violation"), [(0.05, 0.0), (0.03, 0.0), (0.01, 0.02), (-0.004, 0.034)])
def test_the_violation_is_how_far_inside_the_safety_distance(distance, violation):
    """At collision.margin 3 cm: none at or beyond it, the shortfall inside it (penetration included)."""
    from oed.collision.check import ClosestApproach

    closest = ClosestApproach(("panda_link7", "obstacle0"), 1.0, distance, 0.03)
    assert closest.violation_m == pytest.approx(violation, abs=1e-15)


def test_a_closest_approach_on_the_last_sample_is_found():
    """A sweep that ends closest (the held rod nearing the base), clear of the safety distance (so
    the margin test never flags it), on a sample off the distance grid: the last sample, as brute
    force says."""
    from oed.collision.check import DISTANCE_STRIDE

    rod = Shape("cylinder", (0.02, 0.3), (0.0, 0.0, 0.15))
    model = CollisionModel("panda", LOCKED, "panda_hand_tcp", rod, (Shape.plane(-0.3),), 0.001)
    t = np.linspace(0, 1, 2 * DISTANCE_STRIDE + 7)
    q = np.tile(PANDA_HOME, (t.size, 1))
    q[:, 1] += 0.6 * t  # the shoulder leans forward: the held rod nears the base link
    every = np.array([model.distances(qk) for qk in q])
    k, pair = np.unravel_index(np.argmin(every), every.shape)
    assert k == t.size - 1 and every.min() > model.margin and (t.size - 1) % DISTANCE_STRIDE
    closest = model.closest(t, q)
    assert (closest.time_s, closest.pair) == (t[-1], model.names[pair])
    assert closest.distance_m == pytest.approx(every[k, pair], abs=1e-9)
