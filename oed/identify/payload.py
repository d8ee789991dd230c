"""The numbers of ``report.json``: the estimates before and after, identifiability, the effects, every
number finite (``docs/outputs.md``). Nothing here decides anything; it reports a :class:`Diagnosis`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from oed.identify import static
from oed.identify.consistent import physical_covariance
from oed.identify.estimate import Fit, rigid_prediction, whitened
from oed.identify.evidence import candidate_columns
from oed.identify.residuals import (
    autocorrelation,
    cross_correlation,
    spectral_peaks,
)
from oed.identify.shape_prior import constrained_covariance, constraint_rows, shape_dict
from oed.model.effects import EFFECTS, apply_transforms
from oed.model.wrench import inertia_matrix

if TYPE_CHECKING:
    from oed.identify.diagnose import Diagnosis

#: Scale floors for identifiability: a 1 cm object (physical, not tuned to any data).
LENGTH_FLOOR_M = 0.01
#: A quantity is identifiable when its standard error is below this fraction of its scale (z ≥ 3).
IDENTIFIABLE_RELATIVE_STD = 1.0 / 3.0


def _analysis(d: Diagnosis) -> dict:
    out = {}
    for label, result in (("before", d.before), ("after", d.after)):
        residual = result.residual(d.problem)[d.fit_rows]
        out[label] = {
            "spectral_peaks": spectral_peaks(residual, result.sigma, d.motion.rate),
            # whitened, so that N and N·m weigh alike
            "cross_correlation": cross_correlation(
                residual / result.sigma, result.prediction[d.fit_rows] / result.sigma, d.motion.rate),
            "explained_by_effect": _explained(d, result),
        }
    return out


def _explained(d: Diagnosis, result: Fit) -> dict:
    """Fraction of the whitened residual's energy (fit rows) that each effect's columns explain.

    The in-sample correlation of the residual with each candidate's regressor: a quick look
    at which effect the residual resembles (the loop's decisions use held-out blocks instead).
    """
    residual = result.residual(d.problem)
    out = {}
    for name in EFFECTS:
        A, b = whitened(candidate_columns(d.problem, result, name), residual, d.fit_rows, result.sigma)
        total = float(b @ b)
        coefficients = np.linalg.lstsq(A, b, rcond=None)[0]
        out[name] = float(1.0 - np.sum((b - A @ coefficients) ** 2) / max(total, 1e-300))
    return out


# --- the report's numbers -------------------------------------------------------------------

def _rms(residual: np.ndarray, rows: np.ndarray) -> dict:
    """RMS over the rows and the three axes of force (N) and of torque (N·m)."""
    r = residual[rows]
    return {"force": float(np.sqrt(np.mean(r[:, :3] ** 2))), "torque": float(np.sqrt(np.mean(r[:, 3:] ** 2)))}


def principal_moments(inertia: np.ndarray, covariance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The principal moments λ (3,) kg·m² of an inertia about the COM (3, 3), ascending, and their
    standard errors (3,), from the covariance (6, 6) of its entries [xx, xy, yy, xz, yz, zz].

    Delta method along each principal axis v held fixed: λ = vᵀ I v, so
    ∂λ/∂[xx, xy, yy, xz, yz, zz] = [v_x², 2 v_x v_y, v_y², 2 v_x v_z, 2 v_y v_z, v_z²] (the
    first-order change of an eigenvalue; for equal moments, the spread of vᵀ I v along any axis).
    """
    values, vectors = np.linalg.eigh(inertia)
    x, y, z = vectors
    gradients = np.stack([x * x, 2 * x * y, y * y, 2 * x * z, 2 * y * z, z * z], axis=1)  # (3, 6)
    std = np.sqrt(np.maximum(np.einsum("ki,ij,kj->k", gradients, covariance, gradients), 0.0))
    return values, std


def identifiability(pi: np.ndarray, result: Fit, mass_known: bool) -> dict:
    """Which of mass, COM and inertia the log determines (z ≥ 3 against their scale), with the figures.

    Scales: |m| for the mass; max(‖c‖, 1 cm) for the COM (a vector: a component may be zero);
    for the inertia about the COM, **each principal moment** λ_k against max(λ_k, m (1 cm)²):
    a body's principal moments are positive, and one whose standard error exceeds a third of
    it is not determined by the log (its 3σ interval holds zero), however well the others are
    (a rod's axial moment beside its two large ones). The relative standard error of the mass
    and the COM is their largest standard deviation over their scale, that of the inertia the
    largest over the three moments; a group with a component along a direction the log does not
    see at all (:func:`~oed.identify.consistent.physical_covariance`) has none (``null``). A
    gain common to all six axes fitted without a known mass is such a direction: it is the
    object's scale, so mass and inertia are then known only up to it.
    """
    values, covariance, unseen = physical_covariance(pi, result.pi_covariance, result.pi_null)
    relative = relative_std(values, np.sqrt(np.maximum(np.diag(covariance), 0.0)), unseen, mass_known)
    mass = abs(values[0])
    moments, moment_std = principal_moments(inertia_matrix(values[4:]), covariance[4:, 4:])
    moment_scales = np.maximum(np.maximum(moments, mass * LENGTH_FLOOR_M**2), 1e-12)
    seen = not unseen[GROUPS["inertia"]].any()
    if seen and np.all(np.isfinite(moment_std)):  # the inertia: its least determined principal moment
        relative["inertia"] = float(np.max(moment_std / moment_scales))
    out = {name: bool(value is not None and value < IDENTIFIABLE_RELATIVE_STD)
           for name, value in relative.items()}
    return out | {"relative_std": relative,
                  "principal_moments": {"value": moments.tolist(),
                                        "std": moment_std.tolist() if seen else [None] * 3},
                  "rule": "standard error below 1/3 of the quantity's scale (the inertia: of each "
                          "principal moment about the COM, against max(the moment, m (1 cm)²))"}


#: The physical quantities' entries in [m, c (3), I_c (6)] (:func:`physical_covariance`).
GROUPS = {"mass": slice(0, 1), "com": slice(1, 4), "inertia": slice(4, 10)}


def quantity_scales(values: np.ndarray) -> dict:
    """The scale of each quantity of [m, c (3), I_c (6)]: |m| (kg); max(‖c‖, 1 cm) (m);
    max(λ_max(I_c), m (1 cm)²) (kg·m²)."""
    mass = abs(values[0])
    inertia = inertia_matrix(values[4:])
    return {"mass": max(mass, 1e-12), "com": max(np.linalg.norm(values[1:4]), LENGTH_FLOOR_M),
            "inertia": max(np.abs(np.linalg.eigvalsh(inertia)).max(), mass * LENGTH_FLOOR_M**2, 1e-12)}


def relative_std(values: np.ndarray, std: np.ndarray, unseen: np.ndarray, mass_known: bool) -> dict:
    """Each quantity's largest standard error (10,) over its scale (:func:`quantity_scales`); None
    where an entry lies along a direction the log does not see (``unseen`` (10,) bool); 0 for a
    known mass."""
    scales = quantity_scales(values)
    relative = {}
    for name, rows in GROUPS.items():
        if name == "mass" and mass_known:
            relative[name] = 0.0
        elif unseen[rows].any() or not np.all(np.isfinite(std[rows])):
            relative[name] = None
        else:
            relative[name] = float(std[rows].max() / scales[name])
    return relative


def not_determined(values: np.ndarray, std: np.ndarray, unseen: np.ndarray, mass_known: bool,
                   fit_mass: tuple[float, float] | None = None) -> dict:
    """Quantity name → why the data do not determine it, for those they do not: an entry along a
    direction the log does not see, or a standard error at least the quantity's own scale
    (:func:`quantity_scales`: z < 1, its value is not told from zero). ``fit_mass``: (m̂, σ) kg of
    the unconstrained fit; a mass that is not positive determines no body at all (the values are
    then the closest physical body's, a point on the boundary, not an estimate)."""
    if not mass_known and fit_mass is not None and fit_mass[0] <= 0:
        why = (f"the fit's mass is {fit_mass[0]:.3g} ± {fit_mass[1]:.2g} kg, so no physical body fits this "
               "model: it lacks something the wrench holds (without effects, a bias: a sensor zeroed with "
               "the load on it reads a negative mass); the values are the closest physical body's")
        return dict.fromkeys(GROUPS, why)
    scales, units = quantity_scales(values), {"mass": "kg", "com": "m", "inertia": "kg·m²"}
    out = {}
    for name, relative in relative_std(values, std, unseen, mass_known).items():
        if relative is None:
            out[name] = "the log does not see it (its standard error is unbounded)"
        elif relative >= 1.0:
            out[name] = (f"its standard error ({float(std[GROUPS[name]].max()):.2g} {units[name]}) is "
                         f"larger than its own scale ({scales[name]:.2g} {units[name]})")
    return out


def _estimate(d: Diagnosis, result: Fit, pi: np.ndarray, reported: Fit | None = None,
              reported_pi: np.ndarray | None = None) -> dict:
    """The numbers of one model: the residual RMS of ``result`` (fitted on the fitting part, so the
    hold-out figures are predictions), the object and its standard errors from ``reported`` (the
    same model refitted on every usable sample) when given."""
    source, source_pi = (result, pi) if reported is None else (reported, reported_pi)
    pi_covariance = source.pi_covariance
    shape = d.options.shape if result is d.after else None
    if shape is not None:  # the uncertainty under the prior: its active constraints hold to first order
        pi_covariance, _ = constrained_covariance(pi_covariance, source_pi, shape)
    values, covariance, unseen = physical_covariance(source_pi, pi_covariance, source.pi_null)
    sigma = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    fit_mass = (float(source.pi[0]), float(np.sqrt(max(source.pi_covariance[0, 0], 0.0))))
    undetermined = not_determined(values, sigma, unseen, d.options.mass is not None, fit_mass)
    hidden = unseen.copy()
    for name in undetermined:  # a standard error that does not determine its quantity is no figure
        hidden[GROUPS[name]] = True
    std = [None if h else float(s) for s, h in zip(sigma, hidden, strict=True)]
    residual = d.problem.wrench - prediction_with(d, result, pi)
    sxx, sxy, syy, sxz, syz, szz = std[4:]
    return {
        "mass": float(values[0]), "com": values[1:4].tolist(),
        "inertia": inertia_matrix(values[4:]).tolist(),
        "std": {"mass": std[0], "com": std[1:4],
                "inertia": [[sxx, sxy, sxz], [sxy, syy, syz], [sxz, syz, szz]]},
        "determined": {name: name not in undetermined for name in GROUPS},
        "not_determined": undetermined,
        "unconstrained_mass": float(source.pi[0]),
        "physically_consistent_projection": bool(not np.allclose(source_pi, source.pi)),
        "residual_rms": _rms(residual, d.fit_rows),
        "residual_rms_holdout": _rms(residual, d.holdout_rows),
        "noise_sigma": result.sigma.tolist(),
    }


def _modes(d: Diagnosis) -> dict | None:
    """``flexible_modes``: how many modes were tried and kept, each with its hold-out prediction
    (a score for people: the hold-out never chose the number)."""
    if d.modes is None:
        return None
    tried = [dict(entry) for entry in d.modes["tried"]]
    for entry, result in zip(tried, d.mode_fits, strict=False):
        entry["residual_rms_holdout"] = _rms(d.problem.wrench - result.prediction, d.holdout_rows)
    return {**d.modes, "tried": tried}


def _prior(d: Diagnosis) -> dict | None:
    """``prior``: the shape the estimate was constrained to (contract), with which of its
    conditions tr(Q J) ≥ 0 bind the reported object; None without one."""
    shape = d.options.shape
    if shape is None:
        return None
    pi = d.final_pi if d.final_pi is not None else d.after_pi
    source = d.final or d.after
    _, active = constrained_covariance(source.pi_covariance, pi, shape)
    values = constraint_rows(shape) @ pi
    unconstrained = constraint_rows(shape) @ source.pi
    return {"shape": shape_dict(shape),
            "method": "Wensing, Kim & Slotine (RA-L 2017): tr(Q_i J) ≥ 0 on the pseudo-inertia J for each "
                      "bounding (degenerate) ellipsoid of the shape, in the consistent projection",
            "constraints": [{"value": float(v), "value_unconstrained": float(u), "active": a}
                            for v, u, a in zip(values, unconstrained, active, strict=True)],
            "std_note": "after.std is the uncertainty under the prior: the active constraints held to "
                        "first order (their directions carry no variance)"}


def prediction_with(d: Diagnosis, result: Fit, pi: np.ndarray) -> np.ndarray:
    """Prediction of a fit with π replaced (the consistent projection keeps the effects' values)."""
    if np.allclose(pi, result.pi):
        return result.prediction
    delta = apply_transforms(rigid_prediction(d.problem, pi - result.pi), result.transforms, d.problem.ctx)
    return result.prediction + delta


def effect_parameters(result: Fit, name: str) -> tuple[dict, dict]:
    """(parameters, their standard deviations) of an effect of a fit, in the contract's names; the
    standard deviations are the posterior's (data and the effect's prior combined)."""
    effect = EFFECTS[name]
    theta = result.linear[name] if effect.linear else result.transforms[name]
    std_theta = result.posterior_std(name)  # a parameter held by its prior has the prior's spread
    parameters = effect.parameters(theta)
    if name == "flexible":  # per mode θ = [ln f, logit ζ (, gains)]: σ_f = f σ_ln f, σ_ζ = ζ(1 − ζ) σ_logit
        step = 2 if len(theta) == 2 else 8
        std = {"frequency_hz": [], "damping_ratio": []}
        for k, (f, z) in enumerate(zip(parameters["frequency_hz"], parameters["damping_ratio"], strict=True)):
            std["frequency_hz"].append(float(f * std_theta[step * k]))
            std["damping_ratio"].append(float(z * (1 - z) * std_theta[step * k + 1]))
        if step == 8:
            std["axis_gains"] = [std_theta[8 * k + 2:8 * k + 8].tolist() for k in range(len(theta) // 8)]
        return parameters, std
    spread = effect.parameters(theta + std_theta)
    return parameters, {k: np.abs(np.asarray(spread[k]) - np.asarray(v)).tolist()
                        for k, v in parameters.items()}


def _log_rows(d, mask: np.ndarray) -> int:
    """How many of the log's rows lie behind the grid samples ``mask`` (M,) bool selects: each row
    counts where its nearest grid time is selected. The motion is on a uniform grid, which fills
    the gaps of dropped rows, so the grid's own count may exceed the log's rows."""
    t = d.motion.t
    if d.log_t is None or len(t) < 2:
        return int(mask.sum())
    right = np.clip(np.searchsorted(t, d.log_t), 1, len(t) - 1)
    nearest = np.where(np.abs(d.log_t - t[right - 1]) <= np.abs(t[right] - d.log_t), right - 1, right)
    return int(mask[nearest].sum())


def report_payload(d: Diagnosis) -> dict:
    """``report.json`` as ``docs/outputs.md`` says, with more keys for people."""
    effects = []
    for name, candidate in d.added:
        parameters, stds = effect_parameters(d.final or d.after, name)
        entry = {"name": name, "parameters": parameters, "std": stds, "evidence": candidate.evidence()}
        damping = parameters.get("damping_ratio", [0.0])
        if name == "flexible" and len(damping) == 1 and damping[0] > 0.99:
            entry["note"] = ("damping ratio at its bound: the data ask for an overdamped, filter-like "
                             "dynamic rather than a lightly damped mode")
        if name == "delay" and (d.flexible_vs_delay or {}).get("kept") == "delay":
            entry["note"] = ("entered as a flexible mode at its damping bound; a delay predicts as well "
                             "and is simpler (flexible_vs_delay); the evidence is the mode's screening")
        effects.append(entry)
    rounds = [[{"name": c.name, **c.evidence(), "supported": c.supported} for c in round_]
              for round_ in d.rounds]
    estimates = {"before": _estimate(d, d.before, d.before_pi, d.before_final, d.before_final_pi),
                 "after": _estimate(d, d.after, d.after_pi, d.final, d.final_pi)}
    return finite_payload({
        "notes": _estimate_notes(estimates) + list(d.projection_notes),
        "effects": effects,
        "unexplained": d.unexplained,
        **estimates,
        "identifiable": identifiability(d.final_pi if d.final is not None else d.after_pi,
                                        d.final or d.after, d.options.mass is not None),
        "samples": {"rows": d.rows_in_log or int(len(d.motion.t)), "fit": _log_rows(d, d.fit_rows),
                    "holdout": _log_rows(d, d.holdout_rows),
                    "estimate": _log_rows(d, d.motion.valid if d.final is not None else d.fit_rows)},
        "static_poses": d.static,
        "not_determinable": dict(static.NOT_DETERMINABLE) if d.static else {},
        "orientations": None if not d.static else int(len(np.unique(d.static_labels))),
        "prior": _prior(d),
        "removed": [{"name": name, **c.evidence()} for name, c in d.removed],
        "whiteness": None if d.static else {"before": d.whiteness_before.as_dict(),
                                            "after": d.whiteness_after.as_dict()},
        "rounds": rounds,
        "residual_analysis": d.analysis,
        "log": {"samples": int(len(d.motion.t)), "rate_hz": d.motion.rate,
                "duration_s": float(d.motion.t[-1] - d.motion.t[0]),
                "fit_samples": int(d.fit_rows.sum()), "holdout_samples": int(d.holdout_rows.sum()),
                "holdout_fraction": d.options.holdout, "motion_bandwidth_hz": d.motion.bandwidth_hz,
                "sources": d.motion.sources},
        "kinematics": dict(d.motion.chosen),
        "kinematics_selection": None if d.sources is None else d.sources.as_dict(),
        "mass_known": d.options.mass,
        "candidates": list(d.options.candidates),
        "rejected": d.rejected,
        "flexible_vs_delay": d.flexible_vs_delay,
        "flexible_modes": _modes(d),
    })


def _estimate_notes(estimates: dict) -> list[str]:
    """Why quantities of ``before`` or ``after`` are not determined (their std is then null), one note
    per reason."""
    notes = []
    for label, estimate in estimates.items():
        by_reason: dict[str, list[str]] = {}
        for name, reason in estimate["not_determined"].items():
            by_reason.setdefault(reason, []).append(name)
        for reason, names in by_reason.items():
            keys = ", ".join(f"{label}.{name}" for name in names)
            notes.append(f"{keys}: not determined: {reason}; the std is null and the value is no estimate")
    return notes


def finite_payload(payload: dict) -> dict:
    """A copy of ``payload`` with every inf or NaN replaced by null, and a note per key path why.

    ``report.json`` never holds a number JSON cannot (contract); ``notes`` lists each path
    replaced (``after.std.mass: not finite (inf)``).
    """
    notes: list[str] = list(payload.get("notes", []))

    def clean(value, path):
        if isinstance(value, dict):
            return {k: clean(v, f"{path}.{k}" if path else str(k)) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v, f"{path}[{i}]") for i, v in enumerate(value)]
        if isinstance(value, np.ndarray):
            return clean(value.tolist(), path)
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, float) and not np.isfinite(value):
            notes.append(f"{path}: no finite value ({value}); written as null")
            return None
        return value

    out = clean({k: v for k, v in payload.items() if k != "notes"}, "")
    out["notes"] = notes
    return out


def residual_autocorrelation(d: Diagnosis, result: Fit,
                             max_lag_s: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """(lags (L,) s, autocorrelation (L, 6)) of a fit's residual on the fit rows."""
    lags = int(min(max_lag_s * d.motion.rate, d.fit_rows.sum() // 4))
    r = (result.residual(d.problem)[d.fit_rows]) / result.sigma
    return np.arange(lags + 1) / d.motion.rate, autocorrelation(r, lags)
