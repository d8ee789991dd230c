"""The shape prior (Wensing, Kim & Slotine 2017) against closed forms: a point mass inside or outside
an ellipsoid or a box, a uniform box's pseudo-inertia, and the projection of a body outside the box."""

from __future__ import annotations

import numpy as np
import pytest

from oed.identify.consistent import physically_consistent, pseudo_inertia
from oed.identify.shape_prior import constrained_covariance, constraint_rows, ellipsoid_q, shape_constraints
from oed.spec.shapes import Shape

BOX = Shape("box", (0.32, 0.09, 0.04), (0.07, 0.0, 0.0), (0.0, 0.0, 0.3))


def point_mass(m, x) -> np.ndarray:
    """π (10,) of a point mass m at x: m, m x, inertia about the origin m (|x|² 1 − x xᵀ)."""
    x = np.asarray(x, dtype=float)
    I = m * (x @ x * np.eye(3) - np.outer(x, x))
    return np.r_[m, m * x, I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]]


def test_a_point_mass_is_inside_an_ellipsoid_exactly_when_tr_qj_is_nonnegative():
    A, c = np.diag([1 / 0.2**2, 1 / 0.1**2, 1 / 0.05**2]), np.array([0.1, -0.02, 0.03])
    Q = ellipsoid_q(A, c)
    rng = np.random.default_rng(0)
    for x in c + rng.uniform(-0.25, 0.25, (200, 3)) * [1, 0.5, 0.25]:
        inside = (x - c) @ A @ (x - c) <= 1
        value = np.trace(Q @ pseudo_inertia(point_mass(0.7, x)))
        assert value == pytest.approx(0.7 * (1 - (x - c) @ A @ (x - c)))
        assert (value >= 0) == inside


def test_a_box_is_three_slabs():
    R = np.array([[np.cos(0.3), -np.sin(0.3), 0], [np.sin(0.3), np.cos(0.3), 0], [0, 0, 1]])
    for local, inside in [((0.15, 0.04, 0.019), True), ((0.17, 0.0, 0.0), False), ((0.0, 0.05, 0.0), False),
                          ((0.0, 0.0, -0.021), False), ((-0.159, -0.044, 0.0), True)]:
        x = np.asarray(BOX.position) + R @ np.asarray(local)
        values = constraint_rows(BOX) @ point_mass(1.0, x)
        assert bool(np.all(values >= 0)) == inside, (local, values)


def test_a_uniform_box_satisfies_its_slabs_with_two_thirds_of_its_mass():
    """∫ (1 − x²/h²) dm over a uniform slab = m (1 − 1/3): each slab's value is 2m/3, in closed form."""
    mass, (x, y, z) = 1.3, BOX.size
    inertia_c = BOX.inertia_about_centre(mass)
    c = np.asarray(BOX.position)
    I_o = inertia_c + mass * (c @ c * np.eye(3) - np.outer(c, c))
    pi = np.r_[mass, mass * c, I_o[0, 0], I_o[0, 1], I_o[1, 1], I_o[0, 2], I_o[1, 2], I_o[2, 2]]
    # the pseudo-inertia of a uniform box in closed form: Σ = R diag(m a²/12) Rᵀ + m c cᵀ
    R = np.array([[np.cos(0.3), -np.sin(0.3), 0], [np.sin(0.3), np.cos(0.3), 0], [0, 0, 1]])
    sigma = R @ np.diag(mass * np.array([x, y, z]) ** 2 / 12) @ R.T + mass * np.outer(c, c)
    np.testing.assert_allclose(pseudo_inertia(pi)[:3, :3], sigma, atol=1e-12)
    np.testing.assert_allclose([np.trace(Q @ pseudo_inertia(pi)) for Q in shape_constraints(BOX)],
                               np.full(3, 2 * mass / 3), rtol=1e-9)


def test_the_projection_puts_a_body_outside_the_box_inside_it():
    """A point mass 5 cm beyond the box's end along its long axis, equally trusted in every
    direction: the projection moves it onto the box (its slab active), and the covariance under
    the prior has no variance across the active slab."""
    shape = Shape("box", (0.32, 0.09, 0.04), (0.07, 0.0, 0.0))
    pi_hat = point_mass(1.0, (0.07 + 0.21, 0.0, 0.0))
    information = np.diag(np.r_[1e6, np.full(3, 1e4), np.full(6, 1e2)])
    free = physically_consistent(pi_hat, information)
    boxed = physically_consistent(pi_hat, information, shape_rows=constraint_rows(shape))
    rows = constraint_rows(shape)
    assert rows[0] @ free < 0  # the unconstrained projection leaves it outside
    assert np.all(rows @ boxed >= -1e-6 * boxed[0])
    assert boxed[1] / boxed[0] < free[1] / free[0]  # its COM pulled towards the box
    covariance, active = constrained_covariance(np.linalg.inv(information), boxed, shape, tolerance=1e-4)
    assert active[0]
    assert rows[0] @ covariance @ rows[0] == pytest.approx(0.0, abs=1e-12 * np.abs(rows[0]).max() ** 2)


def test_diagnose_takes_the_shape_from_the_command_line_or_a_designs_result(tmp_path):
    """``--shape`` in the spec's flow syntax and ``--prior RESULT.json`` (its spec.object.shape) give the
    same prior; report.json names it, and a bad shape is one error naming its key path."""
    import json

    from oed.cli import main

    log = tmp_path / "sg"
    assert main(["simulate", "stop-and-go", "--out", str(log), "--form", "pose", "--mass", "1.0",
                 "--com", "0.07,0,0.05", "--inertia", "0.00081,0.0087,0.0092", "--seed", "1"]) == 0
    text = "{kind: box, size: [0.32, 0.09, 0.04], position: [0.07, 0, 0.05], rpy: [0, 0, 0]}"
    assert main(["diagnose", f"{log}.csv", "--out", str(tmp_path / "a"), "--no-plots", "-q",
                 "--effects", "bias", "--shape", text]) == 0
    result = tmp_path / "result.json"
    result.write_text(json.dumps({"spec": {"object": {"shape": {"kind": "box", "size": [0.32, 0.09, 0.04],
                                                                 "position": [0.07, 0, 0.05]}}}}))
    assert main(["diagnose", f"{log}.csv", "--out", str(tmp_path / "b"), "--no-plots", "-q",
                 "--effects", "bias", "--prior", str(result)]) == 0
    a, b = (json.loads((tmp_path / d / "report.json").read_text()) for d in "ab")
    expected = {"kind": "box", "size": [0.32, 0.09, 0.04], "position": [0.07, 0.0, 0.05], "rpy": [0.0, 0.0, 0.0]}
    assert a["prior"]["shape"] == b["prior"]["shape"] == expected
    assert a["after"]["inertia"] == b["after"]["inertia"]
    assert all(c["value"] >= -1e-9 for c in a["prior"]["constraints"])
    assert main(["diagnose", f"{log}.csv", "--out", str(tmp_path / "c"), "--no-plots", "-q",
                 "--shape", "{kind: box, size: [0.32, -1, 0.04]}"]) != 0


def test_the_uniform_solid_is_strictly_inside_its_shape():
    from oed.identify.shape_prior import uniform_solid

    for shape in (BOX, Shape("cylinder", (0.03, 0.2), (0.0, 0.01, 0.1), (0.2, 0.0, 0.0)), Shape("sphere", (0.05,))):
        pi = uniform_solid(shape, 0.8)
        assert np.all(constraint_rows(shape) @ pi > 0.1 * 0.8)
        assert np.linalg.eigvalsh(pseudo_inertia(pi)).min() > 0
