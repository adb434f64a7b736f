"""Algorithm 5's records on the host: per step d-hat^n, K^n and the exact records of
``methods.explore.exact_records`` (visitation of pi~^n, simulated mu^n, inner ratio, frontier,
deep-third mass), and the calls and steps spent per exploration step."""

from __future__ import annotations

import numpy as np

from pgexplore.methods.explore.exact_records import exploration_records
from pgexplore.methods.explore.pieces import Pool


def summary(program, states, inner) -> dict:
    """The ``exploration`` entry of a run's summary; ``inner``: the method's inner reward (its
    inner MDPs add the bonus to r where ``inner.adds_reward``, as PC-PG's do)."""
    own = program.params.own
    return {"exploration": exploration_records(
        program.mdp, program.gamma, np.asarray(states.ensemble, np.float64),
        np.asarray(states.members), np.asarray(states.k_hist), np.asarray(states.dhat_hist),
        float(own.visit_prob), float(own.explore_beta), pooled=isinstance(program.static.own.pool, Pool),
        bonus=float(own.bonus) if inner.adds_reward else None)}


def exploration_costs(program, curves: dict) -> dict:
    """Calls to the real model and decision epochs spent in each exploration step of Alg 5
    (Visit estimates plus inner episodes), and in the final optimization, per run."""
    phase = program.schedule.own["phase"]
    N = program.static.own.steps
    ends = [int(np.flatnonzero(phase == n)[-1]) for n in range(N)] + [phase.size - 1]
    calls = curves["calls"][:, ends].astype(np.int64)
    steps = curves["steps"][:, ends].astype(np.int64)
    diff = lambda a: np.diff(np.concatenate([np.zeros((a.shape[0], 1), a.dtype), a], 1), axis=1)  # noqa: E731
    return {"calls_per_step": diff(calls)[:, :N].tolist(), "steps_per_step": diff(steps)[:, :N].tolist(),
            "final_calls": diff(calls)[:, N].tolist(), "final_steps": diff(steps)[:, N].tolist()}


def results(program, states, curves: dict, summary: dict) -> tuple[dict, dict]:
    """(summary entries, final.npz arrays) of a finished run in a results directory."""
    exploration = {**summary["exploration"], **exploration_costs(program, curves)}
    arrays = {"ensemble": np.asarray(states.ensemble), "dhat": np.asarray(states.dhat_hist),
              "K": np.asarray(states.k_hist), "mu_exact": np.asarray(exploration["mu_exact"])}
    return {"exploration": exploration}, arrays
