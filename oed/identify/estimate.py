"""Estimating the object (and the effects) from a log: weighted least squares with covariance.

The logged wrench is ``Ỹ(θ) π + b + ḃ (t − t₀)`` (:mod:`oed.model.effects`): linear in the
object's π and in the additive effects, nonlinear in the transforms' θ. :func:`fit`
solves it by Gauss–Newton on θ with π, b, ḃ re-solved by weighted least squares at
every step (variable projection), the sensitivities to θ by central differences of
the effect chain, each step damped à la Levenberg–Marquardt. Weights are 1/σ² per
channel, σ the residual's own RMS (feasible generalised least squares), so an axis with a
large model error does not dominate.

The covariance is ``κ (Jᵀ W J)⁻¹``, J the Jacobian of all parameters, inflated by the
residual's integrated autocorrelation time κ (samples): real sensors low-pass filter
their output, so N correlated samples carry the information of about N/κ independent
ones.

"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from oed.identify.residuals import integrated_autocorrelation_time
from oed.model.effects import ADDITIVE_ORDER, EFFECTS, TRANSFORM_ORDER, Context, apply_transforms
from oed.model.wrench import N_PARAMETERS, regressor_samples

#: Gauss–Newton stops when the relative decrease of the weighted loss falls below this.
LOSS_TOLERANCE = 1e-8
MAX_ITERATIONS = 25
#: Levenberg–Marquardt damping of the transforms' steps: start, floor, tries per iteration.
INITIAL_DAMPING = 1e-3
MIN_DAMPING = 1e-9
DAMPING_TRIES = 8
#: Eigenvalues of the normalised normal matrix below this × the largest count as zero.
RANK_TOLERANCE = 1e-12
#: A regressor column whose norm is below this × the largest is rounding noise (a still log's
#: ω from forward kinematics is 1e-15, not zero): :func:`regressor_of` zeroes it.
COLUMN_FLOOR = 1e-10


def regressor_of(omega: np.ndarray, domega: np.ndarray, specific_force: np.ndarray) -> np.ndarray:
    """The regressor Y (M, 6, 10) of a log's motion, columns at rounding level set to zero.

    Least squares normalises its columns, which would blow rounding noise (a still log's ω of
    1e-15 rad/s) up into information; such a column carries none.
    """
    Y = regressor_samples(omega, domega, specific_force, np.zeros_like(omega))
    norms = np.sqrt(np.einsum("mcp,mcp->p", Y, Y))
    Y[:, :, norms <= COLUMN_FLOOR * max(norms.max(), 1e-300)] = 0.0
    return Y


@dataclass(frozen=True)
class Regression:
    """The data of one estimation: regressor Y (M, 6, 10), wrench (M, 6), rows used (M,) bool.

    ``mass``: a known mass (kg) held fixed, or None to estimate it.
    """

    Y: np.ndarray
    wrench: np.ndarray
    rows: np.ndarray
    ctx: Context
    mass: float | None = None


@dataclass(frozen=True)
class Fit:
    """An estimate: π (10,), the effects' parameters, the prediction on every grid time, statistics.

    ``linear``/``transforms``: effect name → θ; ``sigma`` (6,) the channel weights' σ (N, N·m);
    ``covariance`` of ``[π (or π without m), additive θ, transform θ]`` in that order (the
    pseudo-inverse: directions the log does not see get no variance there, and are listed in
    ``pi_null``, (10, k), the π part of those directions);
    ``pi_covariance`` (10, 10) (zero row/column for a known mass); ``pi_information`` (10, 10) the
    information of π with every effect's parameters held at their values (the π block of the
    κ-deflated normal matrix; zero row/column for a known mass): (π − π̂)ᵀ I (π − π̂) is how much
    the loss grows when π alone moves, the effects kept, as the report's prediction of a projected
    π keeps them; ``kappa`` the autocorrelation inflation; ``loss`` Σ r²/σ² over the rows used.
    """

    effects: tuple[str, ...]
    pi: np.ndarray
    linear: dict
    transforms: dict
    prediction: np.ndarray
    sigma: np.ndarray
    covariance: np.ndarray
    pi_covariance: np.ndarray
    pi_null: np.ndarray
    kappa: float
    loss: float
    iterations: int
    layout: dict = field(default_factory=dict)  # name ("pi" or an effect) → slice of ``covariance``
    #: ``covariance`` with the transforms' priors (:meth:`Effect.prior_std`) combined: the inverse of
    #: the data's information plus the priors' (None: no prior, the same as ``covariance``)
    posterior_covariance: np.ndarray | None = None
    pi_information: np.ndarray | None = None

    def parameter_std(self, name: str) -> np.ndarray:
        """Standard deviations of the parameters θ of an effect (or of π without a known mass), from
        the data alone (what decides whether the data determine an effect)."""
        return np.sqrt(np.maximum(np.diag(self.covariance)[self.layout[name]], 0.0))

    def posterior_std(self, name: str) -> np.ndarray:
        """Standard deviations of an effect's θ with its prior combined (1/σ² = 1/σ_data² + 1/σ_prior²
        for a lone parameter): the uncertainty to report."""
        covariance = self.covariance if self.posterior_covariance is None else self.posterior_covariance
        return np.sqrt(np.maximum(np.diag(covariance)[self.layout[name]], 0.0))

    def residual(self, problem: Regression) -> np.ndarray:
        """Measured minus predicted wrench (M, 6) on every grid time."""
        return problem.wrench - self.prediction


def design_columns(problem: Regression, effects: tuple[str, ...], transforms: dict):
    """Columns (M, 6, p) of the linear parameters at θ, the target (M, 6) and the fixed part."""
    Yt = apply_transforms(problem.Y, transforms, problem.ctx)
    target = problem.wrench
    if problem.mass is not None:
        target = target - problem.mass * Yt[:, :, 0]
        Yt = Yt[:, :, 1:]
    blocks = [Yt] + [EFFECTS[n].columns(problem.ctx) for n in ADDITIVE_ORDER if n in effects]
    blocks += _free_columns(problem, transforms)
    return np.concatenate(blocks, axis=2), target


def _free_columns(problem: Regression, transforms: dict) -> list[np.ndarray]:
    """Columns of the transforms' own initial states (a mode already ringing when the log starts)."""
    blocks = []
    for name in TRANSFORM_ORDER:
        if name in transforms:
            columns = EFFECTS[name].free_columns(transforms[name], problem.ctx)
            if columns is not None:
                blocks.append(columns)
    return blocks


def whitened(X: np.ndarray, y: np.ndarray, rows, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Columns X (M, 6, p) and target y (M, 6) at ``rows``, whitened by σ (6,) per channel and
    flattened: (A (n·6, p), b (n·6,))."""
    w = 1.0 / sigma
    A = X[rows]
    if np.may_share_memory(A, X) or A.dtype != np.float64:  # a slice of rows is a view: weigh a copy
        A = A.astype(np.float64)
    A *= w[:, None]  # in place: the rows taken are already a copy of X's
    b = (y[rows] * w[None, :]).reshape(-1)
    return A.reshape(-1, X.shape[2]), b


def _weighted(problem: Regression, X: np.ndarray, y: np.ndarray, sigma: np.ndarray):
    """The problem's rows used, whitened (:func:`whitened`)."""
    return whitened(X, y, problem.rows, sigma)


def solve_normal(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least squares ``min ‖A x − b‖`` by column-normalised normal equations: (x, (AᵀA)⁺).

    Directions that the data do not determine (a rank deficiency, such as a gain common
    to all axes and the object's scale) get the minimum-norm solution in normalised
    columns.
    """
    return solve_normal_matrix(A.T @ A, A.T @ b)


def solve_normal_matrix(N: np.ndarray, v: np.ndarray,
                        column_norms: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``N x = v`` for a normal matrix N = AᵀA (p, p) and v = Aᵀb, as :func:`solve_normal`: (x, N⁺).

    ``column_norms`` (p,): the norms the columns are normalised by (default their own, √diag N).
    A fit to some blocks of a log passes those of every block, so that a column the fitted blocks
    barely hold (a mode's free response, which lives at the log's start, in a fit that leaves
    the start out) counts as the direction they do not determine, not as one to scale up.
    """
    d = np.sqrt(np.maximum(np.diag(N), 0.0)) if column_norms is None else np.array(column_norms, dtype=float)
    d[d == 0] = 1.0
    Nn = N / np.outer(d, d)
    values, vectors = np.linalg.eigh(Nn)
    keep = values > RANK_TOLERANCE * values.max()
    inverse = (vectors[:, keep] / values[keep]) @ vectors[:, keep].T
    return (inverse @ (v / d)) / d, inverse / np.outer(d, d)


def null_space(N: np.ndarray, first: int, count: int) -> np.ndarray:
    """Directions of parameters ``first … first + count`` that a normal matrix N = AᵀA does not see,
    in their units.

    The eigenvectors of the normalised N that :func:`solve_normal_matrix` leaves out,
    restricted to those parameters; a direction that barely involves them (less than 1e-3 of
    its normalised length) is not theirs and is dropped. Returns (count, k).
    """
    d = np.sqrt(np.maximum(np.diag(N), 0.0))
    d[d == 0] = 1.0
    values, vectors = np.linalg.eigh(N / np.outer(d, d))
    unseen = vectors[:, values <= RANK_TOLERANCE * values.max()][first:first + count]
    involved = np.linalg.norm(unseen, axis=0) > 1e-3
    return unseen[:, involved] / d[first:first + count, None]


def _full_pi(problem: Regression, beta: np.ndarray) -> np.ndarray:
    return beta[:N_PARAMETERS] if problem.mass is None else np.r_[problem.mass, beta[:N_PARAMETERS - 1]]


def _n_pi(problem: Regression) -> int:
    return N_PARAMETERS if problem.mass is None else N_PARAMETERS - 1


def pack_transforms(effects, transforms) -> tuple[list[str], np.ndarray]:
    names = [n for n in TRANSFORM_ORDER if n in effects]
    return names, (np.concatenate([transforms[n] for n in names]) if names else np.zeros(0))


def unpack_transforms(names, z, like: dict | None = None) -> dict:
    """z (packed θ) → name → θ; ``like``: transforms whose θ lengths to follow (an effect whose θ
    length varies, such as several modes), else each effect's ``size``."""
    out, i = {}, 0
    for n in names:
        size = len(like[n]) if like is not None else EFFECTS[n].size
        out[n] = z[i:i + size]
        i += size
    return out


def _evaluate(problem, effects, transforms, sigma):
    X, y = design_columns(problem, effects, transforms)
    A, b = _weighted(problem, X, y, sigma)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
        return X, y, np.zeros(A.shape[1]), np.inf  # a step into overflow: rejected by the caller
    beta, _ = solve_normal(A, b)
    r = b - A @ beta
    return X, y, beta, float(r @ r) + prior_loss(transforms)


def prior_loss(transforms: dict) -> float:
    """Σ (θ/σ_prior)² over the transforms that carry a prior (:meth:`Effect.prior_std`)."""
    total = 0.0
    for name, theta in transforms.items():
        std = EFFECTS[name].prior_std()
        if std is not None:
            total += float(np.sum((np.asarray(theta) / std) ** 2))
    return total


def _prior_rows(names, z: np.ndarray, n_linear: int, like: dict) -> tuple[np.ndarray, np.ndarray]:
    """Rows (k, n_linear + len z) and targets (k,) that add the priors to a Gauss–Newton step."""
    rows, targets, offset = [], [], n_linear
    for name in names:
        size, std = len(like[name]), EFFECTS[name].prior_std()
        if std is not None:
            for k in range(size):
                row = np.zeros(n_linear + len(z))
                row[offset + k] = 1.0 / std
                rows.append(row)
                targets.append(-z[offset - n_linear + k] / std)
        offset += size
    return np.array(rows).reshape(-1, n_linear + len(z)), np.array(targets)


def evaluate_loss(problem: Regression, effects: tuple[str, ...], transforms: dict,
                  sigma: np.ndarray) -> float:
    """Weighted loss Σ r²/σ² (plus the priors) at fixed transforms θ, the linear parameters solved."""
    return _evaluate(problem, effects, transforms, sigma)[3]


def rigid_prediction(problem: Regression, pi: np.ndarray) -> np.ndarray:
    return problem.Y @ pi


def _additive_prediction(problem: Regression, effects, beta, transforms: dict) -> np.ndarray:
    """The part of the prediction (M, 6) that the additive effects and the initial states add."""
    out = np.zeros_like(problem.wrench)
    i = _n_pi(problem)
    for n in ADDITIVE_ORDER:
        if n in effects:
            size = EFFECTS[n].size
            out += EFFECTS[n].columns(problem.ctx) @ beta[i:i + size]
            i += size
    for columns in _free_columns(problem, transforms):
        out += columns @ beta[i:i + columns.shape[2]]
        i += columns.shape[2]
    return out


def sensitivities(problem: Regression, names, z, rigid: np.ndarray, like: dict | None = None) -> np.ndarray:
    """∂(logged prediction)/∂z (M, 6, len z) by central differences of the transform chain.

    The chain's output before each effect is computed once; a perturbed effect then runs
    only itself and the effects after it (the flexible mode, the costly one, comes first).
    """
    columns = np.empty(rigid.shape + (len(z),))
    transforms = unpack_transforms(names, z, like)
    prefix, j = rigid, 0
    for position, name in enumerate(names):
        effect = EFFECTS[name]
        suffix = {n: transforms[n] for n in names[position + 1:]}
        for k, h in enumerate(effect.perturbation_for(transforms[name], problem.ctx)):
            up, down = transforms[name].copy(), transforms[name].copy()
            up[k] += h
            down[k] -= h
            ahead = apply_transforms(effect.transform(up, prefix, problem.ctx), suffix, problem.ctx)
            behind = apply_transforms(effect.transform(down, prefix, problem.ctx), suffix, problem.ctx)
            columns[:, :, j] = (ahead - behind) / (2 * h)
            j += 1
        prefix = effect.transform(transforms[name], prefix, problem.ctx)
    return columns


def _fix_gauge(problem: Regression, names: list[str], z: np.ndarray, like: dict | None = None) -> np.ndarray:
    """Without a known mass, a gain common to all six axes is the object's scale: keep the force
    gains' geometric mean at 1 (their θ = ln s sums to 0), so the mass takes a common force gain.

    Pinning the force gains, not all six, also keeps the fit from running off along the
    nearly flat valley of small force gains and a huge mass.

    ``S/k`` with ``k π`` logs the same wrench, so this moves along a direction the data cannot
    see (the least-squares π follows by itself) and keeps Gauss–Newton from wandering along it.
    """
    if problem.mass is not None or "scale" not in names:
        return z
    transforms = unpack_transforms(names, z.copy(), like)
    theta = transforms["scale"].copy()
    theta -= theta[:3].mean()
    transforms["scale"] = theta
    return pack_transforms(names, transforms)[1]


class _NormalEquations:
    """Levenberg–Marquardt steps of ``min ‖A x − b‖`` with the columns from ``first_damped`` on damped.

    Columns are normalised; the damping λ is added to the normalised diagonal of the damped
    block (the transforms' θ), so that a direction the data barely see is not followed far
    (a plain Gauss–Newton step can run along a nearly flat valley, such as the gauge of the
    gains against the object's scale, into absurd values).
    """

    def __init__(self, A: np.ndarray, b: np.ndarray, first_damped: int) -> None:
        self.N, self.v, self.first = A.T @ A, A.T @ b, first_damped

    def step(self, damping: float) -> np.ndarray:
        """The damped block's step for damping λ (relative to the normalised diagonal, which is 1)."""
        N = self.N.copy()
        index = np.arange(self.first, len(N))
        N[index, index] *= 1.0 + damping
        return solve_normal_matrix(N, self.v)[0][self.first:]


def fit(problem: Regression, effects: tuple[str, ...], sigma: np.ndarray,
        transforms: dict | None = None) -> Fit:
    """Fit π and the ``effects`` jointly (Gauss–Newton on the transforms); see the module doc.

    ``transforms``: starting θ of each transform effect (name → θ); every transform in
    ``effects`` needs one. ``sigma`` (6,): channel σ for the weights.
    """
    transforms = {n: np.asarray(v, dtype=float) for n, v in (transforms or {}).items() if n in effects}
    names, z = pack_transforms(effects, transforms)
    like = dict(transforms)
    z = _fix_gauge(problem, names, z, like)
    X, y, beta, loss = _evaluate(problem, effects, unpack_transforms(names, z, like), sigma)
    iterations, damping = 0, INITIAL_DAMPING
    for iterations in range(1, MAX_ITERATIONS + 1):  # noqa: B007 (the count is reported)
        if not names:
            break
        rigid = rigid_prediction(problem, _full_pi(problem, beta))
        S = sensitivities(problem, names, z, rigid, like)
        A, b = _weighted(problem, np.concatenate([X, S], axis=2), y, sigma)
        prior_rows, prior_targets = _prior_rows(names, z, X.shape[2], like)
        normal = _NormalEquations(np.vstack([A, prior_rows]), np.r_[b, prior_targets],
                                  first_damped=X.shape[2])
        improved = False
        for _ in range(DAMPING_TRIES):
            trial = _fix_gauge(problem, names, z + normal.step(damping), like)
            X_t, y_t, beta_t, loss_t = _evaluate(problem, effects, unpack_transforms(names, trial, like),
                                                 sigma)
            if loss_t < loss:
                improved = True
                damping = max(damping / 3.0, MIN_DAMPING)
                break
            damping *= 10.0
        if not improved:
            break
        decrease = (loss - loss_t) / max(loss, 1e-300)
        z, X, y, beta, loss = trial, X_t, y_t, beta_t, loss_t
        if decrease < LOSS_TOLERANCE:
            break
    transforms = unpack_transforms(names, z, like)
    return _finish(problem, effects, transforms, names, z, X, y, beta, loss, sigma, iterations)


def _finish(problem, effects, transforms, names, z, X, y, beta, loss, sigma, iterations) -> Fit:
    pi = _full_pi(problem, beta)
    rigid = rigid_prediction(problem, pi)
    prediction = (apply_transforms(rigid, transforms, problem.ctx)
                  + _additive_prediction(problem, effects, beta, transforms))
    S = sensitivities(problem, names, z, rigid, transforms) if names else np.zeros(X.shape[:2] + (0,))
    A, _ = _weighted(problem, np.concatenate([X, S], axis=2), y, sigma)
    whitened = ((problem.wrench - prediction)[problem.rows] / sigma)
    kappa = integrated_autocorrelation_time(whitened)
    normal = A.T @ A
    covariance = kappa * solve_normal_matrix(normal, np.zeros(len(normal)))[1]
    prior_rows, _ = _prior_rows(names, z, X.shape[2], transforms)
    posterior = None
    if len(prior_rows):  # the data's information (κ-deflated, as the covariance) plus the priors'
        information = normal / kappa + prior_rows.T @ prior_rows
        posterior = solve_normal_matrix(information, np.zeros(len(normal)))[1]
    n_pi = _n_pi(problem)
    unseen = null_space(normal, 0, n_pi)
    pi_cov = np.zeros((N_PARAMETERS, N_PARAMETERS))
    index = np.arange(N_PARAMETERS) if problem.mass is None else np.arange(1, N_PARAMETERS)
    pi_cov[np.ix_(index, index)] = covariance[:n_pi, :n_pi]
    pi_information = np.zeros((N_PARAMETERS, N_PARAMETERS))
    pi_information[np.ix_(index, index)] = normal[:n_pi, :n_pi] / kappa
    pi_null = np.zeros((N_PARAMETERS, unseen.shape[1]))
    pi_null[index] = unseen
    # covariance's order is design_columns' then the sensitivities': π, the additive effects, the
    # transforms' free-response columns (a mode already ringing), then each transform's θ
    linear, layout, i = {}, {"pi": slice(0, n_pi)}, n_pi
    for n in [n for n in ADDITIVE_ORDER if n in effects]:
        layout[n] = slice(i, i + EFFECTS[n].size)
        linear[n] = beta[layout[n]]
        i += EFFECTS[n].size
    if X.shape[2] > i:
        layout["free"] = slice(i, X.shape[2])
    i = X.shape[2]
    for n in names:
        layout[n] = slice(i, i + len(transforms[n]))
        i += len(transforms[n])
    return Fit(effects=tuple(effects), pi=pi, linear=linear, transforms=transforms, prediction=prediction,
               sigma=np.asarray(sigma, dtype=float), covariance=covariance, pi_covariance=pi_cov,
               pi_null=pi_null, kappa=kappa, loss=loss, iterations=iterations, layout=layout,
               posterior_covariance=posterior, pi_information=pi_information)


def channel_rms(residual: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """RMS (6,) of each channel of a residual (M, 6) over the rows used."""
    return np.sqrt(np.mean(residual[rows] ** 2, axis=0))


def noise_sigma(fit_: Fit, problem: Regression) -> np.ndarray:
    """Channel σ (6,) for the next weights: the residual RMS, floored at 1e-9 of the wrench's scale."""
    rms = channel_rms(fit_.residual(problem), problem.rows)
    scale = np.sqrt(np.mean(problem.wrench[problem.rows] ** 2, axis=0))
    return np.maximum(rms, 1e-9 * np.maximum(scale, 1e-12))
