"""The thesis' MDPs, Gymnasium's toy_text import and the registry of spec names."""

from pgexplore.envs.combination_lock import combination_lock
from pgexplore.envs.crossroads import crossroads
from pgexplore.envs.deepsea import deepsea
from pgexplore.envs.gridworld import gridworld
from pgexplore.envs.multipath import multipath
from pgexplore.envs.nonconcave import nonconcave
from pgexplore.envs.random_mdp import random_mdp
from pgexplore.envs.recycling import recycling_robot, recycling_robot_levels
from pgexplore.envs.registry import REGISTRY, from_spec, make, params_of, parse_spec
from pgexplore.envs.riverswim import riverswim
from pgexplore.envs.stochastic_chain import stochastic_chain
from pgexplore.envs.toy_text import cliffwalking, from_toy_text, frozenlake, taxi

__all__ = [
    "REGISTRY",
    "cliffwalking",
    "combination_lock",
    "crossroads",
    "deepsea",
    "from_spec",
    "from_toy_text",
    "frozenlake",
    "gridworld",
    "make",
    "multipath",
    "nonconcave",
    "params_of",
    "parse_spec",
    "random_mdp",
    "recycling_robot",
    "recycling_robot_levels",
    "riverswim",
    "stochastic_chain",
    "taxi",
]
