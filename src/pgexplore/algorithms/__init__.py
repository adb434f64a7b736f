"""The methods (Algorithms 1, 2 and 5 of thesis chapter 5, Algorithm 4 being the first stage
of 5, and the field's baselines), the loop they share, and the driver that runs them."""

from pgexplore.algorithms.config import RunConfig, load_toml
from pgexplore.algorithms.driver import run
from pgexplore.algorithms.program import prepare
from pgexplore.algorithms.summary import summarize

__all__ = ["RunConfig", "load_toml", "prepare", "run", "summarize"]
