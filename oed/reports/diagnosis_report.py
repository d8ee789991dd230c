"""Files of ``oed diagnose``: ``report.json`` (the contract), ``report.md`` and its figures.

All or nothing: the files are written into a temporary folder and moved in whole.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy import signal as sps

from oed.identify.diagnose import (
    Diagnosis,
    finite_payload,
    prediction_with,
    report_payload,
    residual_autocorrelation,
)
from oed.reports.output import _plain, write_atomically, write_json

FIGURES = ("residual.png", "spectrum.png", "autocorrelation.png")


def _fmt(value, spec: str) -> str:
    """``value`` formatted with ``spec``, or "n/a" where the payload holds null (a non-finite number,
    :func:`~oed.identify.payload.finite_payload`)."""
    return "n/a" if value is None else format(value, spec)


def write_diagnosis(out_dir: Path, diagnosis: Diagnosis, payload: dict | None = None,
                    plots: bool = True, log_name: str = "log", robot_files=None) -> dict:
    """Write report.json, report.md and (with ``plots``) the figures into out_dir; returns the payload.

    ``robot_files`` (:class:`~oed.reports.robot_files.RobotFiles`): also franka_load.json and object.urdf."""
    from oed.reports import plots as figures

    payload = finite_payload(report_payload(diagnosis) if payload is None else payload)
    # checked before anything is written: a payload JSON cannot hold fails here, not half-way
    json.dumps(payload, allow_nan=False, default=_plain)
    d = diagnosis
    residual_before = d.before.residual(d.problem)
    residual_after = d.problem.wrench - prediction_with(d, d.after, d.after_pi)  # as the numbers
    writers: dict = {"report.json": lambda path: write_json(path, payload)}
    figures_written = (FIGURES[:1] if d.static else FIGURES) if plots else ()
    if plots:
        held_out = d.motion.t[d.holdout_rows]
        holdout_start = float(held_out[0] if len(held_out) else d.motion.t[-1])
        writers["residual.png"] = lambda path: figures.diagnosis_residuals(
            path, d.motion.t, residual_before, residual_after, holdout_start)

        def spectrum(path):
            rows = d.fit_rows
            # both whitened by the final σ, so that the two curves share one scale
            f, before = sps.welch(residual_before[rows] / d.after.sigma, fs=d.motion.rate, axis=0,
                                  nperseg=min(4096, int(rows.sum())))
            _, after = sps.welch(residual_after[rows] / d.after.sigma, fs=d.motion.rate, axis=0,
                                 nperseg=min(4096, int(rows.sum())))
            figures.diagnosis_spectrum(path, f, before.sum(axis=1), after.sum(axis=1),
                                       d.whiteness_after.motion_hz)
        if not d.static:  # rows far apart in time have no spectrum
            writers["spectrum.png"] = spectrum

        def autocorrelation(path):
            lags, before = residual_autocorrelation(d, d.before)
            _, after = residual_autocorrelation(d, d.after)
            figures.diagnosis_autocorrelation(path, lags, before, after, int(d.fit_rows.sum()))
        if not d.static:
            writers["autocorrelation.png"] = autocorrelation
    writers["report.md"] = lambda path: path.write_text(
        report_markdown(payload, log_name, figures_written), encoding="utf-8")
    if robot_files is not None:
        from oed.reports.robot_files import add_robot_files

        add_robot_files(writers, payload, robot_files)
    write_atomically(Path(out_dir), writers)
    return payload


def _vector(values, std=None, scale=1.0, digits=4) -> str:
    values = np.asarray(values, dtype=float).reshape(-1) * scale
    if std is None:
        return ", ".join(f"{v:.{digits}g}" for v in values)
    spreads = [None if s is None else s * scale for s in np.asarray(std, dtype=object).reshape(-1)]
    return ", ".join(f"{v:.{digits}g} ± " + ("unbounded" if s is None else f"{s:.2g}")
                     for v, s in zip(values, spreads, strict=True))


def _parameters(effect: dict) -> str:
    stds = effect.get("std", {})
    return "; ".join(f"{k} = {_vector(v, stds.get(k))}" for k, v in effect["parameters"].items())


def report_markdown(payload: dict, log_name: str, figures: tuple[str, ...]) -> str:
    """The report a person reads: effects, object before/after, residuals, the evidence, the figures."""
    p = payload
    log = p["log"]
    lines = [f"# oed diagnose: {log_name}", "",
             f"{log['samples']} samples at {log['rate_hz']:.4g} Hz ({log['duration_s']:.4g} s); the first "
             f"{log['fit_samples']} fit the model, the last {log['holdout_samples']} "
             f"({log['holdout_fraction']:.0%} of the duration) only score it. The motion's bandwidth "
             "(the smoothing cutoff of the stream ω comes from; every other stream is smoothed at its "
             f"own bandwidth): {log['motion_bandwidth_hz']:.3g} Hz. Kinematics: "
             + "; ".join(f"{k}: {v}" for k, v in log["sources"].items()) + ".", "", "## Effects found", ""]
    if p["effects"]:
        lines += ["| effect | parameters (± 1σ) | held-out loss reduction | t | p |",
                  "| --- | --- | --- | --- | --- |"]
        for e in p["effects"]:
            ev = e["evidence"]
            lines.append(f"| `{e['name']}` | {_parameters(e)} | "
                         f"{_fmt(ev['heldout_loss_reduction'], '.1%')} | "
                         f"{_fmt(ev['t_statistic'], '.3g')} | {_fmt(ev['p_value'], '.2g')} |")
        lines += [""] + [f"Note on `{e['name']}`: {e['note']}." for e in p["effects"] if e.get("note")]
        lines += [f"`{e['name']}` is in the model whatever its test: {e['evidence']['included']}."
                  for e in p["effects"] if e["evidence"].get("included")]
        for removed in p.get("removed", []):
            lines.append(f"`{removed['name']}` was added, then taken out: with the later effects in, it no "
                         f"longer counted (t = {removed['t_statistic']:.2g}).")
    else:
        lines.append("None: no candidate effect improved the prediction of held-out blocks significantly.")
    lines.append("")
    if p.get("static_poses"):
        test = p["residual_analysis"].get("static_test")
        lines += ["A log of static poses: mass, COM and bias only; not determinable from it: "
                  + "; ".join(f"{k} ({v})" for k, v in p["not_determinable"].items()) + ".", ""]
        if test is None:
            lines += [p["residual_analysis"].get("static_test_note", "") + ".", ""]
        else:
            lines += [f"χ² of the residual against the nominal noise: {test['chi2']:.4g} on {test['dof']} "
                      f"degrees of freedom, p = {test['p_value']:.2g}"
                      + (" (something remains unexplained)." if not test["passed"] else "."), ""]
    elif p["unexplained"]:
        w = p["whiteness"]["after"]
        lines += [f"**Something remains unexplained**: the final residual still fails the whiteness test "
                  f"(smallest p = {min(w['p_values']):.2g} < {w['alpha'] / 6:.2g}; residual power in the "
                  f"motion band is up to {max(w['power_ratio']):.3g}× the band above it)."
                  + (" Its spectrum and autocorrelation below show where." if figures else ""), ""]
    else:
        lines += ["The final residual passes the whiteness test: nothing left that the motion explains.", ""]
    ident = p["identifiable"]
    lines += ["## Object (about the COM, sensor axes)", "",
              "| | before (rigid body alone) | after (with the effects) |", "| --- | --- | --- |"]
    b, a = p["before"], p["after"]

    def cell(estimate, group, value, std, scale=1.0):
        if not estimate.get("determined", {}).get(group, True):
            return "not determined"
        return _vector(value, std, scale)

    def seen_before(group):
        return b.get("determined", {}).get(group, True)

    def after_cell(group, value, std, scale=1.0):
        # identifiability is the reported (after) object's; the rigid body alone has its own
        if ident.get(group, True):
            return cell(a, group, value, std, scale)
        return "not identifiable with the effects found" if seen_before(group) else \
            "not identifiable from this motion"

    def row(name, key, scale, unit, group):
        if not ident.get(group, True) and not seen_before(group):
            missing = "not identifiable from this motion"
            return f"| {name} [{unit}] | {missing} | {missing} |"
        return (f"| {name} [{unit}] | {cell(b, group, b[key], b['std'][key], scale)} | "
                f"{after_cell(group, a[key], a['std'][key], scale)} |")

    lines += [row("mass", "mass", 1.0, "kg", "mass"), row("COM", "com", 1000.0, "mm", "com")]
    if ident.get("inertia", False) or (seen_before("inertia") and "inertia" in b.get("determined", {})):
        for label, (i, j) in (("Ixx", (0, 0)), ("Iyy", (1, 1)), ("Izz", (2, 2)),
                              ("Ixy", (0, 1)), ("Ixz", (0, 2)), ("Iyz", (1, 2))):
            lines.append(f"| {label} [kg·m²] | "
                         f"{cell(b, 'inertia', b['inertia'][i][j], b['std']['inertia'][i][j])} | "
                         f"{after_cell('inertia', a['inertia'][i][j], a['std']['inertia'][i][j])} |")
    else:
        lines.append("| inertia | not identifiable from this motion (a principal moment not determined) | "
                     "not identifiable from this motion |")
    rel = ident["relative_std"]
    shown = {k: "unbounded" if v is None else f"{v:.2g}" for k, v in rel.items()}
    unbounded = "; unbounded: the motion does not see it at all" if None in rel.values() else ""
    lines += ["", f"Relative standard errors after: mass {shown['mass']}, COM {shown['com']}, inertia "
              f"{shown['inertia']} (its least determined principal moment; identifiable when below 1/3"
              f"{unbounded}).", ""]
    if p.get("notes"):  # why a quantity is not determined, a projection that did not converge, ...
        lines += ["Notes:", ""] + [f"- {note}" for note in p["notes"]] + [""]
    if a["physically_consistent_projection"]:
        lines += ["The unconstrained estimate was not physically consistent (pseudo-inertia not positive "
                  "semidefinite); the values shown are its projection onto consistent bodies.", ""]
    lines += ["## Residual RMS", "",
              "| | force [N] | torque [N·m] | force, held out [N] | torque, held out [N·m] |",
              "| --- | --- | --- | --- | --- |"]
    for label, e in (("before", b), ("after", a)):
        lines.append(f"| {label} | {e['residual_rms']['force']:.4g} | {e['residual_rms']['torque']:.4g} | "
                     f"{e['residual_rms_holdout']['force']:.4g} | "
                     f"{e['residual_rms_holdout']['torque']:.4g} |")
    lines += ["", "## Evidence, round by round", "",
              "Blocked cross-validation on the fitting part: each candidate's reduction of the loss on "
              "held-out blocks, and a one-sided t-test on the per-block log loss ratios "
              f"(a candidate counts when p < {0.01:g} / number of candidates).", ""]
    for k, round_ in enumerate(p["rounds"], start=1):
        lines.append(f"Round {k}: " + ", ".join(
            f"`{c['name']}` {_fmt(c['heldout_loss_reduction'], '+.1%')} (t = {_fmt(c['t_statistic'], '.2g')}"
            + (", counts)" if c["supported"] else ")") for c in round_))
    analysis = p["residual_analysis"]
    if "after" in analysis and "before" in analysis:  # a motion log (rows of a static one have no spectrum)
        peaks = analysis["after"]["spectral_peaks"]
        explained = analysis["before"]["explained_by_effect"]
        offset = analysis["before"]["cross_correlation"]["offset_s"]
        lines += ["", "Share of the rigid-body residual that each candidate's regressor explains in-sample "
                  "(its correlation with the residual; the decisions use held-out blocks): "
                  + ", ".join(f"`{k}` {v:.1%}" for k, v in explained.items()) + "."]
        lines += ["", "Spectral peaks of the final residual: "
                  + (", ".join(f"{q['frequency_hz']:.3g} Hz (×{q['ratio']:.2g})" for q in peaks) or "none")
                  + ".", "Time offset implied by the rigid-body residual's correlation with the predicted "
                  "rate of change (r ≈ −d ṗ): " + ("n/a" if offset is None else f"{offset * 1000:.3g} ms")
                  + ".", ""]
    selection = p.get("kinematics_selection")
    if selection:
        lines += ["## Kinematic sources", "", f"Chosen by {selection['test']}: {selection['chosen']}; "
                  "held-out loss "
                  f"{_fmt(selection['heldout_loss_reduction_vs_baseline'], '+.1%')} lower than the "
                  f"gravity-only baseline ({selection['baseline']}).", "",
                  "| sources | held-out loss / baseline's |", "| --- | --- |"]
        lines += [f"| {c['sources']}{' (chosen)' if c['chosen'] else ''} | "
                  f"{_fmt(c['heldout_loss_relative'], '.3g')} |"
                  for c in selection["candidates"]]
        lines.append("")
    for rejected in p.get("rejected", []):
        if rejected.get("stage") == "final":
            lines += [f"`{rejected['name']}` was added, then taken out at the end: {rejected['reason']}.", ""]
        else:
            lines += [f"`{rejected['name']}` counted in the screening but was not added: "
                      f"{rejected['reason']}.", ""]
    for name in figures:
        lines += [f"![{name[:-4]}]({name})", ""]
    return "\n".join(lines)
