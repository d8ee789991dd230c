"""The figures draw what they say: joints.png's limits dashed and the design's margined limits
dotted, at the values given, per channel."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")


def _horizontal(ax, style: str) -> list[float]:
    return sorted(float(line.get_ydata()[0]) for line in ax.get_lines() if line.get_linestyle() == style)


def test_joint_trajectories_draw_each_limit_dashed_and_its_margined_bound_dotted(tmp_path):
    import matplotlib.pyplot as plt

    from oed.reports.plots import joint_trajectories

    t = np.linspace(0, 1, 11)
    series = {"dq [rad/s]": np.c_[np.sin(t), np.cos(t)], "sensor z [m]": 0.5 + 0.0 * t[:, None]}
    limits = {"dq [rad/s]": (np.array([-2.0, -3.0]), np.array([2.0, 3.0])),
              "sensor z [m]": (np.array([0.2]), np.array([np.inf]))}
    margined = {"dq [rad/s]": (np.array([-1.8, -2.7]), np.array([1.8, 2.7]))}
    path = tmp_path / "joints.png"
    fig = joint_trajectories(path, t, series, limits, margined)
    try:
        assert path.stat().st_size > 0
        axes = np.array(fig.axes[:4]).reshape(2, 2)
        for j in range(2):
            assert _horizontal(axes[0, j], "--") == [limits["dq [rad/s]"][0][j], limits["dq [rad/s]"][1][j]]
            assert _horizontal(axes[0, j], ":") == [margined["dq [rad/s]"][0][j], margined["dq [rad/s]"][1][j]]
        assert _horizontal(axes[1, 0], "--") == [0.2] and _horizontal(axes[1, 0], ":") == []
        np.testing.assert_array_equal(axes[0, 1].get_lines()[0].get_ydata(), np.cos(t))
    finally:
        plt.close(fig)
