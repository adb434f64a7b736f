import pytest

from pgexplore import runtime
from pgexplore.envs import random_mdp

# The suite runs as the command line does: one XLA host device per core (at least 2, so that
# the run-splitting paths are exercised on any machine), set before JAX starts its backends.
runtime.configure(host_devices=max(2, runtime.host_device_count()))

# The modules of the suite's longest tests (20-70 s each: subprocesses, kills, Ray) run first.
# Under ``-n 2 --dist worksteal`` the other worker then steals the short tests from the end of
# the queue, and the suite does not end with one worker running a long test alone.
FIRST = ("test_faults.py", "test_reliability.py", "test_benchmark.py")


def pytest_collection_modifyitems(items):
    items.sort(key=lambda item: item.path.name not in FIRST)  # stable: the rest keep their order


@pytest.fixture(params=[0, 1, 2])
def rand_mdp(request):
    """Small random MDPs (dense and sparse successors) with different seeds."""
    seed = request.param
    return random_mdp(n_states=5 + seed, n_actions=3, branching=None if seed != 1 else 2,
                      seed=seed, gamma=0.85)


