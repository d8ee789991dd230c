"""Physically consistent inertial parameters: the pseudo-inertia, and the projection onto the
consistent set.

:func:`physically_consistent` projects an estimate whose pseudo-inertia is not positive
semidefinite (negative mass, violated triangle inequalities) onto the consistent set,
in the metric of the information matrix, through a log-Cholesky parameterisation of
the pseudo-inertia (Rucker & Wensing 2022) solved with CasADi and Ipopt.
With a shape prior (:mod:`oed.identify.shape_prior`) the projection also keeps the body inside the
object's solid.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from functools import cache

import casadi as ca
import numpy as np

from oed import interrupt
from oed.model.wrench import inertia_matrix, physical_from_parameters

log = logging.getLogger("oed")


def pseudo_inertia(pi) -> np.ndarray:
    """4×4 pseudo-inertia J = [[½ tr(I_o) 1 − I_o, m c], [m cᵀ, m]] of π; J ⪰ 0 ⟺ physically consistent."""
    pi = np.asarray(pi, dtype=float)
    inertia_o = inertia_matrix(pi[4:10])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia_o) * np.eye(3) - inertia_o
    J[:3, 3] = J[3, :3] = pi[1:4]
    J[3, 3] = pi[0]
    return J


def is_physical(pi) -> bool:
    """Mass > 0 and the pseudo-inertia positive semidefinite (the triangle inequalities included)."""
    J = pseudo_inertia(pi)
    return bool(pi[0] > 0 and np.linalg.eigvalsh(J / max(abs(pi[0]), 1e-12)).min() >= -1e-12)


def _pi_from_cholesky(u):
    """π (10,) CasADi from the 10 log-Cholesky numbers of J = U Uᵀ (U upper triangular, exp diagonal)."""
    U = ca.SX.zeros(4, 4) if isinstance(u, ca.SX) else ca.MX.zeros(4, 4)
    for i in range(4):
        U[i, i] = ca.exp(u[i])
    for k, (i, j) in enumerate([(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]):
        U[i, j] = u[4 + k]
    J = U @ U.T
    sigma = J[:3, :3]
    inertia_o = ca.trace(sigma) * ca.DM.eye(3) - sigma
    return ca.vertcat(J[3, 3], J[0, 3], J[1, 3], J[2, 3], inertia_o[0, 0], inertia_o[0, 1],
                      inertia_o[1, 1], inertia_o[0, 2], inertia_o[1, 2], inertia_o[2, 2])


def _cholesky_start(pi: np.ndarray, mass_floor: float) -> np.ndarray:
    J = pseudo_inertia(pi)
    values, vectors = np.linalg.eigh(J)
    scale = max(values.max(), mass_floor)
    J = (vectors * np.maximum(values, 1e-6 * scale)) @ vectors.T
    if J[3, 3] < mass_floor:
        J[3, 3] = mass_floor + J[3, :3] @ np.linalg.solve(J[:3, :3], J[:3, 3])
    flip = np.eye(4)[::-1]
    L = np.linalg.cholesky(flip @ J @ flip)
    U = flip @ L @ flip
    return np.r_[np.log(np.diag(U)), U[0, 1], U[0, 2], U[0, 3], U[1, 2], U[1, 3], U[2, 3]]


@cache
def _consistent_solver(mass_fixed: bool, shape_rows: int = 0) -> tuple[ca.Function, ca.Function]:
    """The projection NLP, built once per structure: (Ipopt solver of u given π̂, scale, F, shape
    rows G, π(u)).

    Constraints: the mass (when fixed), then ``G π ≥ 0`` for a shape prior of ``shape_rows`` rows
    (tr(Q_i J(π)), :mod:`oed.identify.shape_prior`).
    """
    u = ca.SX.sym("u", 10)
    pi_hat, scale = ca.SX.sym("pi_hat", 10), ca.SX.sym("scale", 10)
    F = ca.SX.sym("F", 10, 10)
    G = ca.SX.sym("G", shape_rows, 10)
    pi = _pi_from_cholesky(u)
    d = (pi - pi_hat) * scale
    constraints = ca.vertcat(*([pi[0] - pi_hat[0]] if mass_fixed else []), G @ pi)
    nlp = {"x": u, "p": ca.vertcat(pi_hat, scale, ca.vec(F), ca.vec(G)), "f": 0.5 * ca.dot(d, F @ d),
           "g": constraints}
    solver = ca.nlpsol("consistent", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False,
                                                   "ipopt.sb": "yes", "ipopt.max_iter": 500,
                                                   "ipopt.tol": 1e-12})
    return solver, ca.Function("pi", [u], [pi])


#: Ipopt's statuses of a projection that converged (the boundary's flat direction ends with the last).
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")


def physically_consistent(pi_hat: np.ndarray, information: np.ndarray,
                          mass: float | None = None, shape_rows: np.ndarray | None = None,
                          interior: np.ndarray | None = None,
                          on_stop: Callable[[str], None] | None = None) -> np.ndarray:
    """The consistent π closest to π̂ in the metric of ``information`` (10, 10).

    Minimises ``(π − π̂)ᵀ F (π − π̂)`` over π = π(J), J = U Uᵀ ⪰ 0 (log-Cholesky), with Ipopt.
    A known ``mass`` is held fixed. ``shape_rows`` (k ≤ 3, 10): a shape prior, ``G π ≥ 0``
    (:func:`oed.identify.shape_prior.constraint_rows`: the mass inside the solid); ``interior``: a
    π strictly inside it (the uniform solid), a second start when the first does not converge.
    Every u is a body, so the result is physical whatever Ipopt's status; when it stops short of
    converging (a projection onto the boundary drives a log-diagonal to −∞), the closest point
    found that satisfies the prior is approximate: ``on_stop(status)`` is told (Ipopt's word), or
    without it a warning is logged.
    """
    pi_hat = np.asarray(pi_hat, dtype=float)
    if mass is not None:
        pi_hat = np.r_[mass, pi_hat[1:]]
    F = 0.5 * (information + information.T)
    scale = np.sqrt(np.maximum(np.diag(F), 1e-300))
    Fn = F / np.outer(scale, scale)
    G = np.zeros((0, 10)) if shape_rows is None else np.asarray(shape_rows, dtype=float).reshape(-1, 10)
    # each row scaled by its largest entry (the mass's, 1 − cᵀAc, or an inertia's): values of order m
    G = G / np.maximum(np.abs(G).max(axis=1, keepdims=True), 1e-300)
    solver, to_pi = _consistent_solver(mass is not None, len(G))
    mass_floor = 1e-6 * max(abs(pi_hat[0]), 1e-3)
    bounds = {"lbg": np.r_[[0.0] if mass is not None else [], np.zeros(len(G))],
              "ubg": np.r_[[0.0] if mass is not None else [], np.full(len(G), np.inf)]}
    parameters = np.r_[pi_hat, scale, Fn.reshape(-1, order="F"), G.reshape(-1, order="F")]
    starts = [pi_hat] + ([np.asarray(interior, dtype=float)] if interior is not None and len(G) else [])
    found = []  # (violation of the prior, objective, π, status) per start
    for start in starts:
        solution = solver(x0=_cholesky_start(start, mass_floor), p=parameters,
                          lbx=np.r_[np.full(4, -30.0), np.full(6, -np.inf)],
                          ubx=np.r_[np.full(4, 30.0), np.full(6, np.inf)], **bounds)
        interrupt.check()  # Ipopt ends its run on Ctrl-C and returns: stop here
        status = solver.stats()["return_status"]
        pi = np.asarray(to_pi(solution["x"])).reshape(-1)
        violation = float(max(0.0, -(G @ pi).min())) if len(G) else 0.0
        found.append((violation > 1e-6 * max(abs(pi[0]), 1e-12), float(solution["f"]), pi, status))
        if status in CONVERGED and not found[-1][0]:
            break
    _, _, pi, status = min(found, key=lambda item: (item[0], item[1]))
    if status not in CONVERGED and on_stop is not None:
        on_stop(status)
    elif status not in CONVERGED:
        logging.getLogger("oed").warning("consistent projection stopped with %s: the body is physical, "
                                         "its distance to the estimate approximately least", status)
    return pi


def projection_notes(stops: dict) -> list[str]:
    """One note (and one warning) for the projections of a run that did not converge, ``stops``: label
    → (Ipopt's status, the fit's mass); what was reported instead. [] when all converged."""
    if not stops:
        return []
    status = ", ".join(sorted({s for s, _ in stops.values()}))
    labels = " and ".join(f"'{label}'" for label in stops)
    note = (f"the projection of the {labels} object onto physical bodies did not converge (Ipopt: "
            f"{status}): the object reported there is the last iterate, a physical body only "
            "approximately the closest to the fit (a fit far outside the physical set, such as one of a "
            "negative mass, has its closest body on the set's boundary); quantities the data do not "
            "determine are marked so")
    logging.getLogger("oed").warning(note)
    return [note]


# --- physical quantities with their uncertainty ---------------------------------------------

def physical_covariance(pi: np.ndarray, pi_covariance: np.ndarray,
                        pi_null: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """[m, c (3), I_c: xx, xy, yy, xz, yz, zz] with its covariance (delta method) and what the log cannot see.

    Returns (values (10,), covariance (10, 10), unseen (10,) bool): a quantity is unseen when
    its gradient has a component along a direction of π the log does not determine
    (``pi_null``, :attr:`Fit.pi_null`), so its variance is unbounded, not the covariance's.
    """
    def physical(p):
        m, c, inertia = physical_from_parameters(p)
        return np.r_[m, c, inertia[0, 0], inertia[0, 1], inertia[1, 1], inertia[0, 2], inertia[1, 2],
                     inertia[2, 2]]

    values = physical(pi)
    J = np.empty((10, 10))
    for j in range(10):
        h = 1e-6 * max(abs(pi[j]), 1e-6)
        up, down = pi.copy(), pi.copy()
        up[j] += h
        down[j] -= h
        J[:, j] = (physical(up) - physical(down)) / (2 * h)
    unseen = np.zeros(10, dtype=bool)
    if pi_null is not None and pi_null.size:
        directions = pi_null / np.maximum(np.linalg.norm(pi_null, axis=0), 1e-300)
        along = np.abs(J @ directions)
        scale = np.linalg.norm(J, axis=1)[:, None] + 1e-300
        unseen = np.any(along > 1e-6 * scale, axis=1)
    return values, J @ pi_covariance @ J.T, unseen
