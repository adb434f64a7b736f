"""pgexplore: policy gradient and state-space exploration on finite MDPs.

Main entry points (the command line mirrors them, ``pgexplore --help``):

- ``load_mdp(spec_or_file)`` / ``make(name, **params)``: a FiniteMDP (thesis' MDPs, files,
  Gymnasium toy_text); ``solve(mdp)``: V*, Q*, an optimal policy (``pgexplore.exact`` has the
  rest of chapters 1, 3, 4).
- ``RunConfig`` and ``run(config)``: Algorithms 1, 2, 5 in memory; ``run_experiment(config,
  out)``: the resumable results directory; ``read_results(out)``: its curves as a table.
- ``reproduce(out, quick=True)``: chapter 6 with figures and an HTML report.
"""

__version__ = "0.1.0"

from pgexplore._runtime import configure_host_devices

configure_host_devices()  # before JAX is imported anywhere below

from pgexplore.algorithms.config import RunConfig  # noqa: E402
from pgexplore.algorithms.driver import run  # noqa: E402
from pgexplore.envs.registry import from_spec, make  # noqa: E402
from pgexplore.errors import PgexploreError  # noqa: E402
from pgexplore.exact.optimality import solve  # noqa: E402
from pgexplore.experiments.runner import read_results, run_experiment  # noqa: E402
from pgexplore.mdp.finite import FiniteMDP  # noqa: E402
from pgexplore.mdp.io import load_mdp, save  # noqa: E402
from pgexplore.report.reproduce import reproduce  # noqa: E402

__all__ = ["FiniteMDP", "PgexploreError", "RunConfig", "__version__", "from_spec", "load_mdp",
           "make", "read_results", "reproduce", "run", "run_experiment", "save", "solve"]
