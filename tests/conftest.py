import numpy as np
import pytest

from pgexplore.envs import random_mdp


@pytest.fixture(params=[0, 1, 2])
def rand_mdp(request):
    """Small random MDPs (dense and sparse successors) with different seeds."""
    seed = request.param
    return random_mdp(n_states=5 + seed, n_actions=3, branching=None if seed != 1 else 2,
                      seed=seed, gamma=0.85)


def random_policy(rng: np.random.Generator, S: int, A: int) -> np.ndarray:
    return rng.dirichlet(np.ones(A), size=S)
