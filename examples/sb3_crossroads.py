"""Train Stable-Baselines3's PPO on pgexplore's crossroads traps (needs `pip install
stable-baselines3`, which pulls PyTorch; not a pgexplore dependency), then compare its greedy
policy's exact value with V* from pgexplore's solver."""

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO

import pgexplore.gym  # noqa: F401  (registers pgexplore/NAME-v0)
from pgexplore import exact, load_mdp

env = gym.make("pgexplore/crossroads-v0", depth=5)
model = PPO("MlpPolicy", env, verbose=0, seed=0).learn(20_000)
mdp = load_mdp("crossroads:depth=5")
greedy = np.array([int(model.predict(s, deterministic=True)[0]) for s in range(mdp.n_states)])
print("err_s0 of PPO's greedy policy:", exact.error(mdp, greedy, rho="start"))
print("V*(s0):", exact.solve(mdp).V[0])
