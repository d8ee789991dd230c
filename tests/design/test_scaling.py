"""The full phase compares like with like: parameters over their magnitudes, the raw spectrum
beside the scaled one, the Gramian scale of a wide spectrum, and the warning when λ_min is pinned."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from support import TASK_SPACE, tiny_spec

from oed.design.multistart import design, pinned_parameter
from oed.design.problem import DesignProblem, random_starts
from oed.errors import SpecError
from oed.model.gramian import characteristic_size, criteria, spec_parameter_scales
from oed.reports.design_report import design_report

#: These tests solve NLPs (designs, campaigns): `pytest -m "not slow"` leaves them out; CI runs all.
pytestmark = pytest.mark.slow

FULL = {**TASK_SPACE, "phase": "full", "multistart": {"starts": 2, "seed": 0}}


def test_scaled_gramian_is_the_congruence_of_the_raw_one():
    """G of θ/scales is D G D (D = diag(scales)), and ``raw`` undoes it."""
    scales = np.random.default_rng(1).uniform(0.01, 3.0, 10)
    scaled = DesignProblem(tiny_spec(FULL, parameter_scales=scales.tolist()))
    raw = DesignProblem(tiny_spec(FULL, parameter_scales=[1.0] * 10))
    for x in random_starts(raw, 2, 0):
        G = raw.gramian(x)
        np.testing.assert_allclose(scaled.gramian(x), np.outer(scales, scales) * G, rtol=1e-10,
                                   atol=1e-12 * np.abs(G).max())
        np.testing.assert_allclose(scaled.raw(scaled.gramian(x)), G, rtol=1e-10, atol=1e-12 * np.abs(G).max())


def test_default_scales_are_mass_moment_and_inertia_of_the_nominal_object():
    spec = tiny_spec(FULL, object={"mass": 2.0, "com": [0, 0, 0.05], "inertia": [0.01, 0.02, 0.03]})
    size = characteristic_size(2.0, np.diag([0.01, 0.02, 0.03]))
    assert size == pytest.approx(np.sqrt(0.06 / 2.0))
    np.testing.assert_allclose(spec_parameter_scales(spec), np.r_[2.0, [2 * size] * 3, [2 * size**2] * 6])
    given = tiny_spec(FULL, object={"mass": 2.0, "size": 0.1})
    np.testing.assert_allclose(spec_parameter_scales(given), np.r_[2.0, [0.2] * 3, [0.02] * 6])
    np.testing.assert_array_equal(spec_parameter_scales(tiny_spec(TASK_SPACE)), np.ones(3))


@pytest.mark.parametrize(("value", "pattern"), [([1.0] * 9, "expected a list of 10 numbers"),
                                                ([1.0] * 9 + [-1.0], "positive magnitudes")])
def test_bad_parameter_scales_are_named(value, pattern):
    with pytest.raises(SpecError, match=pattern) as error:
        tiny_spec(FULL, parameter_scales=value)
    assert error.value.key == "parameter_scales"


def test_wide_spectrum_is_scaled_by_its_smallest_eigenvalue():
    """trace/n for com (eigenvalues within a decade); the median λ_min where λ_min < 1e-3 trace/n."""
    wide_spectrum = {**FULL, "parameter_scales": [1e-3] + [1.0] * 9}
    for data, wide in ((TASK_SPACE, False), (wide_spectrum, True)):
        problem = DesignProblem(tiny_spec(data))
        starts = random_starts(problem, 3, 0)
        matrices = [problem.gramian(x) for x in starts]
        traces = np.median([np.trace(G) / len(G) for G in matrices])
        smallest = np.median([np.linalg.eigvalsh(G)[0] for G in matrices])
        assert bool(smallest < 1e-3 * traces) == wide
        assert problem.gramian_scale(starts) == pytest.approx(smallest if wide else traces, rel=1e-12)


def test_a_criterion_no_motion_can_change_is_reported(caplog):
    """With the mass's scale a thousandth of its value, its information (T |g|² / σ_f² in task
    space, the same for every motion) is the smallest eigenvalue: λ_min is pinned by m."""
    spec = tiny_spec(FULL, parameter_scales=[1e-3] + [1.0] * 9)
    problem = DesignProblem(spec)
    with caplog.at_level(logging.WARNING, logger="oed"):
        result = design(spec, problem=problem)
    expected = spec.duration * 9.81**2 / spec.noise.force**2 * 1e-6
    assert result.best.criteria["lambda_min"] == pytest.approx(expected, rel=2e-3)
    assert pinned_parameter(problem, result.starts, result.best.x) == "m"
    assert "pinned by m" in caplog.text
    report = design_report(problem, result)
    raw = criteria(problem.raw(report.gramian))
    assert report.payload["lambda_min_raw"] == raw["lambda_min"]
    assert report.payload["parameter_scales"] == pytest.approx([1e-3] + [1.0] * 9)
    assert "in SI units λ_min" in report.summary()


def test_a_movable_criterion_is_not_reported_as_pinned(caplog):
    spec = tiny_spec(FULL)
    problem = DesignProblem(spec)
    with caplog.at_level(logging.WARNING, logger="oed"):
        result = design(spec, problem=problem)
    assert pinned_parameter(problem, result.starts, result.best.x) is None
    assert "pinned" not in caplog.text
