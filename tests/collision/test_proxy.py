"""The capsule proxy of the collision geometry is conservative: its capsules hold every point of each
surface, its segment distance is coal's capsule distance, its rows never exceed coal's mesh
distances, and its CasADi rows agree with an independent Pinocchio evaluation (values and
finite-difference derivatives)."""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import coal
import numpy as np
import pinocchio as pin
import pytest
from support import JOINT_SPACE, tiny_spec

from oed.collision.check import CollisionModel
from oed.collision.cover import (
    CYLINDER_SIDES,
    body_cover,
    box_surface,
    cover_surface,
    cylinder_surface,
    enclosing_capsule,
    segment_point_distance,
    surface_depth,
    surface_samples,
    surface_triangles,
)
from oed.collision.proxy import (
    SOFTMIN_LENGTH,
    ProxyRows,
    Side,
    body_name,
    pair_sides,
    proxy_for_spec,
    segment_distances,
    smooth_max,
    softmin,
)
from oed.collision.rows import CENTRE_EPSILON, capsule_gap, proxy_function
from oed.collision.rows import smooth_max as casadi_smooth_max
from oed.errors import ModelError, OedError
from oed.model.robot import RobotModel, load_model
from oed.spec import Shape

LOCKED = ("panda_finger_joint1", "panda_finger_joint2")


def _scene(capsules: int) -> tuple[CollisionModel, ProxyRows]:
    """The arm, a 25 cm cylinder below the hand, a table plane and a box beside the robot, with at
    most ``capsules`` per body, as a spec's ``collision.capsules`` builds it (:func:`proxy_for_spec`)."""
    rod = {"kind": "cylinder", "size": [0.03, 0.25], "position": [0.0, 0.0, 0.125]}
    obstacles = [{"kind": "plane", "height": -0.05},
                 {"kind": "box", "size": [0.3, 0.3, 0.3], "position": [0.6, 0.0, 0.15], "rpy": [0.0, 0.0, 0.4]}]
    spec = tiny_spec(JOINT_SPACE, object={"mass": 1.0, "shape": rod},
                     collision={"constrain": True, "obstacles": obstacles, "capsules": capsules})
    rows = proxy_for_spec(spec)
    assert spec.robot.locked_joints == LOCKED and spec.collision.capsules == capsules
    return rows.collision_model, rows


@pytest.fixture(scope="module")
def scene():
    """That scene's proxy with one capsule per body (``collision.capsules: 1``)."""
    return _scene(1)


@pytest.fixture(scope="module")
def split_scene():
    """That scene's proxy with up to three capsules per body and capsule pairs per row (the
    spec's default, ``collision.capsules: 3``)."""
    return _scene(3)


def _inside(starts: np.ndarray, ends: np.ndarray, radii: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Which points lie in the union of the capsules, measured point by point against each segment."""
    gaps = np.column_stack([segment_point_distance(a, b, points) - r
                            for a, b, r in zip(starts, ends, radii, strict=True)])
    return gaps.min(axis=1) <= 1e-12


def _points_on(triangles: np.ndarray, rng, per_triangle: int = 20) -> np.ndarray:
    weights = rng.dirichlet(np.ones(3), size=(len(triangles), per_triangle))
    return np.einsum("tkv,tvi->tki", weights, triangles).reshape(-1, 3)


@pytest.mark.parametrize("capsules", [1, 3])
def test_the_capsule_holds_every_point_of_a_box_surface(capsules):
    rng = np.random.default_rng(0)
    corners, triangles = box_surface(np.array([0.15, 0.04, 0.025]))
    rotation = pin.rpy.rpyToMatrix(0.4, -0.3, 1.1)
    surface = corners[triangles] @ rotation.T + np.array([0.1, -0.2, 0.5])
    cover = cover_surface("box", surface, capsules)
    assert 1 <= len(cover.radii) <= capsules
    assert np.all(_inside(cover.starts, cover.ends, cover.radii, _points_on(surface, rng)))
    # one capsule: along the 30 cm bar, through its section's centre; its radius is the half
    # diagonal of the 8 × 5 cm section (at the corners), and its segment the bar's length (the
    # corners are at its ends)
    start, end, radius = enclosing_capsule(surface.reshape(-1, 3))
    assert radius == pytest.approx(np.linalg.norm([0.04, 0.025]), rel=1e-2)  # Bădoiu–Clarkson: near least
    np.testing.assert_allclose(np.abs((end - start) @ rotation), [0.3, 0, 0], atol=1e-4)


@pytest.mark.parametrize("capsules", [1, 3])
def test_the_capsule_of_a_cylinder_holds_its_wall_and_caps_and_hugs_its_wall(capsules):
    vertices, triangles = cylinder_surface(0.03, 0.2)
    rng = np.random.default_rng(1)
    angle, height = rng.uniform(0, 2 * np.pi, 500), rng.uniform(-0.1, 0.1, 500)
    wall = np.c_[0.03 * np.cos(angle), 0.03 * np.sin(angle), height]
    radius = 0.03 * np.sqrt(rng.uniform(0, 1, 500))
    caps = np.c_[radius * np.cos(angle), radius * np.sin(angle), rng.choice([-0.1, 0.1], 500)]
    cover = cover_surface("cylinder", vertices[triangles], capsules)
    assert 1 <= len(cover.radii) <= capsules
    assert np.all(_inside(cover.starts, cover.ends, cover.radii, np.vstack([wall, caps])))
    # one capsule: the circumscribed prism's corner radius, along the whole axis
    start, end, radius = enclosing_capsule(vertices[triangles].reshape(-1, 3))
    assert radius == pytest.approx(0.03 / np.cos(np.pi / 16), rel=1e-2)
    np.testing.assert_allclose(np.abs(end - start), [0, 0, 0.2], atol=1e-3)


def test_the_depth_of_a_cube_in_a_ball_about_it_is_its_closed_form():
    """A point of the surface at p lies R − |p| inside a ball of radius R about the cube's centre;
    by symmetry its mean over the surface (by area) is over one face, R − mean |(x, y, a)| for
    (x, y) uniform on the square of half side a (a midpoint rule on a 400 × 400 grid)."""
    half, radius = 0.05, 0.1
    corners, triangles = box_surface(np.full(3, half))
    grid = (np.arange(400) + 0.5) / 400 * 2 * half - half
    x, y = np.meshgrid(grid, grid)
    mean_norm = np.mean(np.sqrt(x**2 + y**2 + half**2))
    centre = np.zeros((1, 3))
    depth = surface_depth(centre, centre, np.array([radius]), surface_samples(corners[triangles]))
    assert depth == pytest.approx(radius - mean_norm, rel=1e-2)


def test_a_flat_slab_is_held_by_thinner_capsules_that_lie_less_deep_around_it():
    """A 30 × 12 × 2 cm slab: one capsule along it has the half diagonal of its section, 6.08 cm,
    as radius. The cover is two or more capsules, each thinner, that still hold every point of
    it, and its faces lie less deep inside them than inside the one capsule, measured on points
    of the faces drawn independently of the fit's own."""
    rng = np.random.default_rng(9)
    half = np.array([0.15, 0.06, 0.01])
    corners, triangles = box_surface(half)
    surface = corners[triangles]
    cover = cover_surface("slab", surface, 3)
    one = np.hypot(half[1], half[2])
    assert 2 <= len(cover.radii) <= 3 and np.all(cover.radii < one)
    points = _points_on(surface, rng, 200)
    assert np.all(_inside(cover.starts, cover.ends, cover.radii, points))
    area = 0.5 * np.linalg.norm(np.cross(surface[:, 1] - surface[:, 0], surface[:, 2] - surface[:, 0]), axis=1)
    weights = np.repeat(area, 200) / np.repeat(area, 200).sum()  # 200 points per triangle

    def depth(starts, ends, radii) -> float:
        inside = np.max([r - segment_point_distance(a, b, points) for a, b, r in zip(starts, ends, radii, strict=True)],
                        axis=0)
        return float(weights @ inside)

    along = np.array([[-half[0], 0, 0]]), np.array([[half[0], 0, 0]])
    assert depth(cover.starts, cover.ends, cover.radii) < depth(*along, np.array([one]))


def test_one_capsule_per_body_is_the_one_enclosing_capsule_of_its_surface(scene):
    """``collision.capsules: 1`` is the cover of one capsule per body: for a slab
    (that three capsules hold more closely) and a cylinder's prism, and for each mesh body of the
    Panda and the held rod in the proxy, the cover is exactly :func:`enclosing_capsule` of all
    its triangles' corners."""
    model, rows = scene
    corners, triangles = box_surface(np.array([0.15, 0.06, 0.01]))
    vertices, prism = cylinder_surface(0.03, 0.2)
    covers = {name: cover_surface(name, surface, 1)
              for name, surface in (("slab", corners[triangles]), ("prism", vertices[prism]))}
    surfaces = {"slab": corners[triangles], "prism": vertices[prism]}
    objects = model.geometry.geometryObjects
    for name, side in rows.bodies.items():
        members = [o for k, o in enumerate(objects) if k not in model.obstacles and body_name(o.name) == name]
        surfaces[name] = np.concatenate([surface_triangles(o.geometry) @ o.placement.rotation.T
                                         + o.placement.translation for o in members])
        covers[name] = side
    assert set(surfaces) >= {"panda_link0", "panda_hand", "panda_leftfinger", "object"}
    for name, surface in surfaces.items():
        start, end, radius = enclosing_capsule(surface.reshape(-1, 3))
        np.testing.assert_array_equal(covers[name].starts, [start], err_msg=name)
        np.testing.assert_array_equal(covers[name].ends, [end], err_msg=name)
        np.testing.assert_array_equal(covers[name].radii, [radius], err_msg=name)
    with pytest.raises(ValueError, match="at least one capsule"):
        cover_surface("slab", surfaces["slab"], 0)


def test_a_body_cover_keeps_a_sphere_geometry_as_itself_beside_its_meshes_capsules():
    """A body of a sphere and a box: the sphere is its own capsule (a point segment at its
    centre), the box is held by at most ``capsules`` more."""
    ball = pin.GeometryObject("ball", 1, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.3])), coal.Sphere(0.05))
    bar = pin.GeometryObject("bar", 1, 0, pin.SE3.Identity(), coal.Box(0.3, 0.12, 0.02))
    for capsules in (1, 3):
        cover = body_cover("body", [ball, bar], capsules)
        assert 2 <= len(cover.radii) <= 1 + capsules
        np.testing.assert_array_equal(cover.starts[0], [0.0, 0.0, 0.3])
        np.testing.assert_array_equal(cover.ends[0], cover.starts[0])
        assert cover.radii[0] == 0.05
    assert len(body_cover("body", [ball, bar], 3).radii) > 2  # the slab splits


def test_the_smooth_maximum_is_below_the_maximum_by_at_most_half_its_length_and_casadis_agrees():
    rng = np.random.default_rng(8)
    a, b = rng.uniform(-0.05, 0.1, (2, 200))
    value = smooth_max(a, b)
    assert np.all(value <= np.maximum(a, b) + 1e-15)
    assert np.all(value >= np.maximum(a, b) - SOFTMIN_LENGTH / 2 - 1e-15)
    np.testing.assert_allclose(smooth_max(a, a), a, atol=1e-15)
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    twin = ca.Function("smooth_max", [x, y], [casadi_smooth_max(x, y)])
    np.testing.assert_allclose(twin.map(a.size)(a[None], b[None]).full().ravel(), value, rtol=0, atol=1e-15)


def _mesh_rows(model: CollisionModel, names: list[str]):
    """``q ↦ (rows,)`` m: for each proxy row (by name: two bodies, or a body and an obstacle) the
    least coal distance between their geometries at q."""
    objects = model.geometry.geometryObjects

    def row_of(pair) -> int:
        a, b = (objects[k].name if k in model.obstacles else body_name(objects[k].name)
                for k in (pair.first, pair.second))
        return names.index(f"{a}–{b}") if f"{a}–{b}" in names else names.index(f"{b}–{a}")

    index = np.array([row_of(pair) for pair in model.geometry.collisionPairs])

    def distances(q: np.ndarray) -> np.ndarray:
        mesh = np.full(len(names), np.inf)
        np.minimum.at(mesh, index, model.distances(q))
        return mesh

    return distances


def test_a_row_spends_its_capsule_pairs_on_the_body_whose_cover_is_looser():
    """Covers of one, two and three capsules with surface depths A 10, 6, 5 mm and B 3.0, 2.9,
    2.8 mm: within one pair a row takes one capsule each (13 mm); within two, A's two (6 + 3 =
    9 mm against 10 + 2.9 = 12.9 and 13); within three, A's three (5 + 3 = 8 mm, the least of 8,
    9, 12.8, 12.9 and 13). Equal sums go to the fewer pairs."""
    def covers(depths: list[float]) -> list:
        return [(Side(1, np.zeros((k + 1, 3)), np.ones((k + 1, 3)), np.full(k + 1, 0.01)), d / 1000)
                for k, d in enumerate(depths)]

    a, b = covers([10, 6, 5]), covers([3.0, 2.9, 2.8])
    for capsules, (i, j) in {1: (0, 0), 2: (1, 0), 3: (2, 0)}.items():
        first, second = pair_sides(a, b, capsules)
        assert first is a[i][0] and second is b[j][0], capsules
    first, second = pair_sides(a, b[:1], 3)
    assert first is a[2][0] and second is b[0][0]
    tied = covers([4, 3, 3])  # three capsules lie no less deep than two: two it is
    assert pair_sides(tied, b[:1], 3)[0] is tied[1][0]


def test_three_capsules_bring_the_rows_closer_to_the_meshes_within_three_pairs(scene, split_scene):
    """Over random configurations where two bodies' meshes are within 8 cm, the proxy with up to
    three capsules per body and pairs per row falls short of coal's mesh distance by less than
    with one capsule (the median and the 90th percentile), while each row between two meshes
    holds at most three capsule pairs beside the one-capsule pair; and no row, against a body or
    an obstacle, is ever more than the smooth maximum's ℓ/2 below the one-capsule proxy's (a
    split cover is not inside the one capsule, so alone it would be, by up to 3 cm)."""
    (model, one), (_, three) = scene, split_scene
    objects = model.geometry.geometryObjects
    obstacle_names = {objects[k].name for k in model.obstacles}
    between_bodies = np.array([not set(row.name.split("–")) & obstacle_names for row in three.rows])
    assert between_bodies.sum() > 10
    for row, bodies in zip(three.rows, between_bodies, strict=True):
        if bodies:
            assert 1 <= len(row.first.radii) * len(row.second.radii) <= 3, row.name
    assert three.names == one.names
    mesh_rows = _mesh_rows(model, one.names)
    pin.seed(5)
    shortfalls = {1: [], 3: []}
    for _ in range(150):
        q = pin.randomConfiguration(model.model)
        mesh = mesh_rows(q)
        near = (mesh > 0) & (mesh < 0.08) & between_bodies
        values = {1: one.distances(q), 3: three.distances(q)}
        for capsules, value in values.items():
            shortfalls[capsules] += list((mesh - value)[near])
        assert np.all(values[3] >= values[1] - SOFTMIN_LENGTH / 2 - 1e-12)  # obstacle rows too
    one_capsule, split = np.array(shortfalls[1]), np.array(shortfalls[3])
    assert len(split) > 100
    assert np.median(split) < np.median(one_capsule) - 0.002
    assert np.quantile(split, 0.9) < np.quantile(one_capsule, 0.9)


def _coal_capsule(start: np.ndarray, end: np.ndarray, radius: float):
    """coal's capsule (or sphere) on a segment, and its placement (coal's capsules lie along z)."""
    length = float(np.linalg.norm(end - start))
    if length == 0:
        return coal.Sphere(radius), pin.SE3(np.eye(3), start)
    z = (end - start) / length
    x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
    x /= np.linalg.norm(x)
    return coal.Capsule(radius, length), pin.SE3(np.column_stack([x, np.cross(z, x), z]), 0.5 * (start + end))


def test_the_capsule_distance_is_coals_in_every_case():
    """Random segments and points (crossing, skew, parallel and collinear ones among them), both in
    numpy and in the CasADi rows' closed form, against coal's capsule–capsule distance."""
    rng = np.random.default_rng(7)
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    cases = 0
    for k in range(400):
        a1, a2 = rng.normal(0, 0.2, (2, 3))
        d1, d2 = rng.normal(0, 0.15, (2, 3))
        kind = k % 5
        if kind == 1:  # parallel
            d2 = rng.uniform(-2, 2) * d1
        elif kind == 2:  # collinear, perhaps overlapping
            a2, d2 = a1 + rng.uniform(-1, 1) * d1, rng.uniform(-2, 2) * d1
        elif kind == 3:  # a point and a segment
            d1 = np.zeros(3)
        elif kind == 4:  # two points
            d1 = d2 = np.zeros(3)
        b1, b2 = a1 + d1, a2 + d2
        r1, r2 = rng.uniform(0.005, 0.05, 2)
        mine = segment_distances(a1[None], b1[None], a2[None], b2[None])[0, 0] - r1 - r2
        (g1, m1), (g2, m2) = _coal_capsule(a1, b1, r1), _coal_capsule(a2, b2, r2)
        result.clear()
        theirs = coal.distance(g1, m1, g2, m2, request, result)
        if theirs > 1e-6:  # coal's distance is the penetration's otherwise
            assert mine == pytest.approx(theirs, abs=1e-7), kind
            cases += 1
        ends = [(ca.DM(a1), None if not d1.any() else ca.DM(b1), float(d1 @ d1)),
                (ca.DM(a2), None if not d2.any() else ca.DM(b2), float(d2 @ d2))]
        symbolic = float(capsule_gap(*ends)) - r1 - r2
        assert symbolic == pytest.approx(mine + r1 + r2 - r1 - r2, abs=1.01 * CENTRE_EPSILON)
    assert cases > 300


@pytest.mark.parametrize(("radius", "length"), [(0.03, 0.2), (0.1, 0.05)])
def test_the_cylinders_prism_contains_its_wall_at_every_angle_and_is_the_circumscribed_one(radius, length):
    """The prism the cover is fitted to holds the cylinder: every point of its wall (3,600 angles,
    at the caps and between) lies inside every face's half-space (the prism is convex; outward
    normals point away from the axis). It is the circumscribed prism, no looser: its corners lie
    at r / cos(π/S) from the axis, its sides' midpoints on the wall, and its caps at ±length/2."""
    vertices, triangles = cylinder_surface(radius, length)
    corners = vertices[triangles]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    normals *= np.sign(np.einsum("ti,ti->t", normals, corners.mean(axis=1)))[:, None]  # outward
    angle = np.linspace(0.0, 2 * np.pi, 3600, endpoint=False)
    wall = np.vstack([np.c_[radius * np.cos(angle), radius * np.sin(angle), np.full(angle.size, z)]
                      for z in (-length / 2, 0.0, 0.3 * length, length / 2)])
    heights = np.einsum("ti,pi->pt", normals, wall) - np.einsum("ti,ti->t", normals, corners[:, 0])[None]
    assert heights.max() <= 1e-12
    sides = CYLINDER_SIDES
    radial = np.linalg.norm(vertices[:, :2], axis=1)
    ring = radial > 1e-12
    np.testing.assert_allclose(radial[ring], radius / np.cos(np.pi / sides), rtol=1e-12)
    np.testing.assert_allclose(np.sort(np.abs(vertices[:, 2])), length / 2, rtol=1e-12)
    # each side face touches the wall: the face's distance from the axis is the radius
    side = np.abs(normals[:, 2]) < 1e-9
    offsets = np.einsum("ti,ti->t", normals[side], corners[side, 0])
    np.testing.assert_allclose(offsets, radius, rtol=1e-9)
    assert side.sum() == 2 * sides


@pytest.mark.parametrize("proxy_scene", ["scene", "split_scene"])
def test_every_surface_point_of_every_body_is_inside_its_capsules(proxy_scene, request):
    model, rows = request.getfixturevalue(proxy_scene)
    most = {"scene": 1, "split_scene": 3}[proxy_scene]  # the spec's collision.capsules
    assert max(len(side.radii) for side in rows.bodies.values()) == most
    rng = np.random.default_rng(2)
    objects = model.geometry.geometryObjects
    assert set(rows.bodies) >= {"panda_link0", "panda_hand", "panda_leftfinger", "object"}
    for name, side in rows.bodies.items():
        for geometry_object in objects:
            if body_name(geometry_object.name) != name:
                continue
            triangles = surface_triangles(geometry_object.geometry)
            placement = geometry_object.placement
            points = _points_on(triangles @ placement.rotation.T + placement.translation, rng, 5)
            assert geometry_object.parentJoint == side.joint
            assert np.all(_inside(side.starts, side.ends, side.radii, points)), geometry_object.name


def test_the_soft_minimum_is_below_the_minimum_by_less_than_its_bound():
    rng = np.random.default_rng(3)
    for _ in range(50):
        values = rng.uniform(-0.05, 1.5, rng.integers(1, 40))
        value = softmin(values)
        assert values.min() - SOFTMIN_LENGTH * np.log(values.size) - 1e-12 <= value <= values.min() + 1e-15
    assert softmin(np.array([0.3, 0.3])) == pytest.approx(0.3 - SOFTMIN_LENGTH * np.log(2), abs=1e-15)


@pytest.fixture(scope="module")
def two_scene():
    """That scene's proxy with up to two capsules per body and capsule pairs per row."""
    return _scene(2)


@pytest.mark.parametrize(("proxy_scene", "configurations"),
                         [("scene", 200), ("two_scene", 40), ("split_scene", 60)])
def test_the_proxy_never_exceeds_the_mesh_distance(proxy_scene, configurations, request):
    """Over random configurations, each row (a pair of bodies, or a body and an obstacle) is at most
    the smallest coal distance between their geometries; where the meshes touch, the proxy does too.
    With one capsule per body, up to two and up to three (fewer configurations: their rows are
    longer)."""
    model, rows = request.getfixturevalue(proxy_scene)
    mesh_rows = _mesh_rows(model, rows.names)
    pin.seed(4)
    near = 0
    for _ in range(configurations):
        q = pin.randomConfiguration(model.model)
        mesh = mesh_rows(q)
        proxy = rows.distances(q)
        apart = mesh > 0
        assert np.all(proxy[apart] <= mesh[apart] + 1e-9)
        assert np.all(proxy[~apart] <= 0)
        near += int(np.sum(mesh < 0.05))
    assert near > configurations / 10  # the configurations do come close


@pytest.mark.parametrize(("proxy_scene", "configurations"), [("scene", 5), ("split_scene", 2)])
def test_the_casadi_rows_agree_with_pinocchio_and_their_derivatives_with_finite_differences(
        proxy_scene, configurations, request):
    model, rows = request.getfixturevalue(proxy_scene)
    robot = RobotModel(load_model("panda", LOCKED), "panda_hand_tcp")
    function = proxy_function(robot, rows)
    jacobian = function.jacobian()
    symbol, multipliers = ca.SX.sym("q", robot.nq), ca.SX.sym("w", len(rows.rows))
    weighted_hessian = ca.Function("h", [symbol, multipliers],
                                   [ca.hessian(ca.dot(multipliers, function(symbol)), symbol)[0]])
    pin.seed(5)
    for _ in range(configurations):
        q = pin.randomConfiguration(model.model)
        symbolic, numeric_rows = np.asarray(function(q)).ravel(), rows.distances(q)
        # the CasADi distances are regularised, sqrt(d² + ε²) − ε: below d by at most ε
        assert np.all(symbolic <= numeric_rows + 1e-12)
        np.testing.assert_allclose(symbolic, numeric_rows, atol=1.01 * CENTRE_EPSILON)
        step = 1e-6
        numeric = np.column_stack([(rows.distances(q + step * e) - rows.distances(q - step * e)) / (2 * step)
                                   for e in np.eye(model.model.nq)])
        analytic = np.asarray(jacobian(q, 0))
        np.testing.assert_allclose(analytic, numeric, atol=1e-5)
        # the curvature Ipopt sees: the Hessian of λᵀ rows against central differences of λᵀ J
        weights = np.random.default_rng(int(1e3 * q[0]) % 2**32).uniform(0.1, 1.0, len(rows.rows))
        hessian = np.asarray(weighted_hessian(q, weights))
        step = 1e-5
        differences = np.column_stack([
            (np.asarray(jacobian(q + step * e, 0)).T @ weights - np.asarray(jacobian(q - step * e, 0)).T @ weights)
            / (2 * step) for e in np.eye(model.model.nq)])
        np.testing.assert_allclose(hessian, differences, rtol=1e-4, atol=1e-4 * np.abs(hessian).max())


def test_a_held_sphere_against_each_obstacle_is_coals_distance():
    """A sphere is its own cover and, for a sphere, every obstacle's row is exact, so a held ball's rows against a plane,
    a rotated box, a tilted cylinder and a sphere equal coal's distances, in the CasADi rows too,
    and inside an obstacle both are negative with a gradient that points out."""
    ball = Shape("sphere", (0.04,), (0.0, 0.0, 0.1))
    obstacles = (Shape.plane(0.1), Shape("box", (0.3, 0.2, 0.4), (0.6, 0.1, 0.2), (0.1, 0.2, 0.5)),
                 Shape("cylinder", (0.1, 0.5), (-0.5, 0.3, 0.25), (0.3, 0.0, 0.0)),
                 Shape("sphere", (0.15,), (0.2, -0.6, 0.4)))
    model = CollisionModel("panda", LOCKED, "panda_hand_tcp", ball, obstacles, 0.0)
    rows = ProxyRows(model)
    names = [f"object–obstacle{k}" for k in range(4)]
    index = [rows.names.index(n) for n in names]
    pairs = [model.names.index(("object", f"obstacle{k}")) for k in range(4)]
    function = proxy_function(RobotModel(load_model("panda", LOCKED), "panda_hand_tcp"), rows)
    jacobian = function.jacobian()
    pin.seed(6)
    outside, inside = 0, 0
    for _ in range(100):
        q = pin.randomConfiguration(model.model)
        mesh = model.distances(q)[pairs]
        proxy = rows.distances(q)[index]
        np.testing.assert_allclose(np.asarray(function(q)).ravel()[index], proxy, atol=2e-6)
        apart = mesh > 0
        np.testing.assert_allclose(proxy[apart], mesh[apart], atol=1e-9)
        assert np.all(proxy[~apart] <= 1e-9)
        outside += int(apart.sum())
        # deep inside (the ball's centre within the obstacle) the row still has a gradient out
        deep = np.flatnonzero(proxy < -0.05)
        gradient = np.asarray(jacobian(q, 0))[np.asarray(index)[deep]]
        assert np.all(np.linalg.norm(gradient, axis=1) > 1e-3)
        inside += deep.size
    assert outside > 100 and inside > 5


def test_a_body_on_two_joints_is_a_model_error_naming_the_key():
    """Once a ValueError that reached the user as a traceback: a body whose geometries move with
    different joints (``part_0`` on joint 1, ``part_1`` on joint 2) has no one-joint sphere cover."""
    model = load_model("panda", LOCKED)
    geometry = pin.GeometryModel()
    for k, joint in enumerate((1, 2)):
        geometry.addGeometryObject(pin.GeometryObject(f"part_{k}", joint, 0, pin.SE3.Identity(), coal.Sphere(0.05)))
    with pytest.raises(ModelError, match=r"^robot\.model: the collision geometries of body part \(part_0, "
                                         r"part_1\) move with different joints \(panda_joint1, panda_joint2\).*"
                                         r"collision\.constrain: false") as error:
        ProxyRows(SimpleNamespace(model=model, geometry=geometry, obstacles={}))
    assert isinstance(error.value, OedError)  # the CLI prints it as one line, exit 2


def test_a_geometry_without_a_sphere_cover_is_a_model_error():
    with pytest.raises(ModelError, match=r"no capsule cover for a coal Capsule: the collision proxy covers meshes, "
                                         r"boxes, cylinders and spheres \(collision\.constrain: false"):
        surface_triangles(coal.Capsule(0.05, 0.2))
