"""PSRL's exact posterior (``elsewhere = all``) against the one-state stand-in (``one``): the
cost of an episode side by side in one process (issue "The finite-horizon setting", the
published form; ``config.PSRL_EXACT_ENTRIES`` is where ``auto`` switches).

Each row: milliseconds per episode of 10 runs in one batch, no metrics, from the posterior
those runs hold after 300 episodes (visited pairs are where the draw costs: Johnk's try is
rejected more often as a pair's count grows at a large prior mass), 50 episodes a call, the
best of 3 calls after the compiling one; at the default prior mass 0.01 and at rlberry's 1.

    python benchmarks/psrl_elsewhere.py [--out benchmarks/results-DATE-psrl-elsewhere.json]
"""

from __future__ import annotations

import argparse
import json
import time

import jax

from pgexplore.algorithms import RunConfig, prepare
from pgexplore.engine.driver import advance, initial_states, run_keys

RUNS, WARM, EPISODES, CALLS = 10, 300, 50, 3
SPECS = ("riverswim:n_states=12", "stochastic-chain:n_states=40",
         "combination-lock:horizon=11,layout_seed=0", "crossroads:depth=20,layout_seed=0",
         "deepsea:size=10,layout_seed=0")


def ms_per_episode(spec: str, elsewhere: str, mass: float) -> tuple[int, int, float]:
    """(states, S^2 A, ms per episode of RUNS runs) after WARM episodes."""
    program = prepare(RunConfig(mdp=spec, algorithm="psrl", runs=RUNS, episodes=WARM + EPISODES,
                                metrics=False, elsewhere=elsewhere, prior_mass=mass))
    keys = run_keys(0, range(RUNS))
    warm, _ = advance(program, initial_states(program, RUNS), keys, 0, WARM)
    jax.block_until_ready(warm)
    walls = []
    for _ in range(CALLS + 1):
        t0 = time.perf_counter()
        states, _ = advance(program, warm, keys, WARM, EPISODES)
        jax.block_until_ready(states.own)
        walls.append(time.perf_counter() - t0)
    S, A = program.mdp.n_states, program.mdp.n_actions
    return S, S * S * A, 1000 * min(walls[1:]) / EPISODES


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out")
    args = ap.parse_args()
    rows = []
    for spec in SPECS:
        for mass in (0.01, 1.0):
            row = {"row": spec, "prior_mass": mass}
            for elsewhere in ("one", "all"):
                S, entries, ms = ms_per_episode(spec, elsewhere, mass)
                row |= {"states": S, "s2a": entries, f"{elsewhere}_ms": ms}
            row["ratio"] = row["all_ms"] / row["one_ms"]
            rows.append(row)
            print(row, flush=True)
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"rows": rows, "runs": RUNS, "warm_episodes": WARM, "episodes": EPISODES,
                       "jax": jax.__version__}, f, indent=1)


if __name__ == "__main__":
    main()
