"""``solve``, ``graph`` and ``gradcheck``: the exact side of the command line."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.table import Table

from pgexplore.cli.common import (
    GammaOpt,
    MDPArg,
    OptionalMDPArg,
    app,
    finite,
    need_mdp,
    require,
    text_console,
    with_config_file,
)
from pgexplore.experiments.jsontext import strict_json

# Beyond this many states ``solve`` skips the exploitation coefficient unless asked
# (--coefficients): its S control problems cost about S times one sparse policy iteration
# (taxi, 500 states, 0.3 s; DeepSea 50, 2,501 states, 1 s; a random MDP of 2,000 states with
# 5 successors a pair 28 s: benchmarks/RESULTS.md, "The exact side").
COEFFICIENT_MAX_STATES = 3_000


def _names(m, kind: str) -> list[str]:
    names = getattr(m, f"{kind}_names", None)
    return list(names) if names is not None else [f"{kind[0]}{i}" for i in
                                                  range(m.n_states if kind == "state" else m.n_actions)]


@app.command()
@with_config_file
def solve(
    mdp: OptionalMDPArg = None,
    gamma: GammaOpt = None,
    coefficients: Annotated[bool | None, typer.Option(
        "--coefficients/--no-coefficients",
        help=f"the mismatch and exploitation coefficients and d* (default: all up to "
             f"{COEFFICIENT_MAX_STATES:,} states; beyond, d* and the mismatch only)")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="One JSON object on stdout.")] = False,
) -> None:
    """Solve an MDP exactly: V*, optimal actions, visitation and coefficients.

    Small dense MDPs by dense policy iteration; successor lists (a SparseMDP, or any MDP over
    32 states) by value iteration or sparse policy iteration, at any size."""
    from pgexplore.exact import control, optimal_actions, optimal_policy_uniform
    from pgexplore.exact.solver import solver
    from pgexplore.mdp.io import load_mdp

    m = load_mdp(need_mdp(mdp))
    g = m.resolve_gamma(gamma)
    V, Q = solver(m).optimal(g)
    acts = optimal_actions(Q)
    S = m.n_states
    skipped: dict[str, str] = {}
    d_star = mismatch = exploit = None
    if coefficients is False:
        for key in ("d_star", "mismatch_coefficient_uniform", "exploitation_coefficient"):
            skipped[key] = "--no-coefficients"
    else:
        d_star = solver(m).visitation(optimal_policy_uniform(Q), g, "start")
        mismatch = float(S * d_star.max())  # (3.6) with mu uniform: max_s d*(s) / (1/S)
        if coefficients or S <= COEFFICIENT_MAX_STATES:
            if S > COEFFICIENT_MAX_STATES:
                text_console(stderr=True).print(
                    f"exploitation coefficient: {S:,} control problems of up to {S:,} states "
                    "(time: about S^2 A K products, growing as S^2: a random MDP of 2,000 states "
                    "took 28 s on 2 cores; memory: 256 S floats, or one sparse LU of S states)")
            exploit = float(control.max_visitation(m, g, "start").sum())
        else:
            skipped["exploitation_coefficient"] = (
                f"{S:,} states > {COEFFICIENT_MAX_STATES:,}: {S:,} control problems "
                "(--coefficients computes it)")
    if as_json:
        out = {
            "mdp": getattr(m, "name", "mdp"), "gamma": g, "states": _names(m, "state"),
            "actions": _names(m, "action"), "V_star": V.tolist(), "Q_star": Q.tolist(),
            "optimal_actions": acts, "d_star": None if d_star is None else d_star.tolist(),
            "mismatch_coefficient_uniform": None if mismatch is None else finite(mismatch),
            "exploitation_coefficient": exploit, "skipped": skipped,
        }
        sys.stdout.write(json.dumps(strict_json(out), allow_nan=False) + "\n")
        return
    console = text_console()
    names, actions = _names(m, "state"), _names(m, "action")
    shown = range(min(S, 200))
    table = Table(title=f"{getattr(m, 'name', 'mdp')}: V* (normalized, (1.11)), gamma = {g:g}"
                        + (f" (the first 200 of {S:,} states; --json for all)" if S > 200 else ""))
    table.add_column("state")
    table.add_column("V*", justify="right")
    table.add_column("V*/(1-gamma)", justify="right")
    table.add_column("optimal actions")
    table.add_column("d*(s) from start", justify="right")
    for s in shown:
        label = names[s] + (" (terminal)" if m.terminal[s] else "")
        table.add_row(label, f"{V[s]:.6g}", f"{V[s] / (1 - g):.6g}",
                      ", ".join(actions[a] for a in acts[s]),
                      "-" if d_star is None else f"{d_star[s]:.4g}")
    console.print(table)
    start = np.asarray(m.start)
    parts = [f"V*(start) = {float(start @ V):.6g}"]
    if mismatch is not None:
        parts.append(f"mismatch coefficient (3.6), rho = start, mu uniform: {mismatch:.6g}")
    if exploit is not None:
        parts.append(f"exploitation coefficient (Def 3.11): {exploit:.6g}")
    console.print("   ".join(parts))
    for key, reason in skipped.items():
        console.print(f"skipped {key}: {reason}")


@app.command()
def graph(
    mdp: MDPArg,
    output: Annotated[Path, typer.Option("-o", "--output", help="FILE.dot, .svg, .png or .pdf")],
    max_states: Annotated[int, typer.Option(help="draw (.svg, .png, .pdf) at most this many "
                                                 "states; a .dot file is written at any size")] = 200,
) -> None:
    """Export the transition graph (Definition 1.10) as DOT or render it with Graphviz."""
    from pgexplore.mdp.graph import write_graph
    from pgexplore.mdp.io import load_mdp

    path = write_graph(load_mdp(mdp), output, max_states=max_states)
    typer.echo(f"wrote {path}")


@app.command()
@with_config_file
def gradcheck(
    mdp: OptionalMDPArg = None,
    gamma: GammaOpt = None,
    estimator: Annotated[str, typer.Option(help="reinforce | reinforce-baseline | actor-critic | "
                                                "nstep | td-lambda")] = "reinforce",
    theta_seed: Annotated[int | None, typer.Option(
        help="Draw theta ~ N(0, 1) from this seed (default: all logits 0, uniform pi).")] = None,
    sampling: Annotated[str, typer.Option(help="Reset distribution mu: start | uniform.")] = "start",
    episodes: Annotated[int, typer.Option(help="Independent one-trajectory estimates.")] = 10_000,
    horizon: Annotated[int | None, typer.Option(
        help="Trajectory length H (default: gamma^H < 1e-6).")] = None,
    beta: Annotated[float, typer.Option(help="Truncation beta of (4.10) in [0, 1].")] = 1.0,
    lambda_: Annotated[float, typer.Option("--lambda", help="Log-barrier weight lambda of (4.1).")] = 0.0,
    baseline: Annotated[str, typer.Option(help="reinforce-baseline: constant|running|critic.")] = "running",
    n: Annotated[int, typer.Option(help="n of the nstep estimator.")] = 3,
    td_lambda: Annotated[float, typer.Option(help="lambda of TD(lambda).")] = 0.9,
    critic: Annotated[str, typer.Option(help="Critic start: exact (V^pi) | zero.")] = "exact",
    literal: Annotated[bool, typer.Option(help="Drop the gamma^t weight: the thesis' printed, "
                                               "biased form of (4.10)/(4.12).")] = False,
    seed: Annotated[int, typer.Option(help="PRNG seed of the trajectories.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="One JSON object on stdout.")] = False,
) -> None:
    """Measure an estimator against the exact grad L_lambda (Assumption 3.8's C1, C2, moments)."""
    from pgexplore.estimators import EstimatorParams, EstimatorSpec
    from pgexplore.estimators.diagnostics import gradcheck as run_gradcheck
    from pgexplore.mdp.io import load_mdp

    mdp = need_mdp(mdp)
    require(sampling in ("start", "uniform"), f"--sampling {sampling!r} must be start or uniform")
    require(critic in ("exact", "zero"), f"--critic {critic!r} must be exact or zero")
    require(episodes >= 2, f"--episodes {episodes} must be at least 2")
    require(horizon is None or horizon >= 1, f"--horizon {horizon} must be at least 1")
    require(0.0 <= beta <= 1.0, f"--beta {beta} must lie in [0, 1]")
    require(math.isfinite(lambda_) and lambda_ >= 0, f"--lambda {lambda_} must be >= 0")
    require(0.0 <= td_lambda <= 1.0, f"--td-lambda {td_lambda} must lie in [0, 1]")
    require(seed >= 0, f"--seed {seed} must be a non-negative integer")
    require(theta_seed is None or theta_seed >= 0, f"--theta-seed {theta_seed} must be >= 0")
    m = load_mdp(mdp)
    spec = EstimatorSpec(name=estimator, baseline=baseline, n=n, discount_weight=not literal)
    params = EstimatorParams(beta=beta, lambda_=lambda_, td_lambda=td_lambda)
    theta = None
    if theta_seed is not None:
        theta = np.random.default_rng(theta_seed).normal(size=(m.n_states, m.n_actions))
    rep = run_gradcheck(m, spec, params, theta=theta, sampling=sampling, episodes=episodes,
                        horizon=horizon, seed=seed, critic=critic, gamma=gamma)
    if as_json:
        sys.stdout.write(json.dumps(strict_json(rep), allow_nan=False) + "\n")
        return
    exact, mean, se = (np.asarray(rep[k]) for k in ("exact", "mean", "stderr"))
    table = Table(title=f"{m.name}: {estimator} vs exact grad L_lambda ({episodes} episodes, "
                        f"H = {rep['horizon']}, mu = {sampling})")
    for col in ("state", "action", "exact", "mean", "stderr", "z"):
        table.add_column(col, justify="right")
    for s_ in range(m.n_states):
        for a in range(m.n_actions):
            z = (mean[s_, a] - exact[s_, a]) / se[s_, a] if se[s_, a] > 0 else 0.0
            table.add_row(m.state_names[s_], m.action_names[a], f"{exact[s_, a]:.4g}",
                          f"{mean[s_, a]:.4g}", f"{se[s_, a]:.2g}", f"{z:+.2f}")
    console = text_console()
    console.print(table)
    c2 = rep["C2_observed"]
    console.print(f"bias norm {rep['bias_norm']:.3g}   max |z| {rep['max_abs_z']:.2f}   "
                  f"C1 observed {rep['C1_observed']:.3g}   "
                  f"C2 observed {'n/a' if c2 is None else f'{c2:.3g}'}   "
                  f"second moment {rep['second_moment']:.3g}   "
                  f"real-model calls {rep['episodes']}, steps {rep['steps']}")


