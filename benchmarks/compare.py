"""Benchmark of `oed compare`: the seed's full protocol (50 random vs 50 optimal, 10 s).

Prints, per spec, the Fig. 1 numbers of the optimal movements beside those of the random
ones (the baseline) as ratios, and the campaign's wall time; then the EKF replay time of
10 s at 1 kHz beside a plain numpy EKF loop doing the same updates.

    python benchmarks/compare.py [--count 50] [--jobs 0] [SPEC ...]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from oed.identify.ekf import Ekf, output_model
from oed.simulate.compare import run_campaign, summary
from oed.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent


def numpy_ekf(signals, wrench, theta, P, mass, force_std):
    """The baseline: the same sequential scalar Joseph updates of the COM filter, in numpy."""
    r = force_std**2
    identity = np.eye(3)
    for u, w in zip(signals, wrench, strict=True):
        omega, domega, specific_force = u[:3], u[3:6], u[6:]
        S, D = (np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) for v in (omega, domega))
        H_all = mass * (D + S @ S)
        for j in range(3):
            H = H_all[j]
            PH = P @ H
            gain = PH / (H @ PH + r)
            theta = theta + gain * (w[j] - mass * specific_force[j] - H @ theta)
            A = identity - np.outer(gain, H)
            P = A @ P @ A.T + r * np.outer(gain, gain)
    return theta, P


def replay_timing() -> None:
    rng = np.random.default_rng(0)
    n = 10001
    t = np.arange(n) / 1000.0
    signals, wrench = rng.normal(size=(n, 9)), rng.normal(size=(n, 6))
    ekf = Ekf(output_model("com", 1.0, [0, 0, 0.05], 0.5, 0.02))
    ekf.run(t, signals, wrench, np.zeros(3), np.eye(3))  # builds the replay of this length once
    started = time.perf_counter()
    run = ekf.run(t, signals, wrench, np.zeros(3), np.eye(3))
    ours = time.perf_counter() - started
    started = time.perf_counter()
    theta, _ = numpy_ekf(signals, wrench, np.zeros(3), np.eye(3), 1.0, 0.5)
    baseline = time.perf_counter() - started
    assert np.allclose(theta, run.theta[-1], rtol=1e-8, atol=1e-10)
    print(f"\nEKF replay, 10 s at 1 kHz (com): CasADi mapaccum {ours:.3f} s | numpy loop {baseline:.3f} s "
          f"| ratio {baseline / ours:.1f}×")


def run(spec_path: Path, count: int, jobs: int) -> None:
    spec = load_spec(spec_path)
    started = time.perf_counter()
    result = run_campaign(spec, count, 0.005, jobs=jobs)
    wall = time.perf_counter() - started
    s = summary(result)
    horizon = spec.duration

    def median_time(name):
        """summary.json's median (a movement that never stays under counts as never: +∞)."""
        never = sum(v is None for v in s[name]["convergence_time_s"])
        return s[name]["median"]["convergence_time_s"], never

    def shown(value):
        return "never" if value is None else f"{value:.3g} s"

    print(f"\n== {spec.name}: {count} random vs {count} optimal, {spec.duration:g} s, wall {wall:.1f} s ==")
    for key, label in (("lambda_min", "λ_min(G)"), ("lambda_max_P_final", "λ_max(P(T))")):
        r, o = np.median(s["random"][key]), np.median(s["optimal"][key])
        print(f"{label:22s} median random {r:10.4g} | optimal {o:10.4g} | ratio {o / r:8.2f}")
    errors = {name: np.array(s[name]["error_final"]) for name in ("random", "optimal")}
    for axis, label in enumerate("xyz"):
        r, o = np.median(errors["random"][:, axis]), np.median(errors["optimal"][:, axis])
        print(f"final error {label} [m]      median random {r:10.4g} | optimal {o:10.4g} "
              f"| ratio {r / o:8.2f}")
    (tr, nr), (to, no) = median_time("random"), median_time("optimal")
    ratio = "–" if tr is None or to is None else f"{tr / to:.2f}"
    bound = f" (≥ {horizon / to:.2f}: random's median is beyond {horizon:g} s)" if tr is None and to else ""
    print(f"time to stay < 5 mm median random {shown(tr)} | optimal {shown(to)} | ratio {ratio}{bound} "
          f"(never within {horizon:g} s: random {nr}, optimal {no}; counted as never)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("specs", nargs="*", type=Path,
                        default=[ROOT / "problems" / "paper_com.yaml", ROOT / "problems" / "panda_com.yaml"])
    parser.add_argument("--count", type=int, default=50)
    parser.add_argument("--jobs", type=int, default=0)
    args = parser.parse_args()
    replay_timing()
    for spec in args.specs:
        run(spec, args.count, args.jobs)


if __name__ == "__main__":
    main()
