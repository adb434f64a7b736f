"""Where PSRL's episode goes at 2,501 states, and the floor of its H-step plan on this machine
(issue "Exploration at scale": PSRL's planning at most 10 ms an episode at 2,501 states).

1. The engine's episode (``speed.at_scale.planner_rows``: 10 runs in one batch, 50 episodes a
   call, no metrics, the best of the timed calls) as it is, with the plan replaced by a
   constant of its shape, with the posterior draw replaced by the posterior mean, and with
   both: what each part costs, by ablation (each variant compiled afresh).
2. The plan alone: ``psrl.backward_plan`` under ``vmap`` for 10 runs (H = 153 backward steps
   over S A (K + 1) = 10,004 successor entries a run), jitted with pgexplore's compile
   options, against the same recursion as a compiled plain loop (Numba, a benchmark-only
   dependency: ``pip install numba``; the row is skipped without it), both on one core.

    python benchmarks/psrl_plan_floor.py [--out benchmarks/results-DATE-psrl-plan-floor.json]
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.algorithms import RunConfig, prepare
from pgexplore.engine import placement
from pgexplore.methods.value import psrl
from pgexplore.runtime import program_options
from pgexplore.speed.at_scale import planner_rows

SIZE, RUNS, CALLS = 50, 10, 7


def _no_plan(weights, succ, r, env, H):
    return jnp.broadcast_to(r, (H, *r.shape)) + 0.0 * weights[..., 0]


def _mean_model(key, post, n_states, draw):
    conc = jnp.concatenate([post.slots, post.elsewhere[..., None]], axis=-1)
    return (conc / conc.sum(-1, keepdims=True), jnp.zeros(post.elsewhere.shape, jnp.int32),
            post.mean)


def ablation() -> dict:
    """ms per episode of the engine's PSRL episode with parts replaced."""
    plan, model = psrl.backward_plan, psrl.sample_model
    out = {}
    for name, (p, m) in {"episode": (plan, model), "no plan": (_no_plan, model),
                         "no draw": (plan, _mean_model), "neither": (_no_plan, _mean_model)}.items():
        psrl.backward_plan, psrl.sample_model = p, m
        placement.chunk_program.cache_clear()
        jax.clear_caches()
        try:
            out[name] = planner_rows(methods=("psrl",), sizes=(SIZE,))[0]["ms_per_episode"]
        finally:
            psrl.backward_plan, psrl.sample_model = plan, model
    placement.chunk_program.cache_clear()
    return out


def _inputs():
    program = prepare(RunConfig(mdp=f"deepsea:size={SIZE}", algorithm="psrl", runs=RUNS,
                                episodes=5, metrics=False))
    env = program.params.env
    S, A, K = env.succ.shape
    rng = np.random.default_rng(0)
    w = rng.dirichlet(np.ones(K + 1), size=(RUNS, S, A)).astype(np.float32)
    elsewhere = rng.integers(0, S, size=(RUNS, S, A, 1))
    succ = np.concatenate([np.broadcast_to(np.asarray(env.succ), (RUNS, S, A, K)), elsewhere],
                          axis=-1).astype(np.int32)
    r = rng.random((RUNS, S, A)).astype(np.float32)
    return env, program.static.max_horizon, w, succ, r


def _best_ms(f) -> float:
    f()
    walls = []
    for _ in range(CALLS):
        t0 = time.perf_counter()
        f()
        walls.append(time.perf_counter() - t0)
    return 1000 * min(walls)


def plan_alone() -> dict:
    env, H, w, succ, r = _inputs()
    jitted = jax.jit(jax.vmap(lambda w, j, r: psrl.backward_plan(w, j, r, env, H)),
                     compiler_options=program_options() or None)
    args = tuple(jnp.asarray(x) for x in (w, succ, r))
    ours = np.asarray(jitted(*args))
    out = {"H": H, "entries_per_run": int(np.prod(succ.shape[1:])),
           "jax_ms": _best_ms(lambda: jax.block_until_ready(jitted(*args)))}
    try:
        import numba
    except ImportError:
        return out | {"numba_ms": None}

    @numba.njit(fastmath=False)
    def loop(w, succ, r, terminal, H, gamma, stages):
        R, S, A, J = w.shape
        for i in range(R):
            V, nxt = np.zeros(S, np.float32), np.empty(S, np.float32)
            for k in range(H):
                for s in range(S):
                    best = -np.inf
                    for a in range(A):
                        ahead = np.float32(0.0)
                        for j in range(J):
                            ahead += w[i, s, a, j] * V[succ[i, s, a, j]]
                        q = r[i, s, a] + gamma * ahead
                        stages[i, k, s, a] = q
                        best = max(best, q)
                    nxt[s] = 0.0 if terminal[s] else best
                V, nxt = nxt, V

    stages = np.empty((w.shape[0], H, *w.shape[1:3]), np.float32)
    terminal, gamma = np.asarray(env.terminal), np.float32(env.gamma)
    ms = _best_ms(lambda: loop(w, succ, r, terminal, H, gamma, stages))
    return out | {"numba_ms": ms, "numba_version": numba.__version__,
                  "max_difference": float(np.abs(stages - ours).max())}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out")
    args = ap.parse_args()
    result = {"size": SIZE, "runs": RUNS, "episode_ms": ablation(), "plan": plan_alone()}
    print(json.dumps(result, indent=1))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
