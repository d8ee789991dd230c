"""The sphere proxy of the arm's meshes is conservative: its distance never exceeds coal's mesh
distance, and its spheres contain every point of each mesh's convex hull."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from oed.collision import CollisionModel
from oed.collision_proxy import fit_spheres, proxy_distances, sphere_sets


@pytest.fixture(scope="module")
def arm():
    model = CollisionModel("panda", ("panda_finger_joint1", "panda_finger_joint2"), "panda_hand_tcp", None, (),
                           0.0)
    return model, sphere_sets(model)


def _inside(sphere_set, points: np.ndarray) -> np.ndarray:
    gaps = np.linalg.norm(points[:, None, :] - sphere_set.centres[None, :, :], axis=2) - sphere_set.radii
    return gaps.min(axis=1) <= 1e-12


def test_the_spheres_contain_the_convex_hull_of_a_box():
    """Random convex combinations of a rotated box's corners all lie in the fitted spheres."""
    rng = np.random.default_rng(0)
    corners = np.array([[x, y, z] for x in (0, 0.3) for y in (0, 0.08) for z in (0, 0.05)])
    rotation = pin.rpy.rpyToMatrix(0.4, -0.3, 1.1)
    corners = corners @ rotation.T + np.array([0.1, -0.2, 0.5])
    spheres = fit_spheres("box", corners)
    weights = rng.dirichlet(np.ones(8), size=5000)
    assert np.all(_inside(spheres, weights @ corners))
    assert spheres.radii.max() <= 1.12 * np.sqrt(0.04**2 + 0.025**2) + 1e-9  # ≤ 1.12 × the capsule radius


def test_every_mesh_vertex_is_inside_its_spheres(arm):
    model, spheres = arm
    assert len(spheres) >= 9  # link0 … link7 and the hand are meshes
    for index, sphere_set in spheres.items():
        vertices = np.asarray(model.geometry.geometryObjects[index].geometry.vertices())
        assert np.all(_inside(sphere_set, vertices)), sphere_set.name


def test_the_proxy_distance_never_exceeds_the_mesh_distance(arm):
    """Over random configurations, for every SRDF-enabled pair of meshes."""
    model, spheres = arm
    pin.seed(2)
    checked = 0
    for _ in range(200):
        q = pin.randomConfiguration(model.model)
        mesh = model.distances(q)
        proxy = proxy_distances(model, spheres, q)
        measured = np.isfinite(proxy)
        assert np.all(proxy[measured] <= mesh[measured] + 1e-9)
        checked += int(measured.sum())
    assert checked > 200 * 10
