"""PSRL's posterior draw, ``draw = johnk`` against ``gamma``, side by side in one process
(issue "Exploration at scale", item 3).

1. The draw alone: the Dirichlet weights of every (s, a) of 10 runs' posteriors on DeepSea 50
   (2,501 states) and 100 (10,001), the counts those runs hold after 300 episodes of PSRL
   (visited and unvisited pairs as a run meets them), one jitted call, best of 20 after the
   compiling one.
2. End to end: ``speed.at_scale.planner_rows`` (seconds per episode of 10 runs, no metrics,
   from the empty posterior), as ``pgexplore bench --only planners`` reads them.

    python benchmarks/psrl_draw.py [--out benchmarks/results-DATE-psrl-draw.json]
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.algorithms import RunConfig, prepare
from pgexplore.engine.driver import advance, initial_states, run_keys
from pgexplore.methods.value.dirichlet import dirichlet
from pgexplore.methods.value.psrl import posterior, real_slots
from pgexplore.speed.at_scale import planner_rows

RUNS, WARM_EPISODES, CALLS = 10, 300, 20


def posterior_conc(size: int):
    """(R, S, A, J) concentrations of 10 PSRL runs' posteriors after WARM_EPISODES episodes."""
    program = prepare(RunConfig(mdp=f"deepsea:size={size}", algorithm="psrl", runs=RUNS,
                                episodes=WARM_EPISODES, metrics=False))
    states, _ = advance(program, initial_states(program, RUNS), run_keys(0, range(RUNS)), 0,
                        WARM_EPISODES)
    env, own = program.params.env, program.params.own.extra
    st = states.own
    post = jax.vmap(lambda t, v, r: posterior(t, v, r, real_slots(env), program.static.n_states,
                                              own))(st.extra.trans, st.visits, st.extra.reward_sum)
    conc = jnp.concatenate([post.slots, post.elsewhere[..., None]], axis=-1)
    return conc, float(jnp.mean(st.visits > 0))


def time_draw(conc, draw: str) -> float:
    f = jax.jit(jax.vmap(lambda k, c: dirichlet(k, c, draw)))
    keys = jax.random.split(jax.random.key(0), conc.shape[0])
    f(keys, conc).block_until_ready()
    walls = []
    for _ in range(CALLS):
        t0 = time.perf_counter()
        f(keys, conc).block_until_ready()
        walls.append(time.perf_counter() - t0)
    return min(walls)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out")
    args = ap.parse_args()
    rows = []
    for size in (50, 100):
        conc, visited = posterior_conc(size)
        walls = {d: time_draw(conc, d) for d in ("gamma", "johnk")}
        rows.append({"row": f"draw alone deepsea:size={size}", "visited_share": visited,
                     "pairs": int(np.prod(conc.shape[:-1])),
                     **{f"{d}_ms": 1000 * w for d, w in walls.items()},
                     "ratio": walls["gamma"] / walls["johnk"]})
        print(rows[-1], flush=True)
    for draw in ("gamma", "johnk"):
        for r in planner_rows(methods=("psrl",), draw=draw):
            rows.append({"row": r["workload"], "ms_per_episode": r["ms_per_episode"],
                         "compile_s": r["compile_s"]})
            print(rows[-1], flush=True)
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"rows": rows, "jax": jax.__version__}, f, indent=1)


if __name__ == "__main__":
    main()
