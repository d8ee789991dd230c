"""Benchmark of `oed diagnose`: injected effects found, object errors before/after, run time.

For each injected effect (none, bias, drift, delay, misalignment, scale, flexible, bias + delay)
it simulates a 20 s log at 1 kHz (joint form, `oed.simulate.measurements.simulate_measurements`) of a known
object on the Panda, runs `oed.identify.diagnose.diagnose` on it and prints, in one run: the effects
found, their estimated sizes against the injected ones, the mass, COM and inertia errors and
the hold-out residual RMS before (rigid body alone) and after (with the effects found), and
the run time. Baselines beside the figures, as ratios: the COM error after against that of
the same log without the effect (same motion, same noise draw; target: within 2×), and the
run time against the target (< 30 s, aim 10 s, on 2 cores). Then the real logs of
../shared/data/real (when present): what the loop finds there.

    python benchmarks/diagnose.py [--quick] [--real DIR]
"""

from __future__ import annotations

import os

# As oed/__init__.py does (set here too, before numpy loads): BLAS threads cost more than
# they save on the loop's small dense blocks on this 2-core machine.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import datetime  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _machine import machine, version  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from oed.design.problem import DesignProblem
from oed.errors import OedError
from oed.identify.diagnose import diagnose, report_payload
from oed.identify.logs import read_log
from oed.model.trajectory import SampledTrajectory
from oed.simulate.measurements import (
    Acquisition,
    Effects,
    GroundTruth,
    Motion,
    parse_effects,
    simulate_measurements,
    uniform_times,
)
from oed.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
DURATION_S = 20.0
SEED = 7

# The true object: off-axis principal axes, so every inertia entry matters.
TRUE_INERTIA = (Rotation.from_rotvec([0.3, -0.2, 0.4]).as_matrix() @ np.diag([4e-3, 7e-3, 9e-3])
                @ Rotation.from_rotvec([0.3, -0.2, 0.4]).as_matrix().T)
TRUTH = GroundTruth(mass=1.2, com=(0.03, -0.02, 0.07), inertia=TRUE_INERTIA)
NOISE = Acquisition(form="joints", force_std=0.05, torque_std=0.005)

# name → the effects injected, in `oed simulate --effect` syntax (SI units).
EFFECT_TEXT = {
    "bias": "bias=0.5,-0.3,0.2,0.02,-0.01,0.015",
    "drift": "drift=0.02,-0.01,0.015,1e-3,5e-4,-1e-3",
    "delay": "delay=0.008",
    "misalignment": "misalignment=0.02,-0.015,0.03",
    "scale": "scale=1.03,0.98,1.02,1.0,1.04,0.97",
    "flexible": "flexible=4,0.05",
}
ROWS = {"none": (), **{name: (name,) for name in EFFECT_TEXT}, "bias + delay": ("bias", "delay")}


def excitation_motion(problem: DesignProblem, duration: float, seed: int) -> tuple[Motion, str]:
    """Seeded sinusoids per joint about home: q = home + A sin(2π f t + φ).

    Why not the DesignProblem's own trajectory: its ``random_start`` barely moves (the largest
    amplitude of a random Fourier direction that keeps every limit: joints swing by 0.06–0.2 rad
    at < 0.05 rad/s over 20 s, too little to show a delay, a mode or a misalignment), and the
    COM-optimal design of the 20 s spec takes ~17 s per Ipopt start on this machine, moves only
    the force-relevant directions and has no energy above its 5th harmonic (0.25 Hz). Seven
    sinusoids of 0.3–0.6 rad at 0.15–0.6 Hz excite forces and torques about every axis, reach
    nearer the 4 Hz mode, and cost nothing. Each joint's amplitude is lowered where needed so
    that position, velocity and acceleration keep the spec's margined limits (the simulator
    does not check limits; this keeps the motion one the arm could make).
    """
    spec, robot = problem.spec, problem.robot
    limits, margin = robot.limits, spec.limits.margin
    rng = np.random.default_rng(seed)
    n = robot.nq
    home = np.asarray(problem.home, dtype=float)
    amplitude = rng.uniform(0.3, 0.6, n)
    frequency = rng.uniform(0.15, 0.6, n)
    phase = rng.uniform(0.0, 2 * np.pi, n)
    w = 2 * np.pi * frequency
    span = limits.upper - limits.lower
    room = np.minimum(limits.upper - margin / 2 * span - home, home - (limits.lower + margin / 2 * span))
    amplitude = np.minimum.reduce([amplitude, room, (1 - margin) * limits.velocity / w,
                                   (1 - margin) * limits.acceleration / w**2])

    def evaluate(t: np.ndarray) -> SampledTrajectory:
        arg = np.outer(t, w) + phase
        return SampledTrajectory(t=t, q=home + amplitude * np.sin(arg), dq=amplitude * w * np.cos(arg),
                                 ddq=-amplitude * w**2 * np.sin(arg))

    motion = Motion(evaluate=evaluate, start=0.0, end=duration,
                    times=uniform_times(0.0, duration, spec.output_rate), joint_space=True, robot=robot,
                    robot_name=spec.robot.model, gravity=tuple(spec.gravity))
    text = (f"q = home + A sin(2π f t + φ), seed {seed}: A = {np.round(amplitude, 2).tolist()} rad, "
            f"f = {np.round(frequency, 2).tolist()} Hz; peak speed / limit ≤ "
            f"{(amplitude * w / limits.velocity).max():.2f}, peak acceleration / limit ≤ "
            f"{(amplitude * w**2 / limits.acceleration).max():.2f}")
    return motion, text


def gravity_baseline(log, holdout: float = 0.2) -> dict:
    """The simplest model a person fits first: rigid body + constant bias, gravity from the
    orientation alone (linear acceleration and the inertial terms neglected), plain least squares
    on the rows of the first 80 % of the duration (torque rows ×10, N against N·m), scored on the
    rest. Held-out RMS over the axes: {"force": N, "torque": N·m, "mass": kg}."""
    from oed.identify.static import rest_specific_force

    g = rest_specific_force(log)  # −g_s, sensor frame
    n = len(log.t)
    A = np.zeros((n, 6, 10))
    A[:, :3, 0] = g
    skew = np.zeros((n, 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -g[:, 2], g[:, 1], -g[:, 0]
    skew -= np.transpose(skew, (0, 2, 1))
    A[:, 3:, 1:4] = -skew  # τ = m c × (a − g) = −S(a − g) m c
    A[:, :, 4:] = np.eye(6)
    weight = np.r_[np.ones(3), np.full(3, 10.0)]
    fit_rows = log.t < log.t[0] + (1 - holdout) * (log.t[-1] - log.t[0])
    theta = np.linalg.lstsq((A[fit_rows] * weight[None, :, None]).reshape(-1, 10),
                            (log.wrench[fit_rows] * weight).reshape(-1), rcond=None)[0]
    r = log.wrench[~fit_rows] - A[~fit_rows] @ theta
    return {"force": float(np.sqrt(np.mean(r[:, :3] ** 2))), "torque": float(np.sqrt(np.mean(r[:, 3:] ** 2))),
            "mass": float(theta[0])}


def inertia_matrix(estimate: dict) -> np.ndarray:
    return np.asarray(estimate["inertia"], dtype=float)


def errors(estimate: dict) -> tuple[float, float, float]:
    """(mass error g, COM error mm (norm), inertia error: ‖I − I_true‖_F / ‖I_true‖_F, about the COM)."""
    mass = abs(estimate["mass"] - TRUTH.mass) * 1e3
    com = float(np.linalg.norm(np.asarray(estimate["com"]) - np.asarray(TRUTH.com))) * 1e3
    true_inertia = np.asarray(TRUTH.inertia)
    inertia = float(np.linalg.norm(inertia_matrix(estimate) - true_inertia) / np.linalg.norm(true_inertia))
    return mass, com, inertia


def vector(values, digits: int = 4) -> str:
    values = np.atleast_1d(np.asarray(values, dtype=float))
    text = ", ".join(f"{v:.{digits}g}" for v in values)
    return text if values.size == 1 else f"({text})"


def effect_comparison(name: str, found: dict | None, true) -> list[tuple[str, str, str, str]]:
    """Rows (parameter, estimated, true, error) of one injected effect."""
    if name == "bias":
        pairs = [("force N", true.force), ("torque N·m", true.torque)]
        keys = ["force", "torque"]
    elif name == "drift":
        pairs = [("force_rate N/s", true.force_rate), ("torque_rate N·m/s", true.torque_rate)]
        keys = ["force_rate", "torque_rate"]
    elif name == "delay":
        pairs, keys = [("delay ms", [true.delay_s * 1e3])], ["delay_s"]
    elif name == "misalignment":
        pairs, keys = [("rotation vector rad", true.rotation_vector)], ["rotation_vector"]
    elif name == "scale":
        pairs = [("gains / mean, force", None), ("gains / mean, torque", None)]
        keys = ["force", "torque"]
    else:
        pairs = [("frequency Hz", [true.frequency_hz]), ("damping ratio", [true.damping_ratio])]
        keys = ["frequency_hz", "damping_ratio"]
    if name == "scale":  # only the gains relative to their mean are identifiable without a known mass
        true_gains = np.r_[true.force, true.torque]
        true_relative = true_gains / true_gains.mean()
        pairs = [(pairs[0][0], true_relative[:3]), (pairs[1][0], true_relative[3:])]
        if found is not None:
            gains = np.r_[found["force"], found["torque"]]
            found = {"force": (gains / gains.mean())[:3], "torque": (gains / gains.mean())[3:]}
    out = []
    for (label, true_values), key in zip(pairs, keys, strict=True):
        true_values = np.atleast_1d(np.asarray(true_values, dtype=float))
        if found is None:
            out.append((label, "not found", vector(true_values), "—"))
            continue
        estimated = np.atleast_1d(np.asarray(found[key], dtype=float))
        if name == "delay":
            estimated = estimated * 1e3
        if name == "scale":
            error = f"max {np.abs(estimated - true_values).max():.2g} abs"
        else:
            error = f"{np.linalg.norm(estimated - true_values) / np.linalg.norm(true_values):.1%} rel"
        out.append((label, vector(estimated), vector(true_values), error))
    return out


def table(header: list[str], rows: list[list[str]]) -> None:
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join(" --- " for _ in header) + "|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


def synthetic(duration: float) -> bool:
    spec = load_spec(ROOT / "problems" / "panda_com.yaml")
    spec = dataclasses.replace(spec, duration=duration)
    problem = DesignProblem(spec)
    motion, description = excitation_motion(problem, duration, SEED)
    effects_all = parse_effects(EFFECT_TEXT.values())
    print(f"\n## Injected effects: {duration:g} s at {spec.output_rate:g} Hz, joint form, panda_com robot")
    print(f"\nMotion: {description}.")
    print(f"True object: mass {TRUTH.mass} kg, COM {TRUTH.com} m, inertia about the COM "
          f"diag(4e-3, 7e-3, 9e-3) kg·m² rotated by the rotation vector (0.3, −0.2, 0.4) rad; "
          f"noise {NOISE.force_std} N, {NOISE.torque_std} N·m per axis; same seed (same noise draw) "
          "in every row. Effects injected: " + "; ".join(EFFECT_TEXT.values()) + ".")
    print("Errors: mass |Δm|; COM ‖Δc‖; inertia ‖ΔI_c‖_F / ‖I_c‖_F (about the COM). "
          "COM ‖1σ‖: norm of the reported standard deviations of the COM after. "
          "Residual RMS on the held-out last 20 %. Scale: without a known mass only the gains "
          "relative to their mean are identifiable (a gain common to all six axes is a heavier "
          "object), so the estimate / its mean is compared with true / mean(true); the mass "
          "takes the force gains' common part, so it is expected off by their geometric mean − 1 = "
          f"{np.exp(np.mean(np.log(effects_all.scale.force))) - 1:.2%}.\n")
    results = {}
    for label, names in ROWS.items():
        effects = Effects(**{n: getattr(effects_all, n) for n in names})
        log = simulate_measurements(motion, TRUTH, np.random.default_rng(SEED), effects, NOISE)
        started = time.perf_counter()
        d = diagnose(log)
        seconds = time.perf_counter() - started
        results[label] = (names, report_payload(d), seconds, gravity_baseline(log))
    clean_com = errors(results["none"][1]["after"])[1]
    rows, effect_rows, right, times = [], [], True, []
    for label, (names, payload, seconds, baseline) in results.items():
        found = [e["name"] for e in payload["effects"]]
        right &= set(found) == set(names)
        (mb, cb, ib), (ma, ca, ia) = errors(payload["before"]), errors(payload["after"])
        hb, ha = payload["before"]["residual_rms_holdout"], payload["after"]["residual_rms_holdout"]
        ratio = ca / clean_com
        times.append(seconds)
        rows.append([label, ", ".join(found) or "none", "yes" if payload["unexplained"] else "no",
                     f"{mb:.3g} → {ma:.3g}", f"{cb:.3g} → {ca:.3g}",
                     f"{np.linalg.norm(payload['after']['std']['com']) * 1e3:.2g}",
                     f"{ib:.3g} → {ia:.3g}", f"{hb['force']:.4g} → {ha['force']:.4g}",
                     f"{hb['torque']:.3g} → {ha['torque']:.3g}",
                     f"{baseline['force']:.4g}", f"{ha['force'] / baseline['force']:.2f}", f"{seconds:.1f}",
                     f"{ratio:.2f}×", "yes" if ratio <= 2 else "no",
                     f"{seconds / 30:.2f} / {seconds / 10:.2f}"])
        by_name = {e["name"]: e["parameters"] for e in payload["effects"]}
        for name in names:
            for parameter, estimated, true, error in effect_comparison(name, by_name.get(name),
                                                                       getattr(effects_all, name)):
                effect_rows.append([label, name, parameter, estimated, true, error])
        for name in found:
            if name not in names:
                parameters = "; ".join(f"{k} {vector(v)}" for k, v in by_name[name].items())
                effect_rows.append([label, f"{name} (not injected)", parameters, "", "—", ""])
    table(["injected", "found", "unexplained after", "mass err g before → after", "COM err mm before → after",
           "COM ‖1σ‖ after mm", "inertia err before → after", "hold-out RMS force N before → after",
           "hold-out RMS torque N·m before → after", "gravity baseline hold-out force N",
           "loop / baseline", "diagnose s",
           "COM err after / clean log's", "within 2×", "time / 30 s target, / 10 s aim"], rows)
    print(f"\nClean log's COM error after: {clean_com:.3g} mm (the baseline of the ratio column). "
          f"Time: median {np.median(times):.1f} s, max {max(times):.1f} s; target < 30 s (aim 10 s) on "
          f"2 cores: max / 30 s = {max(times) / 30:.2f}, median / 10 s = {np.median(times) / 10:.2f}.")
    clean_sigma = np.linalg.norm(results["none"][1]["after"]["std"]["com"]) * 1e3
    for label, (names, payload, _, _) in results.items():
        after = payload["after"]
        _, com_error, _ = errors(after)
        sigma = np.linalg.norm(after["std"]["com"]) * 1e3
        if com_error > 2 * clean_com:
            print(f"{label}: COM error after {com_error:.3g} mm = {com_error / sigma:.2f} × its own reported "
                  f"‖1σ‖ ({sigma:.2g} mm; the clean log's ‖1σ‖ is {clean_sigma:.2g} mm).")
        if "scale" in names:
            mass_error, mass_std = after["mass"] - TRUTH.mass, after["std"]["mass"]
            spread = "unbounded" if mass_std is None else f"{mass_std * 1e3:.2g} g"
            print(f"{label}: mass after off by {mass_error * 1e3:+.3g} g ({mass_error / TRUTH.mass:+.2%}); "
                  f"reported σ {spread}, identifiable.mass = {payload['identifiable']['mass']} "
                  "(a gain common to all axes is the object's scale).")
    print(f"Right effect in every row: {'yes' if right else 'no'}.\n")
    table(["injected", "effect", "parameter", "estimated", "true", "error"], effect_rows)
    return right


#: Nadeau, Giamou and Kelly's (ICRA 2023) noise levels: linear accel. m/s², angular accel. rad/s²,
#: force N, torque N·m.
NOISE_LEVELS = {"none": (0.0, 0.0, 0.0, 0.0), "low": (0.025, 0.25, 0.05, 0.0025),
                "moderate": (0.05, 0.5, 0.1, 0.005), "high": (0.1, 1.0, 0.2, 0.01)}
#: name → (mass kg, box size a m, COM m): uniform boxes held off their centre.
BOXES = {"long box": (1.0, (0.32, 0.09, 0.04), (0.07, 0.0, 0.05)),
         "cube": (2.0, (0.12, 0.12, 0.12), (0.0, 0.02, 0.08)),
         "plate": (0.6, (0.25, 0.2, 0.02), (0.03, -0.02, 0.04)),
         "rod": (0.4, (0.03, 0.03, 0.3), (0.01, 0.0, 0.15))}


def _origin_inertia(mass, com, inertia_c) -> np.ndarray:
    c = np.asarray(com, dtype=float)
    return np.asarray(inertia_c, dtype=float) + mass * (c @ c * np.eye(3) - np.outer(c, c))


def stop_and_go(seeds: int = 3) -> None:
    """(b) The stop-and-go benchmark's form: 10 s at 100 Hz, four moves at rest at their ends, pose
    form (noise-free pose; noisy accelerometer, logged angular acceleration and wrench), the
    paper's four noise levels and metrics: mass %; COM % = mean_i 100 |Δc_i| / a_i; inertia % =
    mean over the 6 entries of the inertia about the sensor origin of
    100 |ΔJ_ij| / |(m/12)(δ_ij |a|² − a_i a_j)|. Means over the objects the report calls
    identifiable (inertia) and over ``seeds`` motions; 3σ coverage over mass, COM and inertia entries.
    Beside the inertia %, the same metric predicted by the loop's own standard errors, E|ΔJ_ij| =
    √(2/π) σ_ij of the unconstrained estimate (a Cramér–Rao-type figure for each log's information;
    the physically consistent projection can only lower the error below it)."""
    from oed.model.robot import RobotModel, load_model
    from oed.simulate.motion import stop_and_go_motion

    robot = RobotModel(load_model("panda"))
    print("\n## Stop-and-go (Nadeau, Giamou and Kelly, ICRA 2023, form): 10 s at 100 Hz, pose form, "
          f"{len(BOXES)} boxes × {seeds} motions, without and with the box prior (the true box, "
          "sensor frame)")
    print("\nPublished means at moderate noise (their objects): least squares far above 100 %, GEO 51.6 %, "
          "HPS 11.4 % (inertia). Sources: the loop's choice.\n")
    import dataclasses

    from oed.identify.diagnose import DiagnoseOptions, _consistent
    from oed.spec.shapes import Shape

    rows = []
    for level, (sa, sw, sf, st) in NOISE_LEVELS.items():
        stats = {"none": _Stats(), "box": _Stats()}
        chosen = {}
        for mass, size, com in BOXES.values():
            a = np.asarray(size)
            inertia_c = mass / 12 * np.diag([a[1]**2 + a[2]**2, a[0]**2 + a[2]**2, a[0]**2 + a[1]**2])
            truth = GroundTruth(mass, com, inertia_c)
            shape = Shape("box", tuple(size), tuple(com))  # a uniform box: its centre is the COM
            for seed in range(seeds):
                log = simulate_measurements(stop_and_go_motion(robot, seed=seed), truth,
                                            np.random.default_rng(100 + seed), Effects(),
                                            Acquisition(form="pose", force_std=sf, torque_std=st,
                                                        accelerometer_std=sa, angular_acceleration_std=sw))
                d = diagnose(log, DiagnoseOptions(shape=shape))
                boxed = report_payload(d)
                free = report_payload(dataclasses.replace(
                    d, options=dataclasses.replace(d.options, shape=None),
                    after_pi=_consistent(d.after, None), final_pi=_consistent(d.final, None)))
                key = free["kinematics_selection"]["chosen"]
                chosen[key] = chosen.get(key, 0) + 1
                stats["none"].add(free, truth, a, always=False, fit=d.final)
                stats["box"].add(boxed, truth, a, always=True)
        n, b = stats["none"], stats["box"]
        rows.append([level, f"{np.mean(n.mass):.3g}", f"{np.mean(n.com):.3g}",
                     f"{np.mean(n.inertia):.3g}" if n.inertia else "—",
                     f"{np.mean(n.predicted):.3g}" if n.predicted else "—", f"{n.identified}/{n.count}",
                     f"{n.coverage():.1%}", f"{np.mean(b.mass):.3g}", f"{np.mean(b.com):.3g}",
                     f"{np.mean(b.inertia):.3g}", f"{b.coverage():.1%}",
                     f"{np.mean(n.inertia_all):.3g}",
                     f"{np.mean(n.predicted_all):.3g} ({len(n.predicted_all)})" if n.predicted_all else "—",
                     "; ".join(f"{k} ×{v}" for k, v in sorted(chosen.items(), key=lambda kv: -kv[1]))])
    table(["noise", "mass %", "COM %", "inertia % (identifiable)", "predicted by σ", "inertia identifiable",
           "|error| ≤ 3σ", "box prior: mass %", "COM %", "inertia % (every object)", "|error| ≤ 3σ",
           "no prior, every object: inertia %", "predicted by σ (logs that see it)", "sources chosen"], rows)


class _Stats:
    """The paper's metrics over logs: mass %, COM %, inertia % (about the sensor origin), 3σ coverage."""

    def __init__(self) -> None:
        self.mass, self.com, self.inertia, self.predicted = [], [], [], []
        self.inertia_all, self.predicted_all = [], []  # every object, identifiable or not
        self.covered = self.total = self.identified = self.count = 0

    def add(self, payload: dict, truth, a: np.ndarray, always: bool, fit=None) -> None:
        after, std = payload["after"], payload["after"]["std"]
        mass, com, inertia_c = truth.mass, np.asarray(truth.com), np.asarray(truth.inertia)
        self.count += 1
        self.mass.append(100 * abs(after["mass"] - mass) / mass)
        self.com.append(np.mean(100 * np.abs(np.subtract(after["com"], com)) / a))
        J, J_true = _origin_inertia(after["mass"], after["com"], after["inertia"]), \
            _origin_inertia(mass, com, inertia_c)
        reference = np.abs(mass / 12 * (np.eye(3) * (a @ a) - np.outer(a, a)))
        upper = np.triu_indices(3)
        error = np.mean(100 * np.abs(J - J_true)[upper] / reference[upper])
        predicted = None
        if fit is not None and not fit.pi_null[4:].any():  # π[4:10]: the inertia about the origin
            entry_std = np.sqrt(np.maximum(np.diag(fit.pi_covariance)[4:], 0.0))
            scale = np.array([reference[i, j] for i, j in [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)]])
            predicted = float(np.mean(100 * np.sqrt(2 / np.pi) * entry_std / scale))
        self.inertia_all.append(error)
        if predicted is not None:
            self.predicted_all.append(predicted)
        if always or payload["identifiable"]["inertia"]:
            self.identified += 1
            self.inertia.append(error)
            if predicted is not None:
                self.predicted.append(predicted)
        values = np.r_[after["mass"] - mass, np.subtract(after["com"], com),
                       (np.asarray(after["inertia"]) - inertia_c)[np.triu_indices(3)]]
        sigmas = np.r_[std["mass"] if std["mass"] is not None else np.nan,
                       [np.nan if v is None else v for v in std["com"]],
                       [np.nan if v is None else v for v in np.asarray(std["inertia"],
                                                                       dtype=object)[np.triu_indices(3)]]]
        known = np.isfinite(sigmas.astype(float))
        self.covered += int(np.sum(np.abs(values[known]) <= 3 * sigmas[known].astype(float) + 1e-12))
        self.total += int(known.sum())

    def coverage(self) -> float:
        return self.covered / max(self.total, 1)


def real(directory: Path) -> None:
    print(f"\n## Real logs ({directory})")
    for name in ("ati_axia80_holds.csv", "panda_optoforce.csv"):
        path = directory / name
        if not path.exists():
            print(f"\n{name}: not found, skipped.")
            continue
        try:
            log = read_log(path)
            started = time.perf_counter()
            d = diagnose(log)
            seconds = time.perf_counter() - started
        except OedError as exc:  # a library failure on a real log is a result too: print it, go on
            print(f"\n### {name}: failed: {exc}")
            continue
        payload = report_payload(d)
        baseline = gravity_baseline(log)
        info = payload["log"]
        print(f"\n### {name}: {info['samples']} samples, {info['rate_hz']:g} Hz, {info['duration_s']:.1f} s; "
              f"diagnose {seconds:.1f} s")
        print()
        if payload["effects"]:
            for effect in payload["effects"]:
                parameters = "; ".join(f"{k} {vector(v)}" for k, v in effect["parameters"].items())
                print(f"- effect {effect['name']}: {parameters} (p = {effect['evidence']['p_value']:.2g}, "
                      f"held-out loss −{effect['evidence']['heldout_loss_reduction']:.1%})")
        else:
            print("- effects: none")
        identifiable = payload["identifiable"]
        print(f"- unexplained: {payload['unexplained']}; identifiable: "
              + ", ".join(f"{k} {'yes' if identifiable[k] else 'no'} (σ/scale "
                          + ("unbounded" if identifiable["relative_std"][k] is None
                             else f"{identifiable['relative_std'][k]:.2g}") + ")"
                          for k in ("mass", "com", "inertia")))
        for label in ("before", "after"):
            e = payload[label]
            seen = e.get("determined", {})
            mass = f"{e['mass']:.4g} kg" if seen.get("mass", True) else "not determined"
            com = f"{vector(np.asarray(e['com']) * 1e3, 3)} mm" if seen.get("com", True) else "not determined"
            print(f"- {label}: mass {mass}, COM {com}; "
                  f"residual RMS in-sample {e['residual_rms']['force']:.4g} N, "
                  f"{e['residual_rms']['torque']:.4g} N·m; "
                  f"hold-out {e['residual_rms_holdout']['force']:.4g} N, "
                  f"{e['residual_rms_holdout']['torque']:.4g} N·m")
        selection = payload.get("kinematics_selection") or {}
        print(f"- kinematics: {selection.get('chosen', payload['kinematics'])} (held-out loss "
              f"{selection.get('heldout_loss_reduction_vs_baseline', 0.0):.1%} below the gravity-only's)")
        print(f"- gravity-only baseline (rigid body + bias, plain LS): mass {baseline['mass']:.4g} kg, "
              f"hold-out {baseline['force']:.4g} N, {baseline['torque']:.4g} N·m; loop / baseline "
              f"{payload['after']['residual_rms_holdout']['force'] / baseline['force']:.2f} (force)")



def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="10 s logs instead of 20 s; no real logs")
    parser.add_argument("--real", type=Path, default=ROOT.parent / "shared" / "data" / "real",
                        help="folder of the real logs (default: ../shared/data/real)")
    args = parser.parse_args()
    print(f"# oed diagnose benchmark, {datetime.datetime.now().isoformat(timespec='minutes')}, "
          f"{machine()}, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}, {version()}")
    synthetic(DURATION_S / 2 if args.quick else DURATION_S)
    stop_and_go(seeds=1 if args.quick else 3)
    if not args.quick:
        real(args.real)


if __name__ == "__main__":
    main()
