"""pgexplore: policy gradient and state-space exploration on finite MDPs.

Exact answers where the MDP is known (``pgexplore.exact``), the thesis' MDPs
(``pgexplore.envs``), and a command line (``pgexplore --help``).
"""

__version__ = "0.1.0"

from pgexplore.envs.registry import from_spec, make
from pgexplore.errors import PgexploreError
from pgexplore.exact.optimality import solve
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.io import load_mdp, save

__all__ = ["FiniteMDP", "PgexploreError", "__version__", "from_spec", "load_mdp", "make", "save",
           "solve"]
