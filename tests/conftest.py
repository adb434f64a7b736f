import pytest

from pgexplore import runtime
from pgexplore.envs import random_mdp

# The suite runs as the command line does: one XLA host device per core (at least 2, so that
# the run-splitting paths are exercised on any machine), set before JAX starts its backends.
runtime.configure(host_devices=max(2, runtime.host_device_count()))


@pytest.fixture(params=[0, 1, 2])
def rand_mdp(request):
    """Small random MDPs (dense and sparse successors) with different seeds."""
    seed = request.param
    return random_mdp(n_states=5 + seed, n_actions=3, branching=None if seed != 1 else 2,
                      seed=seed, gamma=0.85)


