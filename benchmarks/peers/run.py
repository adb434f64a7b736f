"""Conformance harness: rlberry-research's PSRL (Osband, Russo and Van Roy 2013, as
``rlberry_research.agents.psrl.PSRLAgent`` implements it) and pgexplore's ``psrl`` on the same
MDP, horizon H, discount, prior and budget, each episode scored by pgexplore's own criterion,
and printed side by side with 95% intervals.

Run in the harness's environment (``setup.sh``):

    .venv-peers/bin/python benchmarks/peers/run.py --seeds 20 --json benchmarks/peers/psrl.json

The common ground, and where the two differ by construction:

- **The MDP** is pgexplore's (its spec), handed to rlberry as ``pgexplore.gym.FiniteMDPEnv``
  with the rewards divided by max |r| (rlberry's reward posterior is a Beta on [0, 1]; the
  greedy policies, hence every measure below, do not change).
- **Known rewards** on both sides: pgexplore's ``rewards = known`` (its ``auto`` on an MDP
  without reward noise), and for rlberry a Beta prior concentrated on each pair's true reward
  (pseudo-counts 10^12 r and 10^12 (1 - r)), which its updates leave unchanged to 1e-9.
- **The prior**: Dirichlet(m/S) per (s, a) on both sides, m = ``--prior-mass`` (rlberry's
  default ``scale_prior_transition = 1/S`` is m = 1). pgexplore draws the mass of the states no
  draw has reached on one of them (``methods/value/psrl.py``), rlberry spreads it over all S.
- **Scoring** (the discounted setting): after each episode the greedy policy (ties split
  evenly) of the episode's plan at its first step, Q_0 for rlberry, evaluated exactly,
  err = V*(rho) - V^pi(rho) in the normalized convention (1.11); calls to solve
  (``experiments.measures.calls_to_solve``) and the regret (1.30) summed over the budget.
- **The finite setting** (``--setting finite``, gamma 1): rlberry's ``PSRLAgent`` and
  ``UCBVIAgent`` at ``gamma = 1`` against pgexplore's ``--setting finite``. Each episode's
  executed plan, the greedy rule of each step's Q_h (ties split evenly), is scored by its
  exact H-step value, err = V*_0(s0) - V^pi_0(s0) (``exact.horizon``), in the MDP's own
  reward units; the regret is their sum. rlberry's UCBVI learns its rewards (R-hat) and adds
  its "simplified Bernstein" bonus, c sqrt(1/n) + v_max_h / n capped at v_max_h (its
  default, c = 1 with rewards in [0, 1]); pgexplore's ``ucbvi`` knows the rewards and adds
  UCBVI-CH's c H r_max L sqrt(1/n) (Azar et al. 2017, Alg. 3), at the paper's c = 7 and at
  its default (``UCBVI_STAGE_SCALE``).
- **RLSVI and UCB-Q** (``--agents rlsvi,optql``, finite setting): rlberry-research's
  ``RLSVIAgent`` (its defaults: noise std scale/sqrt(n) + v_max_h/n on R-hat, scale 1, n
  counted from 1, P-hat from a uniform pseudo-transition, Q clipped at v_max) against
  pgexplore's ``rlsvi`` (the Bayesian regression's draw, sigma r_max/sqrt(n + lambda), known
  rewards); rlberry-research's ``OptQLAgent`` (Jin et al. 2018 with its "simplified
  Bernstein" bonus c sqrt(1/t) + v_max_h/t, c = 1) against pgexplore's ``ucb-q`` (Jin et
  al.'s Hoeffding bonus c r_max sqrt(H^3 iota/t)) at c = 1 (preset theory) and at its
  default. RLSVI plans inside ``_run_episode``; OptQL acts on the Q its last episode left.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import platform
import subprocess
import time
from concurrent.futures import ProcessPoolExecutor
from datetime import date
from pathlib import Path

import gymnasium
import numpy as np

from pgexplore.methods.value.config import UCBVI_DELTA

# rlberry 0.7.3 calls gymnasium.logger.set_level, which gymnasium 1 removed
gymnasium.logger.set_level = getattr(gymnasium.logger, "set_level", lambda level: None)

ROWS = {  # name: (pgexplore spec, H, budget in episodes)
    "riverswim-6": ("riverswim", 60, 4000),
    "riverswim-12": ("riverswim:n_states=12", 60, 8000),
}
VARIANTS = {"plan": ("plan", "one"), "stationary": ("stationary", "one"),
            "plan-all": ("plan", "all")}  # name: (acts, elsewhere) of pgexplore's psrl
KNOWN = 1e12
FINITE_ROWS = {  # name: (pgexplore spec, H, budget in episodes), gamma 1
    "osband-riverswim-h20": ("riverswim:variant=osband", 20, 2000),
    "riverswim-6-h20": ("riverswim", 20, 2000),
    "riverswim-12-h20": ("riverswim:n_states=12", 20, 4000),
    "deepsea-10": ("deepsea:size=10", 10, 2000),
}


def reference_errors(spec: str, H: int, episodes: int, seed: int, prior_mass: float,
                     score) -> np.ndarray:
    """rlberry-research's PSRL for ``episodes`` episodes of H steps: err of each episode's
    plan's first-step greedy policy (``score``)."""
    from rlberry_research.agents.psrl import PSRLAgent

    from pgexplore.envs import from_spec

    mdp = from_spec(spec)
    env, scale = _rlberry_env(mdp)
    S = mdp.n_states
    agent = PSRLAgent(env, gamma=mdp.gamma, horizon=H, scale_prior_transition=prior_mass / S,
                      bernoullized_reward=False, seeder=seed)
    r01 = mdp.r / scale
    agent.M_sa[..., 0] = KNOWN * r01 + 1.0
    agent.M_sa[..., 1] = KNOWN * (1.0 - r01) + 1.0
    err = np.empty(episodes)
    for k in range(episodes):
        agent._run_episode()  # samples, plans Q (H, S, A) by backward induction, acts on it
        err[k] = score(agent.Q[0])
    return err


def _rlberry_env(mdp, shift: float = 0.0):
    """pgexplore's MDP as rlberry takes it: rewards (r - shift) / scale in [0, 1], scale =
    max |r - shift|; (env, scale)."""
    from rlberry.spaces import Discrete

    from pgexplore.gym import FiniteMDPEnv

    scale = float(np.abs(mdp.r - shift).max())
    env = FiniteMDPEnv(mdp.replace(r=(mdp.r - shift) / scale))
    env.reward_range = (0.0, 1.0)
    env.observation_space, env.action_space = Discrete(mdp.n_states), Discrete(mdp.n_actions)
    return env, scale


def reference_finite(agent: str, spec: str, H: int, episodes: int, seed: int,
                     prior_mass: float, score) -> np.ndarray:
    """rlberry-research's PSRL, UCBVI, RLSVI or OptQL at gamma = 1 for ``episodes`` episodes of
    H steps: the err of each episode's executed plan (``score`` of its Q (H, S, A)). PSRL and
    RLSVI sample and plan inside ``_run_episode``; UCBVI and OptQL act on the Q their last
    episode left."""
    from rlberry_research.agents.optql import OptQLAgent
    from rlberry_research.agents.psrl import PSRLAgent
    from rlberry_research.agents.rlsvi import RLSVIAgent
    from rlberry_research.agents.ucbvi import UCBVIAgent

    from pgexplore.envs import from_spec

    mdp = from_spec(spec)
    # rlberry's reward posterior is a Beta on [0, 1]: DeepSea's move costs are shifted up,
    # which moves every plan's value by the same amount (every episode reaches the bottom at
    # step H = N), so no greedy plan changes
    shift = min(float(mdp.r.min()), 0.0)
    env, scale = _rlberry_env(mdp, shift)
    err = np.empty(episodes)
    if agent == "psrl":
        a = PSRLAgent(env, gamma=1.0, horizon=H, scale_prior_transition=prior_mass / mdp.n_states,
                      bernoullized_reward=False, seeder=seed)
        r01 = (mdp.r - shift) / scale
        a.M_sa[..., 0] = KNOWN * r01 + 1.0
        a.M_sa[..., 1] = KNOWN * (1.0 - r01) + 1.0
        for k in range(episodes):
            a._run_episode()
            err[k] = score(a.Q)
        return err
    if agent == "rlsvi":
        a = RLSVIAgent(env, gamma=1.0, horizon=H, seeder=seed)
        for k in range(episodes):
            a._run_episode()
            err[k] = score(a.Q)
        return err
    if agent == "ucbvi-paper":  # its first term at UCBVI-CH's 7 H L sqrt(1/n) (rewards in [0, 1])
        L = math.log(5 * mdp.n_states * mdp.n_actions * episodes * H / UCBVI_DELTA)
        a = UCBVIAgent(env, gamma=1.0, horizon=H, bonus_scale_factor=7.0 * H * L, seeder=seed)
    else:
        a = (OptQLAgent if agent == "optql" else UCBVIAgent)(env, gamma=1.0, horizon=H,
                                                              seeder=seed)
    for k in range(episodes):
        err[k] = score(a.Q_bar if agent == "optql" else a.Q)
        a._run_episode()
    return err


def reference_runs(setting: str, agent: str, spec: str, H: int, episodes: int, seeds: int,
                   prior_mass: float, jobs: int) -> np.ndarray:
    """The reference's errors (seeds, episodes), seed i in run i, over ``jobs`` processes (each
    seed is one process's own run: the same numbers for any ``jobs``)."""
    tasks = [(setting, agent, spec, H, episodes, seed, prior_mass) for seed in range(seeds)]
    if jobs == 1:
        return np.stack([_reference_seed(t) for t in tasks])
    # spawned, not forked: the parent has JAX's threads running by the second row
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        return np.stack(list(pool.map(_reference_seed, tasks)))


def _reference_seed(task) -> np.ndarray:
    setting, agent, spec, H, episodes, seed, prior_mass = task
    if setting == "finite":
        return reference_finite(agent, spec, H, episodes, seed, prior_mass,
                                finite_scorer(spec, H)[0])
    return reference_errors(spec, H, episodes, seed, prior_mass, scorer(spec)[0])


def finite_scorer(spec: str, H: int):
    """err of the greedy plan of Q (H, S, A), exact H-step values (``exact.horizon``), cached."""
    from pgexplore.envs import from_spec
    from pgexplore.exact.horizon import greedy_stages, optimal_stages, policy_stages

    mdp = from_spec(spec)
    V, _ = optimal_stages(mdp, H)
    v_star = float(mdp.start @ V[0])
    cache: dict[bytes, float] = {}

    def score(Q: np.ndarray) -> float:
        pi = greedy_stages(Q)
        key = pi.tobytes()
        if key not in cache:
            cache[key] = v_star - float(mdp.start @ policy_stages(mdp, pi, H)[0][0])
        return cache[key]

    return score, v_star


def ours_finite(algorithm: str, spec: str, H: int, episodes: int, seeds: int, **options):
    """pgexplore's ``--setting finite`` run of ``algorithm``: (err (R, K), calls (R, K))."""
    from pgexplore.algorithms import RunConfig, run

    known = {} if algorithm == "ucb-q" else {"rewards": "known"}  # ucb-q learns from draws
    cfg = RunConfig(mdp=spec, algorithm=algorithm, setting="finite", horizon=H, runs=seeds,
                    episodes=episodes, seed=0, checkpoint_every=episodes, **known, **options)
    _, _, curves = run(cfg)
    return np.asarray(curves["error"], np.float64), np.asarray(curves["calls"])


REFERENCE_NAMES = {"psrl": "PSRL", "ucbvi": "UCBVI", "rlsvi": "RLSVI", "optql": "OptQL",
                   "ucbvi-paper": "UCBVI, c = 7 H L (UCBVI-CH's first term)"}
OURS = {  # a reference agent: pgexplore's runs beside it, (label, algorithm, options)
    "psrl": lambda args: [("pgexplore psrl", "psrl", {"prior_mass": args.prior_mass})],
    "ucbvi": lambda args: [("pgexplore ucbvi, c = 7 (the paper's)", "ucbvi",
                            {"stage_bonus_scale": 7.0}),
                           ("pgexplore ucbvi (its default c)", "ucbvi", {})],
    "ucbvi-paper": lambda args: [("pgexplore ucbvi, c = 7 (the paper's)", "ucbvi",
                                  {"stage_bonus_scale": 7.0})],
    "rlsvi": lambda args: [("pgexplore rlsvi", "rlsvi", {})],
    "optql": lambda args: [("pgexplore ucb-q, c = 1 (preset theory)", "ucb-q",
                            {"stage_bonus_scale": 1.0}),
                           ("pgexplore ucb-q (its default c)", "ucb-q", {})],
}


def finite_rows(args) -> dict:
    """The finite setting's table: each row's references and pgexplore's runs."""
    rows = {}
    for name in args.rows.split(","):
        spec, H, K = FINITE_ROWS[name]
        v_star = finite_scorer(spec, H)[1]
        row = {"spec": spec, "H": H, "budget": K, "v_star": v_star}
        calls = None
        agents = args.agents.split(",")
        for label, algorithm, options in (
                (label, algorithm, options) for agent in agents
                for label, algorithm, options in OURS[agent](args)):
            t = time.perf_counter()
            err, calls = ours_finite(algorithm, spec, H, K, args.seeds, **options)
            row[label] = measure(err, calls, v_star) | {"seconds": time.perf_counter() - t}
        for agent in agents:
            t = time.perf_counter()
            ref = reference_runs("finite", agent, spec, H, K, args.seeds, args.prior_mass,
                                 args.jobs)
            row[f"rlberry-research {REFERENCE_NAMES[agent]}"] = measure(ref, calls, v_star) | {
                "seconds": time.perf_counter() - t}
        rows[name] = row
        _print_row(name, row, args)
        _write(args, {"provenance": provenance(args), "rows": rows})  # each row as it ends
    return rows


def _write(args, out: dict) -> None:
    """``out`` to ``--json``, atomically (a killed run keeps the rows it finished)."""
    if args.json:
        path = Path(args.json)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(out, indent=1, default=float) + "\n")
        tmp.replace(path)


def _print_row(name: str, row: dict, args) -> None:
    print(f"\n{name} ({row['spec']}, H = {row['H']}, {row['budget']} episodes, {args.seeds} "
          f"seeds, prior mass {args.prior_mass})")
    print("| method | solved | median calls to solve [95% CI] | mean regret [95% CI] |")
    print("| --- | --- | --- | --- |")
    for who, m in row.items():
        if isinstance(m, dict):
            lo, hi = m["median_calls_to_solve_ci95"]
            rlo, rhi = m["regret_mean_ci95"]
            print(f"| {who} | {m['solved']:.0%} | {m['median_calls_to_solve']:,.1f} "
                  f"[{lo:,.0f}-{hi:,.0f}] | {m['regret_mean']:,.1f} [{rlo:,.1f}-{rhi:,.1f}] |",
                  flush=True)


def scorer(spec: str):
    """err(greedy(Q)) on the unscaled MDP, exact (``exact.solver``), cached per policy."""
    from pgexplore.envs import from_spec
    from pgexplore.exact.solver import solver

    mdp = from_spec(spec)
    sol = solver(mdp)
    V_star, _ = sol.optimal(mdp.gamma)
    v_star = float(mdp.start @ V_star)
    cache: dict[bytes, float] = {}

    def score(Q: np.ndarray) -> float:
        best = Q.max(axis=-1, keepdims=True) <= Q
        pi = best / best.sum(axis=-1, keepdims=True)
        key = best.tobytes()
        if key not in cache:
            cache[key] = v_star - float(mdp.start @ sol.policy_values(pi, mdp.gamma))
        return cache[key]

    return score, v_star


def ours(spec: str, H: int, episodes: int, seeds: int, prior_mass: float, acts: str,
         elsewhere: str):
    """pgexplore's psrl on the same row: (err (R, K), calls (R, K))."""
    from pgexplore.algorithms import RunConfig, run

    cfg = RunConfig(mdp=spec, algorithm="psrl", runs=seeds, episodes=episodes, seed=0,
                    horizon=H, prior_mass=prior_mass, acts=acts, elsewhere=elsewhere,
                    rewards="known",
                    metrics=True, metrics_every=1, record_every=1, regret="full",
                    checkpoint_every=episodes)
    _, _, curves = run(cfg)
    return np.asarray(curves["error"], np.float64), np.asarray(curves["calls"])


def measure(err: np.ndarray, calls: np.ndarray, v_star: float) -> dict:
    from pgexplore.experiments import measures

    solve = np.array([measures.calls_to_solve(e, c, v_star) for e, c in zip(err, calls,
                                                                          strict=True)])
    total = err.sum(axis=1)
    return {"solved": float(np.mean(np.isfinite(solve))),
            "median_calls_to_solve": float(np.median(solve)),
            "median_calls_to_solve_ci95": measures.bootstrap_interval(solve, np.median),
            "regret_mean": float(total.mean()),
            "regret_mean_ci95": measures.bootstrap_interval(total, np.mean),
            "runs": int(err.shape[0])}


def provenance(args) -> dict:
    import rlberry

    here = Path(__file__).resolve().parents[2]
    commit = subprocess.run(["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip()
    return {"date": date.today().isoformat(), "machine": platform.processor() or platform.machine(),
            "pgexplore_commit": commit, "rlberry": rlberry.__version__,
            "rlberry_research_snapshot": args.snapshot, "seeds": args.seeds,
            "prior_mass": args.prior_mass, "command": "benchmarks/peers/run.py " + " ".join(
                f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items() if v is not None)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--setting", default="discounted", choices=("discounted", "finite"))
    ap.add_argument("--rows", default=None, help="comma-separated: " + ", ".join(ROWS)
                    + " (discounted); " + ", ".join(FINITE_ROWS) + " (finite)")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--agents", default="psrl,ucbvi", help="finite setting: the references run, of "
                    "psrl, ucbvi, ucbvi-paper (rlberry's UCBVI with its bonus scale at UCBVI-CH's "
                    "7 H L), rlsvi, optql (rlberry's UCBVI takes about 5 min a seed on "
                    "DeepSea 10 here)")
    ap.add_argument("--prior-mass", type=float, default=1.0)
    ap.add_argument("--variants", default=",".join(VARIANTS), help="discounted setting: "
                    "pgexplore's psrl variants run, of " + ", ".join(VARIANTS))
    ap.add_argument("--jobs", type=int, default=1, help="processes for the reference's seeds")
    ap.add_argument("--snapshot", default=None, help="the rlberry-research commit installed")
    ap.add_argument("--json", default=None, help="write the results here")
    args = ap.parse_args()
    args.rows = args.rows or ",".join(FINITE_ROWS if args.setting == "finite" else ROWS)
    out = {"provenance": provenance(args), "rows": {}}
    if args.setting == "finite":
        out["rows"] = finite_rows(args)
    for name in (args.rows.split(",") if args.setting == "discounted" else ()):
        spec, H, K = ROWS[name]
        v_star = scorer(spec)[1]
        t = time.perf_counter()
        ref = reference_runs("discounted", "psrl", spec, H, K, args.seeds, args.prior_mass,
                             args.jobs)
        t_ref = time.perf_counter() - t
        row = {"spec": spec, "H": H, "budget": K, "v_star": v_star}
        calls = None
        for variant in args.variants.split(","):
            acts, elsewhere = VARIANTS[variant]
            t = time.perf_counter()
            err, calls = ours(spec, H, K, args.seeds, args.prior_mass, acts, elsewhere)
            name_ = f"pgexplore psrl, acts = {acts}" + (", elsewhere = all" if elsewhere == "all"
                                                        else "")
            row[name_] = measure(err, calls, v_star) | {
                "seconds": time.perf_counter() - t}
        row["rlberry-research PSRL"] = measure(ref, calls, v_star) | {"seconds": t_ref}
        out["rows"][name] = row
        _print_row(name, row, args)
        _write(args, out)  # each row as it ends


if __name__ == "__main__":
    main()
