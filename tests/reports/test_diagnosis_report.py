"""report.md: the object table reads each column's own determination (before: the rigid body's
fit; after: the identifiability of the object reported)."""

from __future__ import annotations

import copy

import numpy as np
from support import sinusoid_motion

from oed.identify.diagnose import DiagnoseOptions, diagnose, report_payload
from oed.reports.diagnosis_report import report_markdown
from oed.simulate.measurements import Acquisition, GroundTruth, simulate_measurements


def _mass_row(payload: dict) -> str:
    markdown = report_markdown(payload, "log", ())
    return next(line for line in markdown.splitlines() if line.startswith("| mass [kg]"))


def test_the_object_table_says_which_estimate_is_not_identifiable(empty_robot):
    motion = sinusoid_motion(empty_robot, seed=0, duration=6.0, rate=200.0)
    truth = GroundTruth(1.2, (0.03, -0.02, 0.07), (4e-3, 7e-3, 9e-3))
    log = simulate_measurements(motion, truth, np.random.default_rng(0), None, Acquisition())
    payload = report_payload(diagnose(log, DiagnoseOptions(candidates=())))
    before = payload["before"]
    assert payload["identifiable"]["mass"] and before["determined"]["mass"]
    assert _mass_row(payload).count(" ± ") == 2  # both columns: value ± σ
    # the effects found take the mass away (a common gain is a gauge of it), the rigid body keeps it
    gauged = copy.deepcopy(payload)
    gauged["identifiable"]["mass"] = False
    row = _mass_row(gauged)
    assert f"{before['mass']:.4g} ± " in row and row.endswith("| not identifiable with the effects found |")
    # neither sees it
    gauged["before"]["determined"]["mass"] = False
    assert _mass_row(gauged).count("not identifiable from this motion") == 2
