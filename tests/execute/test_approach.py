"""execute.csv: a run a controller can execute, from the approach configuration to the design's
start, the design, and back, rest to rest and inside every limit, checked independently."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import yaml
from support import JOINT_SPACE, tiny_spec

from oed.cli import main
from oed.execute.approach import minimum_jerk

#: These tests solve NLPs (designs, campaigns): `pytest -m "not slow"` leaves them out; CI runs all.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    folder = tmp_path_factory.mktemp("execute")
    approach_from = [0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.5]
    spec = folder / "spec.yaml"
    spec.write_text(yaml.safe_dump({**JOINT_SPACE, "multistart": {"starts": 1, "seed": 0},
                                    "robot": {**JOINT_SPACE["robot"], "approach_from": approach_from}}))
    assert main(["design", str(spec), "--out", str(folder / "out"), "--quiet", "--no-plots"]) == 0
    with open(folder / "out" / "execute.csv") as handle:
        rows = list(csv.reader(handle))
    header, table = rows[0], np.array(rows[1:], dtype=float)
    with open(folder / "out" / "trajectory.csv") as handle:
        designed = np.array(list(csv.reader(handle))[1:], dtype=float)
    result = json.loads((folder / "out" / "result.json").read_text())
    return header, table, designed, result, np.array(approach_from)


def test_the_run_starts_and_ends_at_rest_at_the_approach_configuration(written):
    header, table, designed, result, start = written
    assert header == ["t", *(f"{p}{i}" for p in ("q", "dq", "ddq", "tau") for i in range(1, 8)), "segment"]
    q, dq, ddq = table[:, 1:8], table[:, 8:15], table[:, 15:22]
    for row in (0, -1):
        np.testing.assert_allclose(q[row], start, atol=1e-9)
        np.testing.assert_allclose(dq[row], 0, atol=1e-9)
        np.testing.assert_allclose(ddq[row], 0, atol=1e-9)
    segment = table[:, -1]
    assert list(np.unique(segment)) == [0, 1, 2] and np.all(np.diff(segment) >= 0)
    excitation = table[segment == 1]
    np.testing.assert_allclose(excitation[:, 1:22], designed[1:, 1:22], rtol=0, atol=1e-9)
    assert np.all(np.diff(table[:, 0]) > 0)
    assert result["execute"]["duration_s"] == pytest.approx(table[-1, 0])


def test_every_limit_holds_on_the_whole_file(written, robot):
    """Independent checks: finite differences for jerk and torque rate, Pinocchio's rnea for the
    torques (which also match the file's columns), its forward kinematics for the sensor height."""
    import pinocchio as pin

    _, table, _, _, _ = written
    from oed.design.problem import DesignProblem
    from oed.spec import parse_spec

    problem = DesignProblem(parse_spec({**JOINT_SPACE, "multistart": {"starts": 1, "seed": 0}}, "<t>"))
    limits, model = problem.robot.limits, problem.robot.model
    data = model.createData()
    t, q, dq, ddq, tau = table[:, 0], table[:, 1:8], table[:, 8:15], table[:, 15:22], table[:, 22:29]
    assert np.all((q >= limits.lower) & (q <= limits.upper))
    assert np.all(np.abs(dq) <= limits.velocity) and np.all(np.abs(ddq) <= limits.acceleration)
    assert np.all(np.abs(np.gradient(ddq, t, axis=0)) <= limits.jerk)
    reference = np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(q, dq, ddq, strict=True)])
    np.testing.assert_allclose(tau, reference, rtol=1e-6, atol=1e-6)
    assert np.all(np.abs(reference) <= limits.effort)
    assert np.all(np.abs(np.gradient(reference, t, axis=0)) <= 1000.0 * 1.01)
    heights = []
    for configuration in q[::5]:
        pin.framesForwardKinematics(model, data, configuration)
        heights.append(data.oMf[problem.robot.frame_id].translation[2])
    assert min(heights) >= JOINT_SPACE["limits"]["table_height"] - 1e-9


def test_minimum_jerk_is_rest_to_rest_with_its_documented_peaks():
    q_from, q_to, duration = np.zeros(2), np.array([1.0, -2.0]), 2.0
    t = np.linspace(0, duration, 20001)
    q, dq, ddq, dddq = minimum_jerk(q_from, q_to, duration, t)
    np.testing.assert_allclose(q[[0, -1]], [q_from, q_to], atol=1e-12)
    np.testing.assert_allclose(dq[[0, -1]], 0, atol=1e-12)
    np.testing.assert_allclose(ddq[[0, -1]], 0, atol=1e-12)
    np.testing.assert_allclose(np.gradient(q, t, axis=0)[1:-1], dq[1:-1], atol=1e-6)
    np.testing.assert_allclose(np.gradient(dq, t, axis=0)[1:-1], ddq[1:-1], atol=1e-5)
    np.testing.assert_allclose(np.abs(dq).max(0), 1.875 * np.abs(q_to) / duration, rtol=1e-6)
    np.testing.assert_allclose(np.abs(ddq).max(0), 10 / np.sqrt(3) * np.abs(q_to) / duration**2, rtol=1e-4)
    np.testing.assert_allclose(np.abs(dddq).max(0), 60 * np.abs(q_to) / duration**3, rtol=1e-9)


def test_the_runs_closest_approach_is_that_of_every_sample(written):
    """result.json's execute.collision, combined from the excitation's check and the approach and
    return moves, is the closest approach that the check finds on execute.csv as one run (which
    tests/collision/test_check.py compares with coal's distances of every pair on every sample)."""
    from oed.collision.check import CollisionModel

    header, table, designed, result, start = written
    arm = CollisionModel("panda", ("panda_finger_joint1", "panda_finger_joint2"), "panda_hand_tcp", None, (),
                         result["collision"]["margin_m"])
    whole = arm.closest(table[:, 0], table[:, 1:8])
    reported = result["execute"]["collision"]
    # the small spec designed without collision constraints swings the hand into link 1, so the
    # closest approach is below the margin, where every sample is measured exactly
    assert whole.distance_m < result["collision"]["margin_m"]
    assert reported["distance_m"] == pytest.approx(whole.distance_m, abs=1e-9)
    assert reported["time_s"] == pytest.approx(whole.time_s, abs=1e-9)
    assert tuple(reported["pair"]) == whole.pair
    assert reported["distance_m"] <= result["collision"]["distance_m"] + 1e-12  # the run holds the excitation


def test_a_collision_in_the_approach_alone_is_said(written):
    """The console names a collision that only the (undesigned) approach or return makes."""
    import copy

    from oed.reports.design_report import DesignReport

    *_, result, _ = written
    payload = copy.deepcopy(result)
    payload["collision"].update(distance_m=0.05, constrained=False)
    payload["execute"]["collision"].update(distance_m=-0.02, time_s=0.4, pair=["panda_link1_0", "panda_hand_0"])
    text = DesignReport(None, None, None, payload).summary()
    assert ("execute.csv's approach or return (not designed, only checked) brings panda_link1_0 – panda_hand_0 "
            "to -20.0 mm at 0.40 s — COLLISION; choose another robot.approach_from") in text
    payload["execute"]["collision"]["distance_m"] = 0.03
    assert "approach or return" not in DesignReport(None, None, None, payload).summary()


# --- the moves themselves: closed-form durations, margined limits, one time axis --------------

#: The small Panda spec without a torque-rate limit, so that velocity, acceleration or jerk binds.
NO_TORQUE_RATE = {**JOINT_SPACE, "limits": {"margin": 0.1, "table_height": 0.2, "torque_rate": False}}
MOVE_RATE = 2000.0  # Hz: the moves' durations are whole samples, so a fine grid pins them


@pytest.fixture(scope="module")
def start_of():
    """(problem, a designed trajectory at MOVE_RATE) of a spec, each built once."""
    from oed.design.problem import DesignProblem, random_starts
    from oed.design.sampling import sample

    built = {}

    def build(data):
        key = yaml.safe_dump(data)
        if key not in built:
            problem = DesignProblem(tiny_spec(data))
            built[key] = problem, sample(problem, random_starts(problem, 1, 0)[0], MOVE_RATE)
        return built[key]

    return build


def _closed_form_durations(model, keep: float, distance: np.ndarray) -> dict[str, float]:
    """The shortest quintic rest-to-rest move over ``distance`` (nq,) rad that keeps each margined
    rate limit: peak |q'| = 15/8 d/T, |q''| = 10/√3 d/T², |q'''| = 60 d/T³ (the quintic's own
    extrema, from s(τ) = 10τ³ − 15τ⁴ + 6τ⁵), the URDF's velocity and the robot's acceleration
    and jerk limits."""
    from oed.model.robot import RobotModel

    limits = RobotModel(model).limits
    return {"velocity": np.max(15 / 8 * distance / (keep * np.asarray(model.velocityLimit))),
            "acceleration": np.sqrt(np.max(10 / np.sqrt(3) * distance / (keep * limits.acceleration))),
            "jerk": np.cbrt(np.max(60 * distance / (keep * limits.jerk)))}


@pytest.mark.parametrize(("joint", "distance", "binding"), [(6, 2e-4, "jerk"), (0, 0.2, "acceleration"),
                                                            (0, 1.0, "velocity")])
def test_a_move_lasts_the_closed_form_minimum_jerk_bound_of_the_limit_that_binds(start_of, joint, distance,
                                                                               binding):
    """The approach's duration is the quintic's closed-form least duration under the margined
    velocity, acceleration and jerk limits, rounded up to whole samples; its samples keep those
    margined limits, and the binding one is used to within a sample's rounding."""
    from oed.execute.approach import APPROACH, executable

    problem, trajectory = start_of(NO_TORQUE_RATE)
    keep = 1 - problem.spec.limits.margin
    q0 = trajectory.q[0]
    delta = np.zeros(problem.robot.nq)
    delta[joint] = distance if q0[joint] < 0 else -distance  # away from the nearer joint limit
    run = executable(problem, trajectory, q0 + delta, MOVE_RATE)
    bounds = _closed_form_durations(problem.robot.model, keep, np.abs(delta))
    assert max(bounds, key=bounds.get) == binding
    least = max(bounds.values())
    assert run.approach_s == pytest.approx(np.ceil(least * MOVE_RATE - 1e-9) / MOVE_RATE, abs=1e-12)
    move = run.trajectory
    approach = run.segment == APPROACH
    limits = problem.robot.limits
    uses = {"velocity": np.max(np.abs(move.dq[approach]) / (keep * limits.velocity)),
            "acceleration": np.max(np.abs(move.ddq[approach]) / (keep * limits.acceleration)),
            "jerk": np.max(np.abs(move.dddq[approach]) / (keep * limits.jerk))}
    assert max(uses.values()) <= 1 + 1e-9
    order = {"velocity": 1, "acceleration": 2, "jerk": 3}[binding]
    assert uses[binding] >= (least / run.approach_s) ** order * (1 - 1e-3)


def test_short_moves_keep_the_margined_torque_rate(start_of):
    """Where the torque rate binds (short, quick moves of the shoulder, 0.1–10 mrad), each move
    keeps (1 − margin) of the spec's torque-rate limit, from central differences of Pinocchio's
    rnea, and is not slowed far past it (one lengthening of 10 % cuts the rate by at most about
    1.1³, a whole sample of rounding aside).
    Many distances, since each lengthening is a 10 % step: a move checked against the limit
    itself would land between the margined limit and the limit for some of them."""
    import pinocchio as pin

    from oed.execute.approach import APPROACH, executable

    problem, trajectory = start_of(JOINT_SPACE)
    keep, limit = 1 - problem.spec.limits.margin, problem.spec.limits.torque_rate
    model, data = problem.robot.model, problem.robot.model.createData()
    for distance in np.geomspace(1e-4, 1e-2, 12):
        delta = np.zeros(problem.robot.nq)
        delta[1] = distance
        run = executable(problem, trajectory, trajectory.q[0] + delta, MOVE_RATE)
        approach = run.segment == APPROACH
        move = run.trajectory
        tau = np.array([pin.rnea(model, data, q, dq, ddq) for q, dq, ddq in
                        zip(move.q[approach], move.dq[approach], move.ddq[approach], strict=True)])
        use = np.max(np.abs(np.gradient(tau, move.t[approach], axis=0))) / (keep * limit)
        assert 0.95 / 1.1**3 < use <= 1 + 1e-6, distance


def test_the_run_has_one_time_axis_from_zero_whatever_the_trajectorys_clock(start_of):
    """A trajectory whose samples start at t = 100 s: the run's axis still starts at 0, steps by
    one sample throughout, and its excitation is the trajectory shifted by the approach."""
    from oed.execute.approach import EXCITATION, executable
    from oed.model.trajectory import SampledTrajectory

    problem, trajectory = start_of(JOINT_SPACE)
    late = SampledTrajectory(t=trajectory.t + 100.0, q=trajectory.q, dq=trajectory.dq, ddq=trajectory.ddq,
                             dddq=trajectory.dddq)
    start = trajectory.q[0] + 0.05
    run, reference = executable(problem, late, start, MOVE_RATE), executable(problem, trajectory, start, MOVE_RATE)
    t = run.trajectory.t
    assert t[0] == 0.0
    np.testing.assert_allclose(np.diff(t), 1 / MOVE_RATE, rtol=1e-6)
    np.testing.assert_allclose(t[run.segment == EXCITATION], trajectory.t[1:] + run.approach_s, atol=1e-9)
    np.testing.assert_allclose(t, reference.trajectory.t, atol=1e-9)


def test_the_approach_and_the_return_each_last_their_own_closed_form(start_of):
    """An excitation that ends elsewhere than it starts (a quintic from q_a to q_b): the approach
    from ``start`` and the return to it cover different distances, and each lasts its own closed
    form, on the run's clock and as reported."""
    from oed.execute.approach import APPROACH, EXCITATION, RETURN, executable, minimum_jerk
    from oed.model.trajectory import SampledTrajectory

    problem, trajectory = start_of(NO_TORQUE_RATE)
    keep = 1 - problem.spec.limits.margin
    q_a = trajectory.q[0]
    q_b = q_a.copy()
    q_b[0] += 0.6 if q_a[0] < 0 else -0.6
    t = np.arange(int(2.0 * MOVE_RATE) + 1) / MOVE_RATE
    excitation = SampledTrajectory(t, *minimum_jerk(q_a, q_b, 2.0, t))
    start = q_a.copy()
    start[0] -= 0.3 if q_a[0] < 0 else -0.3  # 0.3 rad before q_a, 0.9 rad from q_b
    run = executable(problem, excitation, start, MOVE_RATE)
    clock, segment = run.trajectory.t, run.segment
    approach, back = clock[segment == APPROACH], clock[segment == RETURN]
    spans = {APPROACH: approach[-1] - approach[0],  # the shared boundary sample is the approach's
             RETURN: back[-1] - clock[segment == EXCITATION][-1]}
    for duration, distance, code in ((run.approach_s, q_a - start, APPROACH), (run.return_s, start - q_b, RETURN)):
        bounds = _closed_form_durations(problem.robot.model, keep, np.abs(distance))
        assert duration == pytest.approx(np.ceil(max(bounds.values()) * MOVE_RATE - 1e-9) / MOVE_RATE, abs=1e-12)
        assert spans[code] == pytest.approx(duration, abs=1e-9)
    assert run.return_s > run.approach_s
