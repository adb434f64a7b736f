"""Finite MDPs: the value type, validation, loading and graph export."""

from pgexplore.mdp.finite import (
    FiniteMDP,
    normalize_rewards,
    reachable_states,
    restrict_to_reachable,
)

__all__ = ["FiniteMDP", "normalize_rewards", "reachable_states", "restrict_to_reachable"]
