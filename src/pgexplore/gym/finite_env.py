"""Every FiniteMDP as a Gymnasium environment, and the thesis' MDPs registered by id.

``FiniteMDPEnv`` samples with the env's own ``np_random`` (so ``reset(seed=...)`` is
deterministic), keeps ``terminated`` (a terminal state was reached) apart from ``truncated``
(the TimeLimit wrapper's horizon), and renders as text ("ansi") or as an RGB array: the grid
of a grid-shaped MDP, otherwise a strip of states with the current one highlighted.
"""

from __future__ import annotations

import math
from typing import ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from pgexplore.exact.solver import solver
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.sparse import SparseMDP

REGISTERED = ("crossroads", "gridworld", "recycling", "recycling-levels", "multipath",
              "combination-lock", "nonconcave", "deepsea", "riverswim", "stochastic-chain")


class FiniteMDPEnv(gymnasium.Env):
    """Gymnasium view of a FiniteMDP or a SparseMDP: Discrete(S) observations, Discrete(A)
    actions."""

    metadata: ClassVar[dict] = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(self, mdp: FiniteMDP | SparseMDP | None = None, spec: str | None = None,
                 render_mode: str | None = None, grid_shape: tuple[int, int] | None = None):
        if mdp is None:
            from pgexplore.mdp.io import load_mdp

            mdp = load_mdp(spec or "crossroads")
        self.mdp = mdp
        self.observation_space = spaces.Discrete(mdp.n_states)
        self.action_space = spaces.Discrete(mdp.n_actions)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} must be one of "
                             f"{self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.grid_shape = grid_shape or ((5, 5) if mdp.name == "gridworld" else None)
        self._cdf_start = np.cumsum(mdp.start)
        # Draws from each (s, a)'s successor list (a SparseMDP's own, a dense MDP's in state
        # order), so a large MDP is never made dense; the same uniform picks the same state.
        self._succ, prob = solver(mdp).successors()
        self._cdf = np.cumsum(prob, axis=2)
        self.state = 0
        self.last_action = None

    def _draw(self, cdf: np.ndarray) -> int:
        return int(min(np.searchsorted(cdf, self.np_random.random(), side="right"), cdf.size - 1))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.state = self._draw(self._cdf_start)
        self.last_action = None
        return self.state, {}

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        s, a = self.state, int(action)
        reward = float(self.mdp.r[s, a])
        if self.mdp.reward_noise is not None and self.mdp.reward_noise[s, a] > 0:
            reward += float(self.mdp.reward_noise[s, a] * self.np_random.standard_normal())
        self.state = int(self._succ[s, a, self._draw(self._cdf[s, a])])
        self.last_action = a
        terminated = bool(self.mdp.terminal[self.state])
        return self.state, reward, terminated, False, {}

    def render(self):
        if self.render_mode == "ansi":
            states = getattr(self.mdp, "state_names", None)  # successor lists carry none
            actions = getattr(self.mdp, "action_names", None)
            name = f"s{self.state}" if states is None else states[self.state]
            a = self.last_action
            act = "" if a is None else f" after {f'a{a}' if actions is None else actions[a]}"
            return f"state {self.state} ({name}){act}\n"
        if self.render_mode == "rgb_array":
            return self._rgb()
        return None

    def _rgb(self) -> np.ndarray:
        S = self.mdp.n_states
        rows, cols = self.grid_shape or (1, S)
        if rows * cols < S:
            cols = math.ceil(S / rows)
        cell = 24
        img = np.full((rows * cell, cols * cell, 3), 255, dtype=np.uint8)
        for s in range(S):
            r, c = divmod(s, cols)
            y, x = r * cell, c * cell
            colour = (213, 94, 0) if s == self.state else ((0, 114, 178) if self.mdp.terminal[s]
                                                           else (220, 220, 220))
            img[y + 2:y + cell - 2, x + 2:x + cell - 2] = colour
        return img


def _entry(spec: str):
    def make(render_mode: str | None = None, **params):
        from pgexplore.envs.registry import make as make_mdp

        return FiniteMDPEnv(make_mdp(spec, **params), render_mode=render_mode)
    return make


def register_envs() -> None:
    """Register ``pgexplore/NAME-v0`` for the thesis' MDPs (idempotent); kwargs are the MDP's."""
    for name in REGISTERED:
        env_id = f"pgexplore/{name}-v0"
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(id=env_id, entry_point=_entry(name), max_episode_steps=200)
