"""TOPPRA retiming: the same path, faster or stretched, inside the limits; Gramian recomputed."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from oed.design.problem import DesignProblem
from oed.design.sampling import sample
from oed.execute.retime import least_slowing, retime, written_criteria
from oed.spec import parse_spec
from oed.spec.enums import RetimeMode

SPEC = {
    "name": "retime", "phase": "com", "duration": 4.0, "robot": {},
    "excitation": {"kind": "fourier", "harmonics": 3, "center_range": 0.3},
    "limits": {"margin": 0.1}, "quadrature": {"nodes": 41}, "output_rate": 250,
    # the shipped panda_com's object and sensor noise: what λ_min weighs is theirs
    "object": {"mass": 1.0, "com": [0.0, 0.0, 0.05], "inertia": [0.002, 0.002, 0.002]},
    "noise": {"force": 0.5, "torque": 0.02},
}


@pytest.fixture(scope="module")
def designed():
    problem = DesignProblem(parse_spec(SPEC, "<test>"))
    x = problem.random_start(np.random.default_rng(2))
    return problem, x


@pytest.fixture(scope="module")
def fastest(designed):
    problem, x = designed
    return retime(problem, x, RetimeMode.TIME_OPTIMAL, 250.0)


def test_time_optimal_follows_the_same_path_rest_to_rest(designed, fastest):
    problem, x = designed
    path = sample(problem, x, 2000.0).q
    distances = np.min(np.linalg.norm(fastest.trajectory.q[:, None, :] - path[None, ::4, :], axis=2), axis=1)
    assert distances.max() < 5e-3
    np.testing.assert_allclose(fastest.trajectory.q[[0, -1]], path[[0, -1]], atol=1e-6)
    np.testing.assert_allclose(fastest.trajectory.dq[[0, -1]], 0.0, atol=1e-6)


def test_time_optimal_is_faster_and_keeps_velocity_and_torque(designed, fastest):
    problem, _ = designed
    # The random start scaled to its largest feasible amplitude touches a limit, so the
    # time-optimal timing of its path is about as long, never much longer.
    assert fastest.time_optimal_duration_s <= problem.spec.duration * 1.05
    limits = problem.robot.limits
    traj = fastest.trajectory
    assert np.all(np.abs(traj.dq) <= limits.velocity)
    model, data = problem.robot.model, problem.robot.model.createData()
    for q, dq, ddq in zip(traj.q[::5], traj.dq[::5], traj.ddq[::5], strict=True):
        assert np.all(np.abs(pin.rnea(model, data, q, dq, ddq)) <= limits.effort)


def test_stretch_restores_the_designed_duration_and_slows_down(designed, fastest):
    problem, x = designed
    stretched = retime(problem, x, RetimeMode.STRETCH, 250.0)
    assert stretched.mode is RetimeMode.STRETCH
    assert stretched.trajectory.t[-1] == pytest.approx(problem.spec.duration)
    factor = fastest.duration_s / problem.spec.duration
    np.testing.assert_allclose(np.abs(stretched.trajectory.dq).max(axis=0),
                               np.abs(fastest.trajectory.dq).max(axis=0) * factor, rtol=0.05)


def test_auto_keeps_a_design_inside_its_margins(designed):
    """A motion that uses at most 90 % of each margined timing limit on every sample is written
    with its designed timing, sample for sample."""
    problem, x = designed
    inside = _scaled(problem, x, 0.9 / _largest_use(problem, x))
    kept = retime(problem, inside, RetimeMode.AUTO, 250.0)
    assert kept.mode is RetimeMode.KEEP and kept.forced_by == ()
    np.testing.assert_array_equal(kept.trajectory.q, sample(problem, inside, 250.0).q)
    assert [c.name for c in kept.candidates] == ["designed"] and kept.candidates[0].holds


def test_time_optimal_keeps_every_margined_timing_limit_densely(designed, fastest):
    """TOPPRA bounds velocity, acceleration and torque at its grid points and neither the jerk nor
    the torque rate; the output is slowed just enough to keep all five on every sample (the torque
    rate checked by central differences of Pinocchio's rnea, to their accuracy)."""
    problem, _ = designed
    limits, keep = problem.robot.limits, 1.0 - problem.spec.limits.margin
    traj = fastest.trajectory
    assert fastest.duration_s >= fastest.time_optimal_duration_s
    assert traj.t[-1] == pytest.approx(fastest.duration_s)
    jerk = np.gradient(traj.ddq, traj.t, axis=0)
    model, data = problem.robot.model, problem.robot.model.createData()
    tau = np.array([pin.rnea(model, data, q, dq, ddq) for q, dq, ddq in zip(traj.q, traj.dq, traj.ddq, strict=True)])
    ratios = {"velocity": np.max(np.abs(traj.dq) / (keep * limits.velocity)),
              "acceleration": np.max(np.abs(traj.ddq) / (keep * limits.acceleration)),
              "jerk": np.max(np.abs(jerk) / (keep * limits.jerk)),
              "torque": np.max(np.abs(tau) / (keep * limits.effort))}
    assert max(ratios.values()) <= 1.0 + 1e-9, ratios
    torque_rate = np.gradient(tau, traj.t, axis=0)
    ratios["torque_rate"] = np.max(np.abs(torque_rate) / (keep * problem.spec.limits.torque_rate))
    assert ratios["torque_rate"] <= 1.01, ratios
    if fastest.duration_s > fastest.time_optimal_duration_s * 1.001:  # slowed: no slower than needed
        assert max(ratios.values()) > 0.9, ratios


# --- auto: the designed timing, slowed uniformly -----------------------------------------------


def _scaled(problem, x, alpha: float) -> np.ndarray:
    """x with its oscillation about the centre (every row of C but the constant one) times alpha."""
    C = problem.coefficients(x).copy()
    C[1:] *= alpha
    return C.reshape(-1, order="F")


def _reference_use(problem, trajectory, keep: float) -> dict:
    """The largest fraction of each margined timing limit used on the samples, from Pinocchio's
    rnea (torque) and its central differences (torque rate), not from oed's own dynamics."""
    limits = problem.robot.limits
    model, data = problem.robot.model, problem.robot.model.createData()
    tau = np.array([pin.rnea(model, data, q, dq, ddq) for q, dq, ddq in
                    zip(trajectory.q, trajectory.dq, trajectory.ddq, strict=True)])
    use = {"velocity": np.max(np.abs(trajectory.dq) / (keep * limits.velocity)),
           "acceleration": np.max(np.abs(trajectory.ddq) / (keep * limits.acceleration)),
           "jerk": np.max(np.abs(trajectory.dddq) / (keep * limits.jerk)),
           "torque": np.max(np.abs(tau) / (keep * limits.effort))}
    if problem.spec.limits.torque_rate is not None:
        rate = np.gradient(tau, trajectory.t, axis=0)
        use["torque_rate"] = np.max(np.abs(rate) / (keep * problem.spec.limits.torque_rate))
    return use


def _largest_use(problem, x) -> float:
    return max(_reference_use(problem, sample(problem, x, 250.0), 1.0 - problem.spec.limits.margin).values())


def _slowed_reference(problem, x, k: float, rate: float = 250.0):
    """x's motion slowed by k, sampled at k t_i for the designed sample times t_i (so that the
    slowed samples are the designed ones, each derivative divided by k^order)."""
    from oed.model.trajectory import SampledTrajectory

    d = sample(problem, x, rate)
    return SampledTrajectory(t=d.t * k, q=d.q, dq=d.dq / k, ddq=d.ddq / k**2, dddq=d.dddq / k**3)


def test_least_slowing_matches_the_closed_forms(designed):
    """Velocity, acceleration and jerk need k = r, √r, ∛r for a use r of the margined limit;
    torque, whose gravity part g(q) stays, k = 1/√u with u the largest 1/k² that keeps
    |g + (τ − g)/k²| inside (τ and g from Pinocchio's rnea); the torque rate is checked on
    the slowed motion itself: inside at k, outside just below it."""
    problem, x = designed
    keep = 1.0 - problem.spec.limits.margin
    fast = _scaled(problem, x, 1.3 / _largest_use(problem, x))
    trajectory = sample(problem, fast, 250.0)
    overall, each = least_slowing(problem, trajectory)
    limits = problem.robot.limits
    ratios = {"velocity": np.max(np.abs(trajectory.dq) / (keep * limits.velocity)),
              "acceleration": np.max(np.abs(trajectory.ddq) / (keep * limits.acceleration)),
              "jerk": np.max(np.abs(trajectory.dddq) / (keep * limits.jerk))}
    for name, order in (("velocity", 1), ("acceleration", 2), ("jerk", 3)):
        assert each[name] == pytest.approx(max(ratios[name] ** (1 / order), 1.0), rel=1e-6), name
    model, data = problem.robot.model, problem.robot.model.createData()
    zero = np.zeros(problem.robot.nq)
    g = np.array([pin.rnea(model, data, q, zero, zero) for q in trajectory.q])
    tau = np.array([pin.rnea(model, data, q, dq, ddq) for q, dq, ddq in
                    zip(trajectory.q, trajectory.dq, trajectory.ddq, strict=True)])
    bound, dynamic = keep * limits.effort, tau - g
    with np.errstate(divide="ignore"):
        u = np.where(dynamic > 0, (bound - g) / dynamic, np.where(dynamic < 0, (-bound - g) / dynamic, np.inf))
    assert each["torque"] == pytest.approx(max(1 / np.sqrt(min(u.min(), 1.0)), 1.0), rel=1e-6)
    assert overall == pytest.approx(max(each.values()), rel=1e-6)
    assert overall > 1.05  # the case needs a slowing
    rate_limit = keep * problem.spec.limits.torque_rate

    def rate_use(k):
        slowed_motion = _slowed_reference(problem, fast, k)
        tau_k = np.array([pin.rnea(model, data, q, dq, ddq) for q, dq, ddq in
                          zip(slowed_motion.q, slowed_motion.dq, slowed_motion.ddq, strict=True)])
        return np.max(np.abs(np.gradient(tau_k, slowed_motion.t, axis=0))) / rate_limit

    if each["torque_rate"] > 1:
        assert rate_use(each["torque_rate"]) <= 1 + 1e-6 < rate_use(each["torque_rate"] * (1 - 1e-4))


def test_auto_slows_a_design_a_little_over_its_limits_and_keeps_its_information(designed):
    """A motion that a uniform slowing of 1.5 % brings inside: auto slows the designed timing by
    that (not TOPPRA's different motion), keeps at least 95 % of λ_min, and what it writes keeps
    every margined limit (Pinocchio's rnea for the torques); result.json's reasons are there.

    (This motion's λ_min is set by its dynamics, and falls about as k⁻³ under a slowing k: 1.5 %
    keeps 95.6 %, 3 % would keep 91 %.)"""
    problem, x = designed
    keep = 1.0 - problem.spec.limits.margin
    low, high = 0.5 / _largest_use(problem, x), 2.0 / _largest_use(problem, x)  # bisect: k = 1.015
    for _ in range(40):
        middle = 0.5 * (low + high)
        k, _ = least_slowing(problem, sample(problem, _scaled(problem, x, middle), 250.0))
        low, high = (middle, high) if k < 1.015 else (low, middle)
    over = _scaled(problem, x, high)
    k, each = least_slowing(problem, sample(problem, over, 250.0))
    assert 1.01 < k <= 1.02
    retimed = retime(problem, over, RetimeMode.AUTO, 250.0)
    assert retimed.mode is RetimeMode.SLOW
    assert retimed.slowing == pytest.approx(k, rel=1e-3)
    assert retimed.duration_s == pytest.approx(problem.spec.duration * retimed.slowing)
    assert retimed.trajectory.t[-1] == pytest.approx(retimed.duration_s)
    assert max(_reference_use(problem, retimed.trajectory, keep).values()) <= 1 + 1e-6
    designed_lambda = written_criteria(problem, sample(problem, over, 250.0))["lambda_min"]
    assert written_criteria(problem, retimed.trajectory)["lambda_min"] >= 0.95 * designed_lambda
    names = [c.name for c in retimed.candidates]
    assert names[:2] == ["designed", "slowed"] and not retimed.candidates[0].holds
    assert retimed.forced_by[0].limit == max(each, key=each.get)
    assert retimed.forced_by[0].use > 1 and retimed.forced_by[0].slowing == pytest.approx(k, rel=1e-6)
    best = max((c for c in retimed.candidates if c.holds), key=lambda c: c.criterion)
    assert best.name == "slowed"


def test_auto_stretches_a_design_that_breaks_only_the_torque_rate():
    """With a torque-rate limit whose margined value is 1/1.2 of what the designed timing needs
    (every other limit well inside), auto slows the timing until the torque rate, from central
    differences of Pinocchio's rnea on what is written, keeps its margined limit."""
    keep = 0.9
    base = DesignProblem(parse_spec({**SPEC, "limits": {"margin": 0.1, "torque_rate": False}}, "<test>"))
    x = base.random_start(np.random.default_rng(2))
    x = _scaled(base, x, 0.8 / _largest_use(base, x))
    model, data = base.robot.model, base.robot.model.createData()
    motion = sample(base, x, 250.0)
    tau = np.array([pin.rnea(model, data, q, dq, ddq) for q, dq, ddq in
                    zip(motion.q, motion.dq, motion.ddq, strict=True)])
    peak = np.max(np.abs(np.gradient(tau, motion.t, axis=0)))
    problem = DesignProblem(parse_spec({**SPEC, "limits": {"margin": 0.1, "torque_rate": float(peak / (1.2 * keep))}},
                                       "<test>"))
    use = _reference_use(problem, motion, keep)
    assert use["torque_rate"] == pytest.approx(1.2, rel=1e-6)
    assert max(v for name, v in use.items() if name != "torque_rate") <= 0.8 + 1e-9
    retimed = retime(problem, x, RetimeMode.AUTO, 250.0)
    assert [f.limit for f in retimed.forced_by] == ["torque_rate"]
    assert retimed.forced_by[0].use == pytest.approx(1.2, rel=1e-3)
    assert retimed.duration_s > problem.spec.duration
    assert _reference_use(problem, retimed.trajectory, keep)["torque_rate"] <= 1 + 1e-3


#: A 3 kg object 15 cm out: the time-optimal timing of this spec's start 2 is torque-bound.
HEAVY = {**SPEC, "limits": {"margin": 0.1, "torque_rate": False},
         "object": {"mass": 3.0, "com": [0.0, 0.0, 0.15], "inertia": [0.02, 0.02, 0.02]}}


@pytest.fixture(scope="module")
def heavy():
    problem = DesignProblem(parse_spec(HEAVY, "<test>"))
    return problem, problem.random_start(np.random.default_rng(2))


def _torque_use(problem, q, dq, ddq) -> float:
    """The largest |τ| / ((1 − margin) effort), τ from Pinocchio's rnea."""
    model, data = problem.robot.model, problem.robot.model.createData()
    tau = np.array([pin.rnea(model, data, *state) for state in zip(q, dq, ddq, strict=True)])
    return float(np.max(np.abs(tau) / ((1 - problem.spec.limits.margin) * model.effortLimit)))


def test_toppras_own_timing_keeps_the_margined_torque_where_torque_binds(heavy):
    """TOPPRA's own timing, sampled at 1 kHz, reaches (1 − margin) of the effort limit and stays
    within 1 % of it (its constraint holds at its grid points), the torques from Pinocchio's rnea."""
    from oed.execute.retime import time_optimal

    problem, x = heavy
    trajectory, fastest = time_optimal(problem, x)
    t = np.linspace(0.0, fastest, int(fastest * 1000) + 1)
    assert 0.98 < _torque_use(problem, *(np.asarray(trajectory(t, order)) for order in range(3))) <= 1.01


def test_the_time_optimal_timing_written_keeps_the_margined_torque_on_every_sample(heavy):
    """What is written (TOPPRA's timing slowed where its spline leaves the limits between grid
    points) keeps (1 − margin) of the effort limit on every sample, and is torque-bound."""
    problem, x = heavy
    written = retime(problem, x, RetimeMode.TIME_OPTIMAL, 250.0).trajectory
    assert 0.97 < _torque_use(problem, written.q, written.dq, written.ddq) <= 1 + 1e-6


def test_auto_never_writes_a_timing_that_breaks_a_limit_when_another_keeps_them(designed, monkeypatch):
    """Should TOPPRA's stretched timing come back still over a limit (its slowing gives up after
    30 rounds), auto writes the uniformly slowed timing that keeps them, even though the breaking
    one, being quicker, carries more information."""
    import oed.execute.retime as retime_module
    from oed.execute.retime import Retimed

    problem, x = designed
    over = _scaled(problem, x, 1.3 / _largest_use(problem, x))
    quick = sample(problem, over, 250.0)  # breaks the margined limits by 30 %

    def toppra_gave_up(problem, x, mode, rate):
        return Retimed(quick, RetimeMode.STRETCH, problem.spec.duration, 0.5 * problem.spec.duration)

    monkeypatch.setattr(retime_module, "_toppra", toppra_gave_up)
    retimed = retime(problem, over, RetimeMode.AUTO, 250.0)
    by_name = {c.name: c for c in retimed.candidates}
    assert not by_name["stretched"].holds and by_name["slowed"].holds
    assert by_name["stretched"].criterion > by_name["slowed"].criterion
    assert retimed.mode is RetimeMode.SLOW


def test_the_slowing_brings_a_torque_over_its_margin_but_under_its_limit_inside(heavy):
    """TOPPRA's spline stands in for a path whose torque alone leaves its margined limit: the
    elbow swinging 0.05 rad over 0.5 s (1 − cos) with the 3 kg object held out. Its torque uses
    104 % of (1 − margin) of the effort limit (94 % of the limit itself; Pinocchio's rnea),
    while its velocity, acceleration and jerk stay well inside their margined limits. The
    slowing stretches it until the torque is inside its margin, and no further than one 2 %
    step beyond that (the gravity part does not scale with the speed)."""
    from oed.execute.retime import _resample, _slow_into_limits

    problem, _ = heavy
    limits, keep = problem.robot.limits, 1 - problem.spec.limits.margin
    base = np.array([0.0, 0.785, 0.0, -2.356, 0.0, 2.356, 0.785])
    period, amplitude, w = 0.5, 0.05, 2 * np.pi / 0.5

    def path(tau, order):
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        swing = [amplitude * (1 - np.cos(w * tau)), amplitude * w * np.sin(w * tau),
                 amplitude * w**2 * np.cos(w * tau)][order]
        out = np.tile(base, (tau.size, 1)) if order == 0 else np.zeros((tau.size, 7))
        out[:, 3] += swing
        return out

    before = _resample(path, period, period, 1000.0)
    assert np.max(np.abs(before.dq) / (keep * limits.velocity)) < 0.5
    assert np.max(np.abs(before.ddq) / (keep * limits.acceleration)) < 0.8
    assert np.max(np.abs(before.dddq) / (keep * limits.jerk)) < 0.1
    assert 1.02 < _torque_use(problem, before.q, before.dq, before.ddq) < 1 / keep
    after, duration = _slow_into_limits(problem, path, period, period, before, 1000.0)
    assert _torque_use(problem, after.q, after.dq, after.ddq) <= 1.0
    slower = _resample(path, period, duration / 1.02, 1000.0)  # one step less
    assert period < duration and _torque_use(problem, slower.q, slower.dq, slower.ddq) > 1.0
