"""The report's identifiability rule (oed.identify.payload): principal moments and their standard
errors against sampling (independent reference: the spread of eigenvalues of drawn inertias), and
the rule against closed forms (an axis-aligned body with independent entries: σ of a principal
moment is σ of its diagonal entry)."""

from types import SimpleNamespace

import numpy as np
from scipy.spatial.transform import Rotation

from oed.identify.payload import IDENTIFIABLE_RELATIVE_STD, LENGTH_FLOOR_M, identifiability, principal_moments
from oed.model.wrench import parameters_from_physical

UPPER = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)]


def _entries(inertia: np.ndarray) -> np.ndarray:
    return np.array([inertia[i, j] for i, j in UPPER])


def _matrix(entries: np.ndarray) -> np.ndarray:
    xx, xy, yy, xz, yz, zz = entries
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def test_principal_moment_std_matches_the_spread_of_drawn_inertias():
    """A turned body with distinct moments and correlated entries: the delta-method σ of each
    principal moment is the standard deviation of the eigenvalues of inertias drawn from the
    covariance (to the sampling error of 20 000 draws and second-order terms)."""
    rng = np.random.default_rng(3)
    rotation = Rotation.from_rotvec([0.4, -0.3, 0.5]).as_matrix()
    inertia = rotation @ np.diag([1e-3, 4e-3, 9e-3]) @ rotation.T
    root = 5e-5 * rng.standard_normal((6, 6))
    covariance = root @ root.T
    values, std = principal_moments(inertia, covariance)
    draws = rng.multivariate_normal(_entries(inertia), covariance, size=20000)
    spread = np.array([np.linalg.eigvalsh(_matrix(d)) for d in draws]).std(axis=0)
    np.testing.assert_allclose(values, [1e-3, 4e-3, 9e-3], rtol=1e-12)
    np.testing.assert_allclose(std, spread, rtol=0.03)


def _rule(moments, entry_std, mass=0.4):
    """identifiability() of an axis-aligned body at the origin whose π is known but for its inertia
    entries, independent with these σ (6,) [xx, xy, yy, xz, yz, zz]."""
    pi = parameters_from_physical(mass, np.zeros(3), np.diag(moments))
    covariance = np.zeros((10, 10))
    covariance[4:, 4:] = np.diag(np.square(entry_std))
    return identifiability(pi, SimpleNamespace(pi_covariance=covariance, pi_null=np.zeros((10, 0))), False)


def test_each_principal_moment_must_be_determined():
    """A rod: two moments of 3e-3 kg·m², an axial one of 6e-5, every entry known to 2.5e-4. The
    large moments are determined (z = 12), the axial one not (z = 0.24): the inertia is not
    identifiable, and the relative error is the axial moment's σ over it (closed form). The
    same σ on a cube's three 4.8e-3 moments determines it."""
    entry_std = np.full(6, 2.5e-4)
    rod = _rule([3e-3, 3e-3, 6e-5], entry_std)
    assert rod["inertia"] is False
    np.testing.assert_allclose(rod["relative_std"]["inertia"], 2.5e-4 / 6e-5, rtol=1e-6)
    np.testing.assert_allclose(rod["principal_moments"]["value"], [6e-5, 3e-3, 3e-3], rtol=1e-9)
    np.testing.assert_allclose(rod["principal_moments"]["std"], np.full(3, 2.5e-4), rtol=1e-6)
    cube = _rule([4.8e-3] * 3, entry_std)
    assert cube["inertia"] is True
    np.testing.assert_allclose(cube["relative_std"]["inertia"], 2.5e-4 / 4.8e-3, rtol=1e-6)


def test_a_moment_below_a_one_centimetre_body_is_judged_against_that_body():
    """A moment smaller than m (1 cm)² is judged against m (1 cm)² (a physical floor): a thin rod's
    axial moment of 1e-6 with σ 1e-5 is determined as well as a 1 cm body needs (0.4 kg:
    floor 4e-5, relative 0.25 < 1/3)."""
    mass = 0.4
    result = _rule([3e-3, 3e-3, 1e-6], [1e-5] * 6, mass)
    floor = mass * LENGTH_FLOOR_M**2
    np.testing.assert_allclose(result["relative_std"]["inertia"], 1e-5 / floor, rtol=1e-6)
    assert 1e-5 / floor < IDENTIFIABLE_RELATIVE_STD and result["inertia"] is True
