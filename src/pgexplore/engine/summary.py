"""Host-side float64 results of finished runs: final errors, greedy optimality, solved runs."""

from __future__ import annotations

import numpy as np

from pgexplore.engine.records import regret_curve
from pgexplore.exact import optimal_actions
from pgexplore.exact.solver import solver

# ``solved``: a run whose final error is at most this share of V*(rho) (issue targets,
# benchmark "calls to solve").
SOLVED_SHARE = 0.1


def greedy_optimal(theta: np.ndarray, acts: list[list[int]], relevant: np.ndarray) -> bool:
    """Whether the greedy policy of ``theta`` is optimal where it matters: in every relevant
    state the largest logit is unique and belongs to an optimal action. (theta = 0 ties every
    action, so it is not optimal, whichever action argmax would pick.)"""
    for s in np.flatnonzero(relevant):
        best = np.flatnonzero(theta[s] == theta[s].max())
        if best.size != 1 or best[0] not in acts[s]:
            return False
    return True


def summarize(program, states) -> dict:
    """Final errors, greedy optimality, whether each run is solved (final err_rho <=
    SOLVED_SHARE V*(rho)), the counters, and the method's own entries (``Method.summary``)."""
    own = states.own
    if program.static.setting == "finite":
        return _summarize_finite(program, states)
    mdp, g, method = program.mdp, program.gamma, program.static.method
    thetas = np.asarray(method.table(own), np.float64)
    pis = [method.final_policy(t) for t in thetas]
    V, Q, d_star = program.optimum.V, program.optimum.Q, program.optimum.d  # from ``prepare``
    sol = solver(mdp)
    values = [float(program.rho @ sol.policy_values(pi, g, V0=V)) for pi in pis]
    acts = optimal_actions(Q)
    relevant = (d_star > 0) & ~np.asarray(mdp.terminal)
    v_star = float(program.rho @ V)
    final_error = [v_star - v for v in values]
    out = {"final_error": final_error,
           "greedy_optimal": [greedy_optimal(theta, acts, relevant) for theta in thetas],
           "solved": [bool(e <= SOLVED_SHARE * v_star) for e in final_error],
           "sampling_calls": np.asarray(own.counters.resets).tolist(),
           "decision_epochs": np.asarray(own.counters.steps).tolist()}
    out.update(method.summary(program, own))
    return out


def _summarize_finite(program, states) -> dict:
    """The finite setting's summary: the final error is the last episode's, V*_0(rho) -
    V^{pi_K}_0(rho) of the plan it executed, as its metric computed it (float32; the loop
    keeps it in ``metric_v``; NaN with the metrics off); ``greedy_optimal``: that plan
    attains V*_0(rho) within 1e-5 of max(1, V*_0(rho)) (a plan's rules are not one table)."""
    own = states.own
    v_star = float(program.rho @ program.optimum.V)
    final_error = [v_star - float(v) if program.metrics.on else float("nan")
                   for v in np.asarray(states.metric_v)[:, 0]]
    tol = 1e-5 * max(1.0, abs(v_star))
    out = {"final_error": final_error,
           "greedy_optimal": [bool(e <= tol) for e in final_error],
           "solved": [bool(e <= SOLVED_SHARE * v_star) for e in final_error],
           "sampling_calls": np.asarray(own.counters.resets).tolist(),
           "decision_epochs": np.asarray(own.counters.steps).tolist()}
    out.update(program.static.method.summary(program, own))
    return out


def finish_curves(curves: dict) -> dict:
    """The records of ``advance`` joined over a whole run, with the regret (5.12) summed from
    its terms (``regret_curve``) in place of the terms."""
    out = dict(curves)
    out["regret"] = regret_curve(out.pop("regret_term"))
    return out
