"""pgexplore: policy gradient and state-space exploration on finite MDPs.

Main entry points (the command line mirrors them, ``pgexplore --help``):

- ``load_mdp(spec_or_file)`` / ``make(name, **params)``: a FiniteMDP (thesis' MDPs, files,
  Gymnasium toy_text); ``solve(mdp)``: V*, Q*, an optimal policy (``pgexplore.exact`` has the
  rest of chapters 1, 3, 4).
- ``RunConfig`` and ``run(config)``: Algorithms 1, 2, 5 in memory; ``run_experiment(config,
  out)``: the resumable results directory; ``read_results(out)``: its curves as a table.
- ``reproduce(out, quick=True)``: chapter 6 with figures and an HTML report.
- ``runtime.configure()``: the process-wide XLA set-up the command line uses (host devices
  per core); call it first thing, before JAX starts. Importing pgexplore sets nothing global.

Importing pgexplore registers its Gymnasium ids (``pgexplore/NAME-v0``), as Gymnasium plugins
do, so ``gym.make("pgexplore/crossroads-v0")`` works after ``import pgexplore``.
"""

__version__ = "0.2.0"

from pgexplore import runtime
from pgexplore.envs.registry import from_spec, make
from pgexplore.errors import PgexploreError
from pgexplore.exact.optimality import solve
from pgexplore.gym.finite_env import register_envs
from pgexplore.lazy import lazy_getattr
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.io import load_mdp, save

register_envs()

# The JAX side is imported on first use (``pgexplore.run`` and the rest below): the exact
# side and ``pgexplore solve`` start without JAX's import (about 1.7 s on 2 cores).
_LAZY = {"RunConfig": "pgexplore.engine.config", "run": "pgexplore.engine.driver",
         "read_results": "pgexplore.experiments.runner",
         "run_experiment": "pgexplore.experiments.runner", "reproduce": "pgexplore.report.reproduce"}


__getattr__ = lazy_getattr(__name__, _LAZY)

__all__ = ["FiniteMDP", "PgexploreError", "RunConfig", "__version__", "from_spec", "load_mdp",
           "make", "read_results", "register_envs", "reproduce", "run", "run_experiment",
           "runtime", "save", "solve"]
