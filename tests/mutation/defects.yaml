# One-line defects for tests/mutation/run.py: {name, class, file, find, replace, tests, note?}.
# `find` is part of exactly one line of `file`; `replace` is what a person might have written
# instead. `tests` are the pytest paths that exercise that code (node ids keep the run short).
# `note: blind`: written after the tests, without a test in mind, as a check that the tests cover
# the class and not only the list.
# oed/identify/ and oed/model/effects/: the measured-data loop (second pass, after its rewrite).
# Not here yet: oed/simulate/.

# --- margins: what the NLP, the refinement and the moves keep --------------------------------
- name: nlp-proxy-rows-at-zero
  class: margins
  file: oed/design/limits.py
  find: "return np.full(count, space.spec.collision.margin), np.full(count, np.inf)"
  replace: "return np.zeros(count), np.full(count, np.inf)"
  tests: [tests/design/test_refine.py::test_the_dense_targets_are_the_margined_limits]
- name: refinement-targets-unmargined
  class: margins
  file: oed/design/sampling.py
  find: "return {**limit_samples(problem, trajectory, margined=True), **proxy_samples(problem, trajectory)}"
  replace: "return {**limit_samples(problem, trajectory), **proxy_samples(problem, trajectory)}"
  tests: [tests/design/test_refine.py::test_the_dense_targets_are_the_margined_limits]
- name: move-rate-limits-unmargined
  class: margins
  file: oed/execute/approach.py
  find: "limits, keep = problem.robot.limits, 1.0 - problem.spec.limits.margin"
  replace: "limits, keep = problem.robot.limits, 1.0"
  tests: [tests/execute/test_approach.py]
- name: move-dense-check-unmargined
  class: margins
  file: oed/execute/approach.py
  find: "excess = channel_excess({name: (values, *LIMITS[name].margined(lower, upper, margin))"
  replace: "excess = channel_excess({name: (values, lower, upper)"
  tests: [tests/execute/test_approach.py]
- name: move-jerk-bound-square-root
  class: margins
  file: oed/execute/approach.py
  find: "float(np.cbrt(np.max(PEAK_JERK * distance / (keep * limits.jerk)))), 1.0 / rate)"
  replace: "float(np.sqrt(np.max(PEAK_JERK * distance / (keep * limits.jerk)))), 1.0 / rate)"
  tests: [tests/execute/test_approach.py]
- name: move-peak-acceleration-without-root
  class: margins
  file: oed/execute/approach.py
  find: "PEAK_VELOCITY, PEAK_ACCELERATION, PEAK_JERK = 1.875, 10 / np.sqrt(3), 60.0"
  replace: "PEAK_VELOCITY, PEAK_ACCELERATION, PEAK_JERK = 1.875, 10 / 3, 60.0"
  tests: [tests/execute/test_approach.py]
- name: move-peak-velocity-of-a-cubic
  class: margins
  file: oed/execute/approach.py
  find: "PEAK_VELOCITY, PEAK_ACCELERATION, PEAK_JERK = 1.875, 10 / np.sqrt(3), 60.0"
  replace: "PEAK_VELOCITY, PEAK_ACCELERATION, PEAK_JERK = 1.5, 10 / np.sqrt(3), 60.0"
  tests: [tests/execute/test_approach.py]
- name: cylinder-polygon-inscribed
  class: margins
  file: oed/collision/cover.py
  find: "corner = radius / np.cos(np.pi / sides)"
  replace: "corner = radius"
  tests: [tests/collision/test_proxy.py]
- name: cylinder-polygon-cos-multiplied
  class: margins
  file: oed/collision/cover.py
  find: "corner = radius / np.cos(np.pi / sides)"
  replace: "corner = radius * np.cos(np.pi / sides)"
  tests: [tests/collision/test_proxy.py]
- name: cylinder-polygon-half-turn
  class: margins
  file: oed/collision/cover.py
  find: "angles = 2 * np.pi * np.arange(sides) / sides"
  replace: "angles = np.pi * np.arange(sides) / sides"
  tests: [tests/collision/test_proxy.py]
- name: cylinder-obstacle-axial-unsigned
  class: margins
  file: oed/collision/proxy.py
  find: "excess = np.c_[np.linalg.norm(local[:, :2], axis=1) - half[0], np.abs(local[:, 2]) - half[1]]"
  replace: "excess = np.c_[np.linalg.norm(local[:, :2], axis=1) - half[0], local[:, 2] - half[1]]"
  tests: [tests/collision/test_proxy.py]
- name: row-covers-budget-off-by-one
  class: margins
  file: oed/collision/proxy.py
  find: "if (i + 1) * (j + 1) <= capsules]"
  replace: "if i * j <= capsules]"
  tests: [tests/collision/test_proxy.py]
- name: row-covers-deepest
  class: margins
  file: oed/collision/proxy.py
  find: "choices = [(np.inf if np.isnan(d_i + d_j) else d_i + d_j, (i + 1) * (j + 1), i, j)"
  replace: "choices = [(np.inf if np.isnan(d_i + d_j) else -d_i - d_j, (i + 1) * (j + 1), i, j)"
  tests: [tests/collision/test_proxy.py]
- name: row-covers-one-each
  class: margins
  file: oed/collision/proxy.py
  find: "sides = pair_sides(first_covers, second_covers, capsules)"
  replace: "sides = pair_sides(first_covers, second_covers, 1)"
  tests: [tests/collision/test_proxy.py]
- name: row-without-the-one-capsule-pair
  class: margins
  file: oed/collision/proxy.py
  find: "rows[key] = ProxyRow(name, *sides, coarse=None if all(map(operator.is_, sides, coarse))"
  replace: "rows[key] = ProxyRow(name, *sides, coarse=None if True"
  tests: [tests/collision/test_proxy.py]
- name: obstacle-row-without-the-one-capsule-row
  class: margins
  file: oed/collision/proxy.py
  find: "return replace(row(finest), coarse=None if finest is one or exact else row(one))"
  replace: "return row(finest)"
  tests: [tests/collision/test_proxy.py]
- name: casadi-smooth-max-is-a-min
  class: margins
  file: oed/collision/rows.py
  find: "return 0.5 * (a + b) + 0.5 * (ca.sqrt((a - b) ** 2 + length**2) - length)"
  replace: "return 0.5 * (a + b) - 0.5 * (ca.sqrt((a - b) ** 2 + length**2) - length)"
  tests: [tests/collision/test_proxy.py]
- name: casadi-softmin-above-minimum
  class: margins
  file: oed/collision/rows.py
  find: "return low - length * ca.log(ca.sum1(ca.exp(-(values - low) / length)))"
  replace: "return low + length * ca.log(ca.sum1(ca.exp(-(values - low) / length)))"
  tests: [tests/collision/test_proxy.py]

# --- timing: auto, slow, stretch ---------------------------------------------------------------
- name: torque-rate-not-a-timing-limit
  class: timing
  file: oed/design/limits.py
  find: "at_nodes=lambda space: space.torque_rate_rows, timing=True, slowing=_torque_rate_slowed),"
  replace: "at_nodes=lambda space: space.torque_rate_rows, timing=False, slowing=_torque_rate_slowed),"
  tests: [tests/execute/test_retime.py::test_auto_stretches_a_design_that_breaks_only_the_torque_rate]
- name: slowed-torque-rate-without-chain-rule
  class: timing
  file: oed/design/limits.py
  find: "return (gravity_rate + (_torque_rate_dense(s) - gravity_rate) / k**2) / k"
  replace: "return gravity_rate + (_torque_rate_dense(s) - gravity_rate) / k**2"
  tests: [tests/design/test_limits.py::test_each_timing_limit_on_a_uniformly_slowed_trajectory_is_that_of_the_slowed_motion,
          tests/execute/test_retime.py::test_least_slowing_matches_the_closed_forms]
- name: slowed-torque-linear-in-k
  class: timing
  file: oed/design/limits.py
  find: "return gravity + (s.tau - gravity) / k**2"
  replace: "return gravity + (s.tau - gravity) / k"
  tests: [tests/design/test_limits.py::test_each_timing_limit_on_a_uniformly_slowed_trajectory_is_that_of_the_slowed_motion,
          tests/execute/test_retime.py::test_least_slowing_matches_the_closed_forms]
- name: stretch-torque-rate-unmargined
  class: timing
  file: oed/execute/retime.py
  find: "needed.append(np.cbrt(np.max(np.abs(rates) / (keep * bound))))"
  replace: "needed.append(np.cbrt(np.max(np.abs(rates) / bound)))"
  tests: [tests/execute/test_retime.py]
- name: toppra-effort-unmargined
  class: timing
  file: oed/execute/retime.py
  find: "effort = keep * limits.effort"
  replace: "effort = limits.effort"
  tests: [tests/execute/test_retime.py]

# --- the margin rule of a limit (oed/design/limits.py) ----------------------------------------
- name: range-margin-whole-at-each-end
  class: margin-rule
  file: oed/design/limits.py
  find: "half = margin / 2 * (upper - lower)"
  replace: "half = margin * (upper - lower)"
  tests: [tests/design/test_limits.py]
- name: position-margin-scaled
  class: margin-rule
  file: oed/design/limits.py
  find: "dense=lambda s: s.trajectory.q, margin=Margin.RANGE, order=0),"
  replace: "dense=lambda s: s.trajectory.q, order=0),"
  tests: [tests/design/test_limits.py]
- name: table-height-scaled
  class: margin-rule
  file: oed/design/limits.py
  find: "dense=lambda s: s.position[2].reshape(-1, 1), margin=Margin.NONE,"
  replace: "dense=lambda s: s.position[2].reshape(-1, 1),"
  tests: [tests/design/test_limits.py]
- name: scale-margin-widens-lower
  class: margin-rule
  file: oed/design/limits.py
  find: "return (1.0 - margin) * lower, (1.0 - margin) * upper"
  replace: "return (1.0 + margin) * lower, (1.0 - margin) * upper"
  tests: [tests/design/test_limits.py]

# --- quadrature weights of the Gramian ---------------------------------------------------------
- name: trapezoid-one-end-halved
  class: quadrature
  file: oed/model/gramian.py
  find: "        w[[0, -1]] /= 2"
  replace: "        w[[0]] /= 2"
  tests: [tests/model/test_gramian.py]
- name: simpson-weights-swapped
  class: quadrature
  file: oed/model/gramian.py
  find: "w[1:-1:2], w[2:-1:2] = 4, 2"
  replace: "w[1:-1:2], w[2:-1:2] = 2, 4"
  tests: [tests/model/test_gramian.py]
- name: gauss-weights-full-width
  class: quadrature
  file: oed/model/gramian.py
  find: "w = np.tile(wx * h / 2, intervals)"
  replace: "w = np.tile(wx * h, intervals)"
  tests: [tests/model/test_gramian.py]
- name: gauss-nodes-full-width
  class: quadrature
  file: oed/model/gramian.py
  find: "t = (starts[:, None] + (x[None, :] + 1) * h / 2).reshape(-1)"
  replace: "t = (starts[:, None] + (x[None, :] + 1) * h).reshape(-1)"
  tests: [tests/model/test_gramian.py]
- name: sampled-gramian-step-off-by-one
  class: quadrature
  file: oed/design/sampling.py
  find: "weights = np.full(len(trajectory.t), trajectory.t[1] - trajectory.t[0])"
  replace: "weights = np.full(len(trajectory.t), trajectory.t[-1] / len(trajectory.t))"
  tests: [tests/design/test_sampling.py]
- name: sampled-information-step-of-the-output-rate
  class: quadrature
  file: oed/design/sampling.py
  find: "weights = np.full(n, trajectory.t[1] - trajectory.t[0])"
  replace: "weights = np.full(n, 1.0 / problem.spec.output_rate)"
  tests: [tests/design/test_sampling.py]

# --- nuisance: the scale's gauge, the columns, the time origin ---------------------------------
- name: scale-gauge-second-direction-sign
  class: nuisance
  file: oed/model/effects/scale.py
  find: "basis[1, 1], basis[2, 1] = 1.0, -1.0"
  replace: "basis[1, 1], basis[2, 1] = 1.0, 1.0"
  tests: [tests/design/test_nuisance.py, tests/model/test_effects.py]
- name: scale-columns-without-gauge
  class: nuisance
  file: oed/model/effects/scale.py
  find: "return ca.diag(wrench) @ scale_gauge(phase)"
  replace: "return ca.diag(wrench)"
  tests: [tests/design/test_nuisance.py, tests/model/test_effects.py]
- name: drift-column-constant
  class: nuisance
  file: oed/model/effects/drift.py
  find: "return t * ca.DM.eye(self.design_size(phase))"
  replace: "return ca.DM.eye(self.design_size(phase))"
  tests: [tests/design/test_nuisance.py, tests/model/test_effects.py]
- name: delay-column-sign
  class: nuisance
  file: oed/model/effects/delay.py
  find: "return -wrench_rate"
  replace: "return wrench_rate"
  tests: [tests/design/test_nuisance.py, tests/model/test_effects.py]
- name: drift-time-from-the-clock
  class: time-origin
  file: oed/design/sampling.py
  find: "specific_force.T, rate.T, trajectory.t - trajectory.t[0], weights))"
  replace: "specific_force.T, rate.T, trajectory.t, weights))"
  tests: [tests/design/test_sampling.py]
- name: run-time-axis-from-the-parts-clock
  class: time-origin
  file: oed/execute/approach.py
  find: "arrays[\"t\"].append(part.t[keep] - part.t[0] + offset)"
  replace: "arrays[\"t\"].append(part.t[keep] + offset)"
  tests: [tests/execute/test_approach.py]

# --- criteria, starts, solver options ----------------------------------------------------------
- name: d-criterion-counts-the-nuisance-block
  class: criterion
  file: oed/design/objective.py
  find: "self.objective = -2 * ca.sum1(ca.log(ca.vertcat(*[lvec[k] for k in self.diagonal[n_nuisance:]])))"
  replace: "self.objective = -2 * ca.sum1(ca.log(ca.vertcat(*[lvec[k] for k in self.diagonal])))"
  tests: [tests/design/test_objective.py]
- name: e-criterion-shifts-the-nuisance-block
  class: criterion
  file: oed/design/objective.py
  find: "self.matrix = t * (object_identity if n_nuisance else ca.DM.eye(n)) + L @ L.T"
  replace: "self.matrix = t * ca.DM.eye(n + n_nuisance) + L @ L.T"
  tests: [tests/design/test_objective.py]
- name: a-criterion-maximised
  class: criterion
  file: oed/design/objective.py
  find: "return -values[\"trace_inverse\"]"
  replace: "return values[\"trace_inverse\"]"
  tests: [tests/design/test_objective.py]
- name: gramian-scale-branch-flipped
  class: criterion
  file: oed/design/starts.py
  find: "scale = traces if smallest >= WIDE_SPECTRUM * traces else max(smallest, 1e-9 * traces)"
  replace: "scale = traces if smallest <= WIDE_SPECTRUM * traces else max(smallest, 1e-9 * traces)"
  tests: [tests/design/test_starts.py]
- name: barrier-mu-init-only-when-asked
  class: criterion
  file: oed/design/ipopt.py
  find: "if strategy == \"monotone\":"
  replace: "if solver.barrier == \"monotone\":"
  tests: [tests/design/test_ipopt.py]
- name: home-proxy-check-without-margin
  class: margins
  file: oed/design/joint_space.py
  find: "below = np.flatnonzero(rows < spec.collision.margin)"
  replace: "below = np.flatnonzero(rows < 0)"
  tests: [tests/design/test_joint_space.py]
- name: joints-figure-dots-the-limit
  class: margins
  file: oed/reports/plots.py
  find: "for bounds, style in ((limits.get(name), \"--\"), (margined.get(name), \":\")):"
  replace: "for bounds, style in ((limits.get(name), \"--\"), (limits.get(name), \":\")):"
  tests: [tests/reports/test_plots.py]
- name: nlp-rows-unmargined
  class: margins
  file: oed/design/joint_space.py
  find: "lower, upper = (column(b) for b in limit.margined(*limit.bounds(self), margin))"
  replace: "lower, upper = (column(b) for b in limit.bounds(self))"
  tests: [tests/design/test_limits.py]
- name: violation-from-contact
  class: margins
  file: oed/collision/check.py
  find: "return max(0.0, self.margin_m - self.distance_m)"
  replace: "return max(0.0, -self.distance_m)"
  tests: [tests/collision/test_check.py]
- name: coal-test-without-safety-distance
  class: margins
  file: oed/collision/check.py
  find: "request.security_margin = margin"
  replace: "request.security_margin = 0.0"
  tests: [tests/collision/test_check.py]
- name: run-boundary-sample-twice
  class: time-origin
  file: oed/execute/approach.py
  find: "keep = slice(0 if number == 0 else 1, None)"
  replace: "keep = slice(0, None)"
  tests: [tests/execute/test_approach.py]
- name: timing-holds-within-one-percent
  class: timing
  file: oed/execute/retime.py
  find: "HOLDS = 1.0 + 1e-6"
  replace: "HOLDS = 1.0 + 1e-2"
  tests: [tests/execute/test_retime.py]
- name: tightening-sign-flipped
  class: margins
  file: oed/design/refine.py
  find: "wanted = sign * (bound[channel, node] - node_values[channel, node]) + amount"
  replace: "wanted = sign * (node_values[channel, node] - bound[channel, node]) + amount"
  tests: [tests/design/test_problem.py::test_tightening_moves_only_the_two_nodes_around_an_excess,
          tests/design/test_refine.py]

# --- written after the tests above, without a test in mind (a check on the classes, not the list)
- name: slowed-rates-divided-once
  class: timing
  file: oed/design/limits.py
  find: "return values if not self.order else values / k**self.order"
  replace: "return values if not self.order else values / k"
  tests: [tests/design/test_limits.py, tests/execute/test_retime.py]
  note: blind
- name: return-duration-of-the-approach
  class: time-origin
  file: oed/execute/approach.py
  find: "return_s=float(back.t[-1]), start=start)"
  replace: "return_s=float(approach.t[-1]), start=start)"
  tests: [tests/execute/test_approach.py, tests/execute/test_run.py]
  note: blind
- name: stretch-factor-inverted
  class: timing
  file: oed/execute/retime.py
  find: "factor = fastest / duration"
  replace: "factor = duration / fastest"
  tests: [tests/execute/test_retime.py]
  note: blind
- name: one-sided-scale-at-most
  class: margins
  file: oed/design/refine.py
  find: "np.maximum(np.where(np.isfinite(lower), np.abs(lower), np.abs(upper)), ONE_SIDED_SCALE)"
  replace: "np.minimum(np.where(np.isfinite(lower), np.abs(lower), np.abs(upper)), ONE_SIDED_SCALE)"
  tests: [tests/design/test_problem.py::test_relative_excess_is_unit_free, tests/design/test_refine.py]
  note: blind
- name: report-margined-lines-are-the-limits
  class: margins
  file: oed/reports/design_report.py
  find: "kept[limit.label] = limit.margined(lower, upper, spec.limits.margin)"
  replace: "kept[limit.label] = (lower, upper)"
  tests: [tests/reports/test_design_report.py, tests/reports/test_plots.py]
  note: blind
- name: closest-approach-skips-the-last-sample
  class: margins
  file: oed/collision/check.py
  find: "grid = set(range(0, len(t), DISTANCE_STRIDE)) | {len(t) - 1}"
  replace: "grid = set(range(0, len(t), DISTANCE_STRIDE))"
  tests: [tests/collision/test_check.py]
  note: blind
- name: start-at-the-bracket-top
  class: margins
  file: oed/design/starts.py
  find: "return (center + low * direction).reshape(-1, order=\"F\")"
  replace: "return (center + high * direction).reshape(-1, order=\"F\")"
  tests: [tests/design/test_starts.py]
  note: blind
- name: wrench-rate-along-the-force-not-its-rate
  class: nuisance
  file: oed/design/nuisance.py
  find: "rate = ca.jtimes(nominal, ca.vertcat(w, dw, s), ca.vertcat(dw, ddw, ds))"
  replace: "rate = ca.jtimes(nominal, ca.vertcat(w, dw, s), ca.vertcat(dw, ddw, s))"
  tests: [tests/design/test_nuisance.py]
  note: blind
- name: auto-best-among-breaking-timings
  class: timing
  file: oed/execute/retime.py
  find: "kept = [c for c in candidates[1:] if c.holds] or candidates[1:] or [first]"
  replace: "kept = candidates[1:] or [first]"
  tests: [tests/execute/test_retime.py]
  note: blind
- name: limit-use-over-the-whole-range
  class: margins
  file: oed/design/sampling.py
  find: "middle, half = 0.5 * (upper + lower), np.maximum(0.5 * (upper - lower), 1e-300)"
  replace: "middle, half = 0.5 * (upper + lower), np.maximum(upper - lower, 1e-300)"
  tests: [tests/reports/test_design_report.py]
  note: blind
- name: cover-encloses-the-centroids
  class: margins
  file: oed/collision/cover.py
  find: "start, end, radius = enclosing_capsule(triangles.reshape(-1, 3))"
  replace: "start, end, radius = enclosing_capsule(triangles.mean(axis=1))"
  tests: [tests/collision/test_proxy.py]
  note: blind
# (a second blind round, after the tests for the first round's survivors)
- name: regularised-norm-above-the-norm
  class: margins
  file: oed/collision/rows.py
  find: "return ca.sqrt(ca.sumsqr(vector) + CENTRE_EPSILON**2) - CENTRE_EPSILON"
  replace: "return ca.sqrt(ca.sumsqr(vector) + CENTRE_EPSILON**2) + CENTRE_EPSILON"
  tests: [tests/collision/test_proxy.py, tests/design/test_limits.py]
  note: blind
# Removed as equivalent: sphere-obstacle-radius-added (oed/collision/rows.py, the sphere branch of
# obstacle_distance). ProxyRows pairs a sphere obstacle as a sphere of the world (a capsule pair,
# exact), so the design's rows never reach that branch: no test of the design can see it.
- name: tightening-lowers-the-lower-bound
  class: margins
  file: oed/design/limits.py
  find: "lower, upper = self.lower + shifts[0], self.upper - shifts[1]"
  replace: "lower, upper = self.lower - shifts[0], self.upper - shifts[1]"
  tests: [tests/design/test_problem.py::test_tightening_moves_only_the_two_nodes_around_an_excess,
          tests/design/test_problem.py::test_tightened_bounds_never_cross, tests/design/test_refine.py]
  note: blind
- name: stretch-torque-against-the-limit-itself
  class: timing
  file: oed/execute/retime.py
  find: "elif spec_limits.torque and _torque_ratio(problem, trajectory) > keep:"
  replace: "elif spec_limits.torque and _torque_ratio(problem, trajectory) > 1.0:"
  tests: [tests/execute/test_retime.py]
  note: >-
    blind. The branch is reached only when the torque alone leaves its margined limit between
    TOPPRA's grid points: on every Panda path tried TOPPRA's spline also overshoots the margined
    acceleration (by 0.2-10 %), and the slowing that mends it brings the torque inside too. It
    survived until a test gave the slowing a torque-bound path whose accelerations stay inside
    (test_the_slowing_brings_a_torque_over_its_margin_but_under_its_limit_inside).
- name: limit-use-of-the-margined-limits
  class: margins
  file: oed/execute/run.py
  find: "limit_use(real))"
  replace: "limit_use(targets))"
  tests: [tests/reports/test_design_report.py, tests/execute/test_run.py]
  note: blind
- name: e-slack-start-above-the-least-eigenvalue
  class: criterion
  file: oed/design/objective.py
  find: "t0 = 0.9 * eigen_min if eigen_min > 0 else eigen_min - 1e-3"
  replace: "t0 = 1.1 * eigen_min if eigen_min > 0 else eigen_min - 1e-3"
  tests: [tests/design/test_objective.py, tests/design/test_nuisance.py]
  note: blind
- name: box-obstacle-full-sides-as-half
  class: margins
  file: oed/collision/proxy.py
  find: "excess = np.abs(local) - np.asarray(half)"
  replace: "excess = np.abs(local) - 2 * np.asarray(half)"
  tests: [tests/collision/test_proxy.py]
  note: blind
- name: torque-rate-per-sample-not-per-second
  class: timing
  file: oed/design/limits.py
  find: "return np.gradient(s.tau, s.trajectory.t, axis=0)"
  replace: "return np.gradient(s.tau, axis=0)"
  tests: [tests/design/test_limits.py]
  note: blind

# --- the measured-data loop (oed/identify/, oed/model/effects/), second pass -------------------
# family-wise error rates
- name: candidate-threshold-without-bonferroni
  class: family-wise
  file: oed/identify/evidence.py
  find: "threshold = ALPHA / max(len(candidates), 1)"
  replace: "threshold = ALPHA"
  tests: [tests/identify/test_evidence.py]
- name: whiteness-channels-without-bonferroni
  class: family-wise
  file: oed/identify/residuals.py
  find: "passed = bool(np.min(p) >= ALPHA / r.shape[1])"
  replace: "passed = bool(np.min(p) >= ALPHA)"
  tests: [tests/identify/test_residuals.py]
- name: whiteness-parts-without-bonferroni
  class: family-wise
  file: oed/identify/residuals.py
  find: "p = np.minimum(1.0, 3.0 * np.minimum(np.minimum(p_band, p_line), p_mean))"
  replace: "p = np.minimum(1.0, np.minimum(np.minimum(p_band, p_line), p_mean))"
  tests: [tests/identify/test_residuals.py]
- name: whiteness-largest-line-of-one-bin
  class: family-wise
  file: oed/identify/residuals.py
  find: "p_line = -np.expm1(bands.motion_bins * np.log1p(-stats.f.sf(bands.peak / reference, 2, dof_reference)))"
  replace: "p_line = stats.f.sf(bands.peak / reference, 2, dof_reference)"
  tests: [tests/identify/test_residuals.py]
- name: spectral-peaks-per-bin-level
  class: family-wise
  file: oed/identify/residuals.py
  find: "threshold = stats.gamma.isf(ALPHA / len(total), k) / k"
  replace: "threshold = stats.gamma.isf(ALPHA, k) / k"
  tests: [tests/identify/test_residuals.py]
# the covariance's inflation by κ
- name: covariance-without-kappa
  class: kappa
  file: oed/identify/estimate.py
  find: "covariance = kappa * solve_normal_matrix(normal, np.zeros(len(normal)))[1]"
  replace: "covariance = solve_normal_matrix(normal, np.zeros(len(normal)))[1]"
  tests: [tests/identify/test_estimate.py]
- name: covariance-kappa-squared
  class: kappa
  file: oed/identify/estimate.py
  find: "covariance = kappa * solve_normal_matrix(normal, np.zeros(len(normal)))[1]"
  replace: "covariance = kappa**2 * solve_normal_matrix(normal, np.zeros(len(normal)))[1]"
  tests: [tests/identify/test_estimate.py]
- name: kappa-one-sided-sum
  class: kappa
  file: oed/identify/residuals.py
  find: "kappas.append(1.0 + 2.0 * rho[:stop].sum())"
  replace: "kappas.append(1.0 + rho[:stop].sum())"
  tests: [tests/identify/test_estimate.py, tests/identify/test_residuals.py]
- name: whiteness-mean-test-without-kappa
  class: kappa
  file: oed/identify/residuals.py
  find: "z = r.mean(axis=0) / np.maximum(r.std(axis=0), 1e-300) * np.sqrt(len(r) / kappa)"
  replace: "z = r.mean(axis=0) / np.maximum(r.std(axis=0), 1e-300) * np.sqrt(len(r))"
  tests: [tests/identify/test_residuals.py]
- name: ljung-box-not-thinned
  class: kappa
  file: oed/identify/residuals.py
  find: "step = max(int(np.ceil(kappa)), 1)"
  replace: "step = 1"
  tests: [tests/identify/test_residuals.py]
# cross-validation's bookkeeping
- name: heldout-block-scored-with-its-neighbours-fit
  class: cross-validation
  file: oed/identify/evidence.py
  find: "Nk, vk = total_N - N[k], total_v - v[k]"
  replace: "Nk, vk = total_N - N[k - 1], total_v - v[k - 1]"
  tests: [tests/identify/test_evidence.py]
- name: heldout-loss-in-sample-formula
  class: cross-validation
  file: oed/identify/evidence.py
  find: "held[k] = s[k] - 2 * beta @ v[k] + beta @ N[k] @ beta"
  replace: "held[k] = s[k] - beta @ v[k]"
  tests: [tests/identify/test_evidence.py]
- name: delay-chosen-on-the-heldout-block
  class: cross-validation
  file: oed/identify/evidence.py
  find: "chosen = np.argmin(train, axis=0)"
  replace: "chosen = np.argmin(held, axis=0)"
  tests: [tests/identify/test_evidence.py]
# Removed: sources-block-scored-with-the-whole-fit. The source choice now scores its blocks with
# evidence.heldout_losses, the one leave-one-block-out computation, whose defect of that kind
# (a block scored with another fit) is in the list and caught.
# The source choice's own t-test (sources-t-test-dof, sources-t-test-population-spread) is gone:
# sources._significant uses evidence.heldout_t_test, the one test, whose defects follow.
- name: heldout-t-test-dof
  class: cross-validation
  file: oed/identify/evidence.py
  find: "return float(t_stat), float(stats.t.sf(t_stat, len(ratios) - 1))"
  replace: "return float(t_stat), float(stats.t.sf(t_stat, len(ratios)))"
  tests: [tests/identify/test_evidence.py, tests/identify/test_sources.py]
- name: sources-switch-only-when-significant
  class: cross-validation
  file: oed/identify/sources.py
  find: "if reduction(current, c) > 0:"
  replace: "if significant(current, c, ALPHA / len(options))[0]:"
  tests: [tests/identify/test_sources.py]
- name: wald-against-one
  class: identifiability
  file: oed/identify/acceptance.py
  find: "if not wald > len(theta):"
  replace: "if not wald > 1:"
  tests: [tests/identify/test_sources.py]
- name: sources-switch-beyond-one-standard-error
  class: cross-validation
  file: oed/identify/sources.py
  find: "if reduction(current, c) > 0:"
  replace: "if reduction(current, c) > 0 and heldout_t_test(*compare(current, c))[0] > 1.0:"
  tests: [tests/identify/test_sources.py]
- name: heldout-t-test-population-spread
  class: cross-validation
  file: oed/identify/evidence.py
  find: "mean, spread = float(ratios.mean()), float(ratios.std(ddof=1))"
  replace: "mean, spread = float(ratios.mean()), float(ratios.std())"
  tests: [tests/identify/test_evidence.py, tests/identify/test_sources.py]
- name: heldout-t-test-zero-spread-worse-is-a-tie
  class: cross-validation
  file: oed/identify/evidence.py
  find: "t_stat = float(np.sign(mean)) * np.inf if mean != 0 else 0.0"
  replace: "t_stat = np.inf if mean > 0 else 0.0"
  tests: [tests/identify/test_evidence.py]
- name: effect-std-without-its-prior
  class: reporting
  file: oed/identify/payload.py
  find: "std_theta = result.posterior_std(name)"
  replace: "std_theta = result.parameter_std(name)"
  tests: [tests/identify/test_estimate.py::test_a_gain_held_by_its_prior_reports_the_posterior_spread]
- name: a-negative-mass-fit-read-as-a-body
  class: reporting
  file: oed/identify/payload.py
  find: "if not mass_known and fit_mass is not None and fit_mass[0] <= 0:"
  replace: "if not mass_known and fit_mass is not None and fit_mass[0] < -1e300:"
  tests: [tests/test_diagnose_cli.py::test_a_tared_log_before_its_bias_reads_not_determined]
- name: projection-in-the-marginal-metric
  class: reporting
  file: oed/identify/diagnose.py
  find: "information = result.pi_information.copy()"
  replace: "information = np.linalg.pinv(result.pi_covariance)"
  tests: [tests/identify/test_estimate.py::test_the_projection_keeps_the_reported_prediction_closest_to_the_fit]
- name: pi-information-without-kappa
  class: reporting
  file: oed/identify/estimate.py
  find: "pi_information[np.ix_(index, index)] = normal[:n_pi, :n_pi] / kappa"
  replace: "pi_information[np.ix_(index, index)] = normal[:n_pi, :n_pi]"
  tests: [tests/identify/test_estimate.py::test_pi_information_is_how_the_loss_grows_when_pi_alone_moves]
- name: transform-slices-over-the-free-columns
  class: reporting
  file: oed/identify/estimate.py
  find: "    i = X.shape[2]"
  replace: "    pass"
  tests: [tests/identify/test_estimate.py::test_each_effects_slice_of_the_covariance_is_its_own_with_a_ringing_mode]
- name: fold-fits-normalised-by-their-own-blocks
  class: cross-validation
  file: oed/identify/evidence.py
  find: "beta = solve_normal_matrix(Nk, vk, norms)[0]"
  replace: "beta = solve_normal_matrix(Nk, vk)[0]"
  tests: [tests/identify/test_evidence.py::test_a_column_only_the_held_out_block_holds_is_not_estimated_from_the_others]
# the report's identifiability rule
- name: principal-moment-gradient-without-the-off-diagonal-twos
  class: identifiability
  file: oed/identify/payload.py
  find: "gradients = np.stack([x * x, 2 * x * y, y * y, 2 * x * z, 2 * y * z, z * z], axis=1)  # (3, 6)"
  replace: "gradients = np.stack([x * x, x * y, y * y, x * z, y * z, z * z], axis=1)  # (3, 6)"
  tests: [tests/identify/test_payload.py]
- name: principal-moments-judged-against-the-largest
  class: identifiability
  file: oed/identify/payload.py
  find: "moment_scales = np.maximum(np.maximum(moments, mass * LENGTH_FLOOR_M**2), 1e-12)"
  replace: "moment_scales = np.full(3, max(moments.max(), mass * LENGTH_FLOOR_M**2))"
  tests: [tests/identify/test_payload.py]
# screening columns
- name: delay-screening-sign
  class: screening
  file: oed/model/effects/delay.py
  find: "return -derivative(prediction, ctx.rate)[:, :, None]"
  replace: "return derivative(prediction, ctx.rate)[:, :, None]"
  tests: [tests/model/test_effects.py]
- name: misalignment-screening-sign
  class: screening
  file: oed/model/effects/misalignment.py
  find: "np.stack([v[:, 2], np.zeros_like(v[:, 0]), -v[:, 0]], axis=1),"
  replace: "np.stack([-v[:, 2], np.zeros_like(v[:, 0]), v[:, 0]], axis=1),"
  tests: [tests/model/test_effects.py]
- name: flexible-screening-second-derivative-sign
  class: screening
  file: oed/model/effects/flexible.py
  find: "columns[:, axis, 2 * axis] = -second[:, axis]"
  replace: "columns[:, axis, 2 * axis] = second[:, axis]"
  tests: [tests/model/test_effects.py]
- name: misalignment-design-columns-sign
  class: screening
  file: oed/model/effects/misalignment.py
  find: "return ca.vertcat(*[rigid.skew(wrench[k:k + 3]) for k in range(0, wrench.shape[0], 3)])"
  replace: "return ca.vertcat(*[-rigid.skew(wrench[k:k + 3]) for k in range(0, wrench.shape[0], 3)])"
  tests: [tests/model/test_effects.py]
# gauges and priors
- name: scale-gauge-on-all-six-gains
  class: gauge-prior
  file: oed/identify/estimate.py
  find: "theta -= theta[:3].mean()"
  replace: "theta -= theta.mean()"
  tests: [tests/identify/test_estimate.py]
- name: prior-target-sign
  class: gauge-prior
  file: oed/identify/estimate.py
  find: "targets.append(-z[offset - n_linear + k] / std)"
  replace: "targets.append(z[offset - n_linear + k] / std)"
  tests: [tests/identify/test_estimate.py]
- name: prior-row-times-std
  class: gauge-prior
  file: oed/identify/estimate.py
  find: "row[offset + k] = 1.0 / std"
  replace: "row[offset + k] = std"
  tests: [tests/identify/test_estimate.py]
# reference bands of the whiteness test
- name: reference-band-down-to-zero
  class: bands
  file: oed/model/signals.py
  find: "reference = (freqs > f_motion) & (freqs <= f_reference)"
  replace: "reference = (freqs > 0) & (freqs <= f_reference)"
  tests: [tests/identify/test_residuals.py]
- name: reference-band-twice-the-motion
  class: bands
  file: oed/identify/residuals.py
  find: "f_reference = min(4.0 * f_motion, 0.5 * rate)"
  replace: "f_reference = min(2.0 * f_motion, 0.5 * rate)"
  tests: [tests/identify/test_residuals.py]
- name: band-test-reference-dof-halved
  class: bands
  file: oed/identify/residuals.py
  find: "dof_reference = 2 * max(bands.reference_bins, 1)"
  replace: "dof_reference = max(bands.reference_bins, 1)"
  tests: [tests/identify/test_residuals.py]
- name: band-test-motion-dof-halved
  class: bands
  file: oed/identify/residuals.py
  find: "p_band = stats.f.sf(ratio, 2 * bands.motion_bins, dof_reference)"
  replace: "p_band = stats.f.sf(ratio, bands.motion_bins, dof_reference)"
  tests: [tests/identify/test_residuals.py]
# time origin
- name: drift-from-the-clock
  class: time-origin
  file: oed/model/effects/drift.py
  find: "return np.eye(6)[None, :, :] * (ctx.t - ctx.t0)[:, None, None]"
  replace: "return np.eye(6)[None, :, :] * ctx.t[:, None, None]"
  tests: [tests/model/test_effects.py, tests/identify/test_estimate.py]
