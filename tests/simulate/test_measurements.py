"""The measurement simulator: every injected effect against its closed form, and `oed simulate`.

References are independent of the simulator's code path: Pinocchio for the kinematics and
the rigid wrench, the Fourier series written out by hand for the motion at shifted times,
Rodrigues' formula and a fine-step RK4 written here, and the clean log of the same seed for
the additive effects, the hold and the dropped rows.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pinocchio as pin
import pytest
import yaml

from oed.cli import main
from oed.design.problem import DesignProblem, random_starts
from oed.design.sampling import sample
from oed.errors import SimulationError
from oed.identify.logs import read_log
from oed.reports.output import write_trajectory_csv
from oed.simulate.measurements import (
    Acquisition,
    Effects,
    GroundTruth,
    motion_from_problem,
    parse_effects,
    simulate_measurements,
)
from oed.spec import parse_spec

MASS, COM = 0.9, np.array([0.01, 0.02, 0.04])
INERTIA_COM = np.array([[0.003, 0.0001, 0.0], [0.0001, 0.004, 0.0002], [0.0, 0.0002, 0.002]])
TRUTH = GroundTruth(MASS, COM, INERTIA_COM)
GRAVITY = np.array([0.0, 0.0, -9.81])
RATE, DURATION = 100, 2.0
JOINTS = {"name": "simj", "duration": DURATION, "robot": {}, "object": {"mass": 0.9},
          "excitation": {"kind": "fourier", "harmonics": 2}, "quadrature": {"nodes": 11},
          "output_rate": RATE}
TASK = {"name": "simt", "duration": DURATION, "excitation": {"kind": "segments", "segments": 3},
        "quadrature": {"nodes": 21}, "output_rate": RATE}
CLEAN = Acquisition(force_std=0.0, torque_std=0.0)


@pytest.fixture(scope="module")
def joint_problem():
    problem = DesignProblem(parse_spec(JOINTS, "<test>"))
    return problem, problem.random_start(np.random.default_rng(0))


@pytest.fixture(scope="module")
def task_problem():
    problem = DesignProblem(parse_spec(TASK, "<test>"))
    return problem, problem.random_start(np.random.default_rng(0))


def _simulate(problem_x, effects=None, seed=0, **settings):
    problem, x = problem_x
    form = "pose" if problem.spec.task_space else "joints"
    acquisition = Acquisition(**{"form": form, **settings})
    return simulate_measurements(motion_from_problem(problem, x), TRUTH, np.random.default_rng(seed),
                                 effects, acquisition)


def _fourier_joints(problem, x, t):
    """q, dq, ddq (N, 7) of the 2-harmonic rest-to-rest Fourier series, written out by hand.

    q = c0 + c1 (sin 2wt − 2 sin wt) + c2 ((1 − cos 2wt) − 4 (1 − cos wt)), w = 2π / T.
    """
    C = np.asarray(x).reshape(3, -1, order="F")
    w = 2 * np.pi / DURATION
    t = np.clip(t, 0.0, DURATION)[:, None]
    s1, s2, c1, c2 = np.sin(w * t), np.sin(2 * w * t), np.cos(w * t), np.cos(2 * w * t)
    q = C[0] + C[1] * (s2 - 2 * s1) + C[2] * ((1 - c2) - 4 * (1 - c1))
    dq = C[1] * (2 * w * c2 - 2 * w * c1) + C[2] * (2 * w * s2 - 4 * w * s1)
    ddq = C[1] * (-4 * w**2 * s2 + 2 * w**2 * s1) + C[2] * (4 * w**2 * c2 - 4 * w**2 * c1)
    return q, dq, ddq


def _pinocchio_wrench(problem, q, dq, ddq):
    """Rows (N, 6) of I (a − g) + v ×* I v with pin.Inertia of the truth (about its COM)."""
    model = problem.robot.model
    data, frame = model.createData(), problem.robot.frame_id
    inertia = pin.Inertia(MASS, COM, INERTIA_COM)
    rows = []
    for qk, dqk, ddqk in zip(q, dq, ddq, strict=True):
        pin.forwardKinematics(model, data, qk, dqk, ddqk)
        pin.updateFramePlacements(model, data)
        v = pin.getFrameVelocity(model, data, frame, pin.LOCAL)
        a = pin.getFrameAcceleration(model, data, frame, pin.LOCAL)
        g_local = data.oMf[frame].rotation.T @ GRAVITY
        rows.append((inertia * pin.Motion(a.linear - g_local, a.angular) + v.cross(inertia * v)).vector)
    return np.array(rows)


def _rodrigues(phi):
    angle = np.linalg.norm(phi)
    k = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]]) / angle
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _quaternion_matrix(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


# --- the rigid wrench and each effect against its closed form --------------------------------

def test_clean_joint_log_is_the_pinocchio_wrench(joint_problem):
    log = _simulate(joint_problem, force_std=0.0, torque_std=0.0)
    q, dq, ddq = _fourier_joints(*joint_problem, log.t)
    np.testing.assert_allclose(log.q, q, atol=1e-12)
    np.testing.assert_allclose(log.dq, dq, atol=1e-10)
    np.testing.assert_allclose(log.wrench, _pinocchio_wrench(joint_problem[0], q, dq, ddq), atol=1e-9)
    assert log.metadata.noise_force is None and log.metadata.kinematics == "joints"


def test_bias_and_drift_are_exact_offsets_of_the_clean_log(joint_problem):
    clean = _simulate(joint_problem, seed=5)
    effects = parse_effects(["bias=0.5,-0.3,0.2,0.01,-0.02,0.03", "drift=0.1,0,-0.2,0,0.004,0"])
    log = _simulate(joint_problem, effects, seed=5)
    expected = np.r_[0.5, -0.3, 0.2, 0.01, -0.02, 0.03] + np.outer(log.t - log.t[0],
                                                                    [0.1, 0, -0.2, 0, 0.004, 0])
    np.testing.assert_allclose(log.wrench - clean.wrench, expected, atol=1e-12)
    np.testing.assert_array_equal(log.q, clean.q)
    assert log.metadata == clean.metadata  # the metadata never names the effects


@pytest.mark.parametrize("delay", [0.013, -0.0071])
def test_delay_is_the_wrench_of_t_minus_d(joint_problem, delay):
    log = _simulate(joint_problem, Effects(delay=parse_effects([f"delay={delay}"]).delay),
                    force_std=0.0, torque_std=0.0)
    shifted = _fourier_joints(*joint_problem, log.t - delay)
    np.testing.assert_allclose(log.wrench, _pinocchio_wrench(joint_problem[0], *shifted), atol=1e-9)
    np.testing.assert_allclose(log.q, _fourier_joints(*joint_problem, log.t)[0], atol=1e-12)
    before = log.t < delay  # rows before t = d hold the wrench at rest, of t = 0
    np.testing.assert_array_equal(log.wrench[before], np.repeat(log.wrench[:1], before.sum(), axis=0))


def test_delay_of_whole_rows_shifts_the_task_space_log(task_problem):
    clean = _simulate(task_problem, force_std=0.0, torque_std=0.0)
    log = _simulate(task_problem, parse_effects(["delay=0.03"]), force_std=0.0, torque_std=0.0)
    np.testing.assert_allclose(log.wrench[3:], clean.wrench[:-3], atol=1e-12)
    np.testing.assert_allclose(log.wrench[:3], np.repeat(clean.wrench[:1], 3, axis=0), atol=1e-12)
    np.testing.assert_array_equal(log.quaternion, clean.quaternion)


def test_misalignment_rotates_into_the_real_axes(joint_problem):
    phi = np.array([0.03, -0.05, 0.08])
    clean = _simulate(joint_problem, force_std=0.0, torque_std=0.0)
    log = _simulate(joint_problem, parse_effects(["misalignment=" + ",".join(map(str, phi))]),
                    force_std=0.0, torque_std=0.0)
    R = _rodrigues(phi)
    np.testing.assert_allclose(log.force, clean.force @ R, atol=1e-12)  # rows of Rᵀ f
    np.testing.assert_allclose(log.torque, (R.T @ clean.torque.T).T, atol=1e-12)


def test_scale_multiplies_each_axis(joint_problem):
    gains = np.array([1.05, 0.97, 1.0, 0.9, 1.1, 1.02])
    clean = _simulate(joint_problem, force_std=0.0, torque_std=0.0)
    log = _simulate(joint_problem, parse_effects(["scale=" + ",".join(map(str, gains))]),
                    force_std=0.0, torque_std=0.0)
    np.testing.assert_allclose(log.wrench, clean.wrench * gains, rtol=1e-14, atol=1e-14)


def _rk4_mode(u, t, frequency, zeta, substeps=40):
    """y of z'' + 2ζω z' + ω² z = u, y = ω² z + 2ζω z', u linear between samples, from rest at u[0]."""
    w = 2 * np.pi * frequency
    out = np.empty_like(u)
    for channel in range(u.shape[1]):
        z, dz = u[0, channel] / w**2, 0.0
        out[0, channel] = u[0, channel]
        for k in range(len(t) - 1):
            h = (t[k + 1] - t[k]) / substeps
            for s in range(substeps):
                def f(tau, state, k=k, channel=channel):
                    fraction = tau / (t[k + 1] - t[k])
                    uk = (1 - fraction) * u[k, channel] + fraction * u[k + 1, channel]
                    return np.array([state[1], uk - 2 * zeta * w * state[1] - w**2 * state[0]])
                tau, state = s * h, np.array([z, dz])
                k1 = f(tau, state)
                k2 = f(tau + h / 2, state + h / 2 * k1)
                k3 = f(tau + h / 2, state + h / 2 * k2)
                k4 = f(tau + h, state + h * k3)
                z, dz = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            out[k + 1, channel] = w**2 * z + 2 * zeta * w * dz
    return out


def test_flexible_mode_matches_an_rk4_integration(joint_problem):
    clean = _simulate(joint_problem, force_std=0.0, torque_std=0.0)
    log = _simulate(joint_problem, parse_effects(["flexible=2.5,0.15"]), force_std=0.0, torque_std=0.0)
    expected = _rk4_mode(clean.wrench, clean.t, 2.5, 0.15)
    scale = np.abs(clean.wrench - clean.wrench.mean(axis=0)).max(axis=0)
    np.testing.assert_allclose(log.wrench, expected, atol=1e-6 * scale.max())
    assert (np.abs(log.wrench - clean.wrench).max(axis=0) > 0.01 * scale).all()  # not a no-op
    np.testing.assert_allclose(log.wrench[0], clean.wrench[0], atol=1e-12)  # starts at steady state


# --- the logger: hold, drops, noise, determinism --------------------------------------------

def test_hold_repeats_the_wrench_between_updates(joint_problem):
    plain = _simulate(joint_problem, seed=3)
    held = _simulate(joint_problem, seed=3, hold=3)
    n = len(held.t)
    repeated = np.all(held.wrench[1:] == held.wrench[:-1], axis=1)
    assert repeated.sum() == n - math.ceil(n / 3)
    np.testing.assert_array_equal(held.wrench[::3], plain.wrench[::3])
    np.testing.assert_array_equal(held.q, plain.q)


def test_drop_removes_interior_rows_only(joint_problem):
    plain = _simulate(joint_problem, seed=4, kinematic_std=1e-3)
    dropped = _simulate(joint_problem, seed=4, kinematic_std=1e-3, drop=0.1)
    n = len(plain.t)
    assert len(dropped.t) == n - round(0.1 * n)
    assert dropped.t[0] == plain.t[0] and dropped.t[-1] == plain.t[-1]
    rows = np.searchsorted(plain.t, dropped.t)
    np.testing.assert_array_equal(plain.t[rows], dropped.t)
    for name in ("force", "torque", "q", "dq", "ddq"):
        np.testing.assert_array_equal(getattr(dropped, name), getattr(plain, name)[rows], err_msg=name)


def test_noise_has_the_requested_spread(joint_problem):
    clean = _simulate(joint_problem, force_std=0.0, torque_std=0.0)
    noisy = _simulate(joint_problem, force_std=0.2, torque_std=0.01, kinematic_std=0.002)
    for name, std in (("force", 0.2), ("torque", 0.01), ("q", 0.002)):
        spread = np.std(getattr(noisy, name) - getattr(clean, name))
        assert abs(spread / std - 1) < 0.15, name
    assert noisy.metadata.noise_force == 0.2 and noisy.metadata.noise_torque == 0.01


# --- the pose form --------------------------------------------------------------------------

def test_pose_form_matches_pinocchio_forward_kinematics(joint_problem):
    problem, x = joint_problem
    log = _simulate(joint_problem, form="pose", force_std=0.0, torque_std=0.0)
    joints = sample(problem, x, RATE)
    model, data, frame = problem.robot.model, problem.robot.model.createData(), problem.robot.frame_id
    assert log.metadata.kinematics == "pose"
    for k in range(0, len(log.t), 9):
        q, dq, ddq = joints.q[k], joints.dq[k], joints.ddq[k]
        pin.framesForwardKinematics(model, data, q)
        placement = data.oMf[frame]
        np.testing.assert_allclose(log.position[k], placement.translation, atol=1e-12)
        np.testing.assert_allclose(_quaternion_matrix(log.quaternion[k]), placement.rotation, atol=1e-12)
        pin.forwardKinematics(model, data, q, dq, ddq)
        pin.updateFramePlacements(model, data)
        classical = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL).linear
        np.testing.assert_allclose(log.omega[k], pin.getFrameVelocity(model, data, frame, pin.LOCAL).angular,
                                   atol=1e-10)
        np.testing.assert_allclose(log.acc[k], classical - placement.rotation.T @ GRAVITY, atol=1e-9)
        np.testing.assert_allclose(log.domega[k],
                                   pin.getFrameAcceleration(model, data, frame, pin.LOCAL).angular, atol=1e-9)
    bare = _simulate(joint_problem, form="pose", derivatives=False)
    assert bare.omega is None and bare.acc is None and bare.domega is None


def test_task_space_pose_turns_gravity_with_the_orientation(task_problem):
    log = _simulate(task_problem, force_std=0.0, torque_std=0.0)
    rotations = np.array([_quaternion_matrix(q) for q in log.quaternion])
    np.testing.assert_allclose(log.acc, -np.einsum("kji,j->ki", rotations, GRAVITY), atol=1e-12)
    np.testing.assert_array_equal(log.position, 0.0)
    # f = m (a − g) + m (S(ω̇) + S(ω)²) c
    expected = MASS * (log.acc + np.cross(log.domega, COM) + np.cross(log.omega, np.cross(log.omega, COM)))
    np.testing.assert_allclose(log.force, expected, atol=1e-12)
    with pytest.raises(SimulationError, match="has no joints"):
        _simulate(task_problem, form="joints")


# --- oed simulate ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def sources(tmp_path_factory, joint_problem, task_problem):
    folder = tmp_path_factory.mktemp("sources")
    (folder / "spec.yaml").write_text(yaml.safe_dump(JOINTS))
    for name, (problem, x) in (("joints.csv", joint_problem), ("task.csv", task_problem)):
        write_trajectory_csv(folder / name, sample(problem, x, 200))
    return folder


def _files(folder):
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


def test_cli_from_a_spec(tmp_path, capsys, sources, joint_problem):
    out = tmp_path / "logs" / "run"
    assert main(["simulate", str(sources / "spec.yaml"), "--out", str(out), "--start", "1",
                 "--effect", "bias=1,0,0,0,0,0", "--effect", "delay=0.01"]) == 0
    err = capsys.readouterr().err
    assert "run.csv" in err and "injected effects: delay, bias" in err
    log = read_log(out.with_suffix(".csv"))
    metadata = yaml.safe_load(out.with_suffix(".yaml").read_text())
    assert metadata == {"kinematics": "joints", "robot": "panda", "sensor_frame": "panda_hand_tcp",
                        "gravity": [0.0, 0.0, -9.81], "noise": {"force": 0.05, "torque": 0.005}}
    assert len(log.t) == DURATION * RATE + 1
    problem = joint_problem[0]
    x1 = random_starts(problem, 2, problem.spec.multistart.seed)[1]  # oed design's start 1
    np.testing.assert_allclose(log.q, _fourier_joints(problem, x1, log.t)[0], atol=1e-9)


def test_cli_from_a_trajectory_csv(tmp_path, capsys, sources, joint_problem):
    out = tmp_path / "csvrun"
    delay = 0.0137
    assert main(["simulate", str(sources / "joints.csv"), "--out", str(out), "--noise-force", "0",
                 "--noise-torque", "0", "--mass", "0.9", "--com", "0.01,0.02,0.04",
                 "--inertia", "0.003,0.004,0.002,0.0001,0,0.0002", "--effect", f"delay={delay}"]) == 0
    log = read_log(out)
    assert log.metadata.robot == "panda" and log.metadata.noise_force is None
    assert len(log.t) == DURATION * 200 + 1
    # Between the csv's samples the simulator interpolates; the reference is the series itself.
    shifted = _fourier_joints(*joint_problem, log.t - delay)
    np.testing.assert_allclose(log.wrench, _pinocchio_wrench(joint_problem[0], *shifted), atol=1e-6)
    unshifted = _pinocchio_wrench(joint_problem[0], *_fourier_joints(*joint_problem, log.t))
    assert np.abs(log.wrench - unshifted).max() > 1e-3  # the delay is seen at this tolerance
    # Default object (1 kg, COM 0,0,0.05) at rest at t = 0: |f| = m g and τ = c × f.
    assert main(["simulate", str(sources / "joints.csv"), "--out", str(tmp_path / "default"),
                 "--noise-force", "0", "--noise-torque", "0", "--rate", "50"]) == 0
    rest = read_log(tmp_path / "default")
    assert len(rest.t) == DURATION * 50 + 1
    np.testing.assert_allclose(np.linalg.norm(rest.force[0]), 9.81, rtol=1e-9)
    np.testing.assert_allclose(rest.torque[0], np.cross([0, 0, 0.05], rest.force[0]), atol=1e-9)
    np.testing.assert_allclose(rest.q, _fourier_joints(*joint_problem, rest.t)[0], atol=1e-7)
    task = tmp_path / "task"
    assert main(["simulate", str(sources / "task.csv"), "--out", str(task), "--hold", "2"]) == 0
    assert read_log(task).metadata.kinematics == "pose"


def test_cli_same_seed_same_files(tmp_path, sources):
    args = ["simulate", str(sources / "joints.csv"), "--kinematic-noise", "0.001", "--drop", "0.05",
            "--hold", "2", "--effect", "flexible=3,0.2"]
    for name, seed in (("a", "7"), ("b", "7"), ("c", "8")):
        assert main([*args, "--out", str(tmp_path / name), "--seed", seed]) == 0
    text = {name: (tmp_path / f"{name}.csv").read_bytes() for name in "abc"}
    assert text["a"] == text["b"] != text["c"]
    assert (tmp_path / "a.yaml").read_bytes() == (tmp_path / "b.yaml").read_bytes()


@pytest.mark.parametrize("source, extra, pattern", [
    ("missing.csv", [], r"missing\.csv: no such file"),
    ("desgn", [], r"desgn: no such file or folder; SOURCE is an oed design folder, its trajectory\.csv, "
                  r"a problem spec \.yaml, or one of stop-and-go, static-holds"),
    ("bad.csv", [], r"bad\.csv: header: expected t, q1\.\.q7"),
    ("joints.csv", ["--effect", "wobble=1"], r"--effect: unknown effect 'wobble'; expected one of"),
    ("joints.csv", ["--effect", "bias=1,2,3"], r"--effect: bias: expected 6 finite number"),
    ("joints.csv", ["--effect", "delay"], r"--effect: 'delay': expected NAME=V1"),
    ("joints.csv", ["--noise-force", "-0.1"], r"--noise-force: expected a number ≥ 0, got '-0.1'"),
    ("joints.csv", ["--drop", "1"], r"--drop: expected a fraction in \[0, 1\)"),
    ("joints.csv", ["--hold", "0"], r"--hold: expected an integer ≥ 1"),
    ("joints.csv", ["--inertia", "0.001,0.001"], r"--inertia: expected 3 or 6 comma-separated"),
    ("task.csv", ["--form", "joints"], r"--form joints: .*task\.csv is a task-space trajectory"),
    ("spec.yaml", ["--robot", "panda"], r"--robot: applies to a trajectory\.csv source"),
])
def test_cli_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, sources, source, extra, pattern):
    (sources / "bad.csv").write_text("t,q1,q2\n0,0,0\n0.1,0,0\n")
    out = tmp_path / "out" / "log"
    assert main(["simulate", str(sources / source), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("oed: error: ")
    assert re.search(pattern, err), err
    assert _files(tmp_path / "out") == []


def test_the_accelerometer_has_errors_of_its_own(joint_problem):
    """Per-axis gains and offsets act on the accelerometer alone (reference: the clean pose log, itself
    checked against Pinocchio above); its noise and the logged ω̇'s have the spreads asked for."""
    clean = _simulate(joint_problem, form="pose", force_std=0.0, torque_std=0.0)
    gains, offsets = np.array([1.0, 0.97, 1.12]), np.array([0.2, -0.1, 0.3])
    tilt = np.array([0.02, -0.04, 0.03])
    biased = _simulate(joint_problem, form="pose", force_std=0.0, torque_std=0.0, accelerometer_rotation=tuple(tilt),
                       accelerometer_scale=tuple(gains), accelerometer_bias=tuple(offsets))
    theta = np.linalg.norm(tilt)  # Rodrigues' formula, independent of scipy's Rotation
    K = np.array([[0, -tilt[2], tilt[1]], [tilt[2], 0, -tilt[0]], [-tilt[1], tilt[0], 0]]) / theta
    R = np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K
    np.testing.assert_allclose(biased.acc, gains * (clean.acc @ R) + offsets, atol=1e-12)
    for name in ("force", "torque", "omega", "domega", "position", "quaternion"):
        np.testing.assert_array_equal(getattr(biased, name), getattr(clean, name), err_msg=name)
    noisy = _simulate(joint_problem, form="pose", force_std=0.0, torque_std=0.0, accelerometer_std=0.05,
                      angular_acceleration_std=0.5)
    assert abs(np.std(noisy.acc - clean.acc) / 0.05 - 1) < 0.15
    assert abs(np.std(noisy.domega - clean.domega) / 0.5 - 1) < 0.15
    np.testing.assert_array_equal(noisy.omega, clean.omega)


def test_an_existing_log_is_replaced_only_with_force(tmp_path, capsys, sources):
    """A measured log of the same NAME is never overwritten by accident: one line, exit 2, untouched."""
    out = tmp_path / "lab"
    (tmp_path / "lab.csv").write_text("t,fx\n0,1\n")
    args = ["simulate", str(sources / "joints.csv"), "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "lab.csv already exists; choose another NAME, or --force" in err
    assert (tmp_path / "lab.csv").read_text() == "t,fx\n0,1\n" and not (tmp_path / "lab.yaml").exists()
    assert main([*args, "--force"]) == 0
    assert (tmp_path / "lab.csv").read_text().startswith("t,fx,fy,fz")
