"""Gymnasium both ways: FiniteMDPs as environments, environments as sampling models."""

from pgexplore.gym.finite_env import REGISTERED, FiniteMDPEnv, register_envs

register_envs()

__all__ = ["REGISTERED", "FiniteMDPEnv", "register_envs"]
