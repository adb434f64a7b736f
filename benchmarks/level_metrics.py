"""The exact error of every episode on an acyclic MDP: one backward pass over its levels
(``engine.levels``, the ``levels`` metrics) against the warm-started sweeps (``sparse``), end
to end, side by side in one process.

Each row is one ``pgexplore.algorithms.run`` (what ``pgexplore run`` does, without the files)
of RUNS runs x EPISODES episodes with the error of every episode and the benchmark's regret
(``regret = full``), its wall including the compile, three ways in turn: ``levels`` (the
default on these MDPs), ``sparse`` (the program told the MDP has a cycle, as before
2026-12-25) and no metrics (the run's own cost). The two metric ways record the same runs;
the row gives the largest difference of their value curves. Then each MDP's accuracy: the
largest error of either way in any state against a float64 sparse solve, 3 random policies.

    python benchmarks/level_metrics.py [--out benchmarks/results-DATE-level-metrics.json]
"""

from __future__ import annotations

import argparse
import json
import time

from pgexplore.runtime import configure

RUNS, EPISODES = 4, 2000
ROWS = (("deepsea:size=50", "ucbvi"), ("deepsea:size=50", "optimistic-npg"),
        ("deepsea:size=100", "ucbvi"), ("deepsea:size=100", "optimistic-npg"),
        ("deepsea:size=50,deterministic=false", "ucbvi"))


def timed(spec: str, method: str, way: str):
    """(wall seconds, curves, the program's metric mode) of one run, ``way`` levels | sparse
    | off."""
    import numpy as np

    from pgexplore.algorithms import RunConfig, run
    from pgexplore.engine import program

    found = program.acyclic_levels
    if way == "sparse":
        program.acyclic_levels = lambda succ, prob: None
    try:
        cfg = RunConfig(mdp=spec, algorithm=method, runs=RUNS, episodes=EPISODES,
                        checkpoint_every=EPISODES, metrics=way != "off",
                        metrics_every=1 if way != "off" else None, regret="full")
        t0 = time.perf_counter()
        prog, _, curves = run(cfg)
        np.asarray(curves["value"])
        return time.perf_counter() - t0, curves, prog.static.metrics
    finally:
        program.acyclic_levels = found


def accuracy(spec: str, policies: int = 3) -> dict:
    """The largest |V - V^pi| over states of each way against a float64 sparse LU solve, for
    ``policies`` random policies (Dirichlet(1) rows, seed 0), from a cold start."""
    import jax.numpy as jnp
    import numpy as np
    import scipy.sparse as sp
    import scipy.sparse.linalg as spl

    from pgexplore.engine.levels import acyclic_levels, level_values
    from pgexplore.engine.metrics import sparse_values
    from pgexplore.engine.program import metric_sweeps
    from pgexplore.envs import from_spec
    from pgexplore.exact.solver import solver

    mdp = from_spec(spec)
    lists = solver(mdp).lists
    S, A, K = lists.succ.shape
    pis = np.random.default_rng(0).dirichlet(np.ones(A), size=(policies, S))
    exact = []
    for pi in pis:
        w = (pi[..., None] * lists.prob).reshape(-1)
        P = sp.csr_matrix((w, lists.succ.reshape(-1), np.arange(0, S * A * K + 1, A * K)),
                          shape=(S, S))
        exact.append(spl.spsolve(sp.eye(S, format="csc") - mdp.gamma * P.tocsc(),
                                 (1 - mdp.gamma) * (pi * lists.r).sum(-1)))
    f32 = (jnp.asarray(lists.succ, jnp.int32), jnp.asarray(lists.prob, jnp.float32),
           jnp.asarray(lists.r, jnp.float32), jnp.float32(mdp.gamma))
    pi32 = jnp.asarray(pis, jnp.float32)
    by_levels = level_values(jnp.asarray(acyclic_levels(lists.succ, lists.prob)), *f32, pi32)
    rho = jnp.zeros(S, jnp.float32).at[0].set(1.0)
    _, _, by_sweeps = sparse_values(*f32, pi32, rho, jnp.int32(0), jnp.zeros((policies, S)),
                                    metric_sweeps(mdp.gamma), truncated=False)
    return {"row": spec, "levels_max_error": float(np.abs(np.asarray(by_levels) - exact).max()),
            "sparse_max_error": float(np.abs(np.asarray(by_sweeps) - exact).max()),
            "max_abs_value": float(np.abs(exact).max())}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out")
    args = ap.parse_args()
    configure()  # the command line's host devices, as `pgexplore run` has them
    import numpy as np

    rows = []
    for spec, method in ROWS:
        walls, curves = {}, {}
        for way in ("levels", "sparse", "off"):
            walls[way], curves[way], mode = timed(spec, method, way)
            assert mode == way, (spec, way, mode)
        diff = float(np.max(np.abs(curves["levels"]["value"] - curves["sparse"]["value"])))
        row = {"row": spec, "method": method, "runs": RUNS, "episodes": EPISODES,
               "levels_s": walls["levels"], "sparse_s": walls["sparse"], "off_s": walls["off"],
               "speedup": walls["sparse"] / walls["levels"],
               "levels_metrics_s": walls["levels"] - walls["off"],
               "sparse_metrics_s": walls["sparse"] - walls["off"],
               "max_value_difference": diff}
        rows.append(row)
        print(json.dumps(row), flush=True)
    errors = [accuracy(spec) for spec in sorted({spec for spec, _ in ROWS})]
    for row in errors:
        print(json.dumps(row), flush=True)
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"runs": RUNS, "episodes": EPISODES, "rows": rows, "accuracy": errors}, f,
                      indent=1)


if __name__ == "__main__":
    main()
