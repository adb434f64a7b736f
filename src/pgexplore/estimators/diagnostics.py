"""Estimator diagnostics: what Assumption 3.8 asks of an estimator, measured.

N independent one-trajectory estimates at a fixed theta against the exact grad L_lambda
(normalized, (4.5)): bias, per-entry z-scores, the observed C1 (3.2), C2 (3.3) and the
second moment (3.4).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.errors import InvalidArgumentError
from pgexplore.estimators.estimators import EstimatorParams, EstimatorSpec, estimate, init_critic
from pgexplore.exact.evaluation import as_distribution
from pgexplore.exact.gradients import entropy_gradient, log_barrier_gradient, softmax, value_gradient_softmax
from pgexplore.exact.solver import solver
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.policies import policy_cdf
from pgexplore.sampling.models import Counters, reset_model, sample_episode
from pgexplore.sampling.tables import env_tables


class GradientSamples(NamedTuple):
    """N estimates (N, S, A) with the real model's reset and step counts."""

    estimates: np.ndarray
    episodes: int
    steps: int


def sample_estimates(
    key: jax.Array, mdp: FiniteMDP, theta: np.ndarray, mu: np.ndarray, episodes: int,
    horizon: int, spec: EstimatorSpec, params: EstimatorParams, critic_V: np.ndarray | None = None,
    chunk: int = 4096,
) -> GradientSamples:
    """Draw ``episodes`` independent one-trajectory estimates at ``theta`` (critic frozen)."""
    env = env_tables(mdp)
    model = reset_model(mu)
    th = jnp.asarray(theta, jnp.float32)
    cdf = policy_cdf(softmax_policy_np(theta))
    critic = init_critic(mdp.n_states, critic_V)

    @jax.jit
    def batch(keys):
        def one(k):
            traj, c = sample_episode(k, env, model, cdf, horizon, Counters.zero())
            g, _ = estimate(traj, th, critic, env.terminal, env.gamma, horizon, spec, params)
            return g, c.steps
        return jax.vmap(one)(keys)

    keys = jax.random.split(key, episodes)
    out, steps = [], 0
    for i in range(0, episodes, chunk):
        ks = keys[i:i + chunk]
        if ks.shape[0] < chunk:  # pad to one compiled shape
            ks = jnp.concatenate([ks, keys[: chunk - ks.shape[0]]])
        g, st = batch(ks)
        n = min(chunk, episodes - i)
        out.append(np.asarray(g[:n], dtype=np.float64))
        steps += int(np.asarray(st[:n]).sum())
    return GradientSamples(np.concatenate(out), episodes, steps)


def softmax_policy_np(theta: np.ndarray) -> jax.Array:
    return jnp.asarray(softmax(np.asarray(theta, dtype=np.float64)), jnp.float32)


def exact_objective_gradient(
    mdp: FiniteMDP, theta: np.ndarray, mu: np.ndarray, lambda_: float, regularizer: str
) -> np.ndarray:
    """grad L_lambda(theta) (4.5) with the chosen regularizer, float64."""
    g = value_gradient_softmax(mdp, theta, None, mu)
    if regularizer == "log-barrier":
        g = g + lambda_ * log_barrier_gradient(theta)
    elif regularizer == "entropy":
        g = g + lambda_ * entropy_gradient(theta)
    return g


def gradcheck(
    mdp: FiniteMDP, spec: EstimatorSpec, params: EstimatorParams, *, theta: np.ndarray | None = None,
    sampling: str = "start", episodes: int = 10_000, horizon: int | None = None, seed: int = 0,
    critic: str = "exact", gamma: float | None = None,
) -> dict:
    """Compare ``episodes`` estimates with the exact gradient; returns the report dict.

    ``critic``: "exact" starts critic-based estimators (and the baselines) at the exact
    V^{pi_theta} so the check isolates the estimator; "zero" starts them at 0. ``gamma``: the
    discount of both (default: the MDP's).
    """
    if gamma is not None:
        mdp = dataclasses.replace(mdp, gamma=mdp.resolve_gamma(gamma))
    if episodes < 2:
        raise InvalidArgumentError(f"episodes = {episodes} must be at least 2")
    if not spec.estimator.gradient:
        raise InvalidArgumentError(f"estimator {spec.name!r} estimates the natural gradient's direction "
                                   "N(s) A(s, .), not grad V: gradcheck has no exact value for it")
    g = mdp.resolve_gamma(None)
    theta = np.zeros((mdp.n_states, mdp.n_actions)) if theta is None else np.asarray(theta, float)
    if horizon is None:
        horizon = int(np.ceil(np.log(1e-6) / np.log(g))) if g > 0 else 1
    mu = as_distribution(mdp, sampling, "sampling")
    V = solver(mdp).policy_values(softmax(theta), g) if critic == "exact" else None
    samples = sample_estimates(jax.random.key(seed), mdp, theta, mu, episodes, horizon, spec,
                               params, V)
    exact = exact_objective_gradient(mdp, theta, mu, float(params.lambda_), spec.regularizer)
    est = samples.estimates
    mean = est.mean(axis=0)
    stderr = est.std(axis=0, ddof=1) / np.sqrt(episodes)
    diff = mean - exact
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(stderr > 0, diff / stderr, np.where(np.abs(diff) < 1e-7, 0.0, np.inf))
    norms = np.linalg.norm(est.reshape(episodes, -1), axis=1)
    gnorm2 = float((exact**2).sum())
    return {
        "estimator": spec.name, "exact": exact.tolist(), "mean": mean.tolist(),
        "stderr": stderr.tolist(), "bias_norm": float(np.linalg.norm(diff)),
        "max_abs_z": float(np.max(np.abs(z))),
        "C1_observed": float(norms.max()),
        "C2_observed": float((exact * mean).sum() / gnorm2) if gnorm2 > 0 else None,
        "second_moment": float((norms**2).mean()),
        "episodes": samples.episodes, "steps": samples.steps, "horizon": horizon, "gamma": g,
    }
