"""Algorithms 1, 2 and 5 of thesis chapter 5 (Algorithm 4 is the first stage of 5)."""

from pgexplore.algorithms.config import RunConfig, load_toml
from pgexplore.algorithms.driver import prepare, run, summarize

__all__ = ["RunConfig", "load_toml", "prepare", "run", "summarize"]
