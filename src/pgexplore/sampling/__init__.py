"""Sampling models, Visit and batched rollouts in JAX (thesis 1.3, Algorithm 3)."""

from pgexplore.mdp.sparse import successor_lists
from pgexplore.sampling.models import (
    Counters,
    OnlineState,
    ResetModel,
    reset,
    reset_model,
    sample_episode,
    sample_episode_from,
    sample_online_episode,
    visit,
    visit_model,
)
from pgexplore.sampling.rollout import Trajectory, rollout, rollout_from_uniforms
from pgexplore.sampling.tables import (
    EnvTables,
    env_tables,
    exact_cdf,
    next_state,
    sparse_env_tables,
)

__all__ = [
    "Counters",
    "EnvTables",
    "OnlineState",
    "ResetModel",
    "Trajectory",
    "env_tables",
    "exact_cdf",
    "next_state",
    "reset",
    "reset_model",
    "rollout",
    "rollout_from_uniforms",
    "sample_episode",
    "sample_episode_from",
    "sample_online_episode",
    "sparse_env_tables",
    "successor_lists",
    "visit",
    "visit_model",
]
