"""CartPole: our JAX dynamics against Gymnasium's, step by step; the adaptive discretizer."""

import math

import jax.numpy as jnp
import numpy as np

from pgexplore.envs.cartpole import CartPoleParams, Discretizer, step


def test_dynamics_equal_gymnasium_step_by_step():
    from gymnasium.envs.classic_control.cartpole import CartPoleEnv

    env = CartPoleEnv()
    env.reset(seed=0)
    gym12 = CartPoleParams(theta_threshold=12 * 2 * math.pi / 360)  # Gymnasium's own threshold
    rng = np.random.default_rng(0)
    for _ in range(300):
        state = rng.uniform([-2.5, -3, -0.3, -3], [2.5, 3, 0.3, 3])
        action = int(rng.integers(2))
        env.unwrapped.state = state.copy()
        env.unwrapped.steps_beyond_terminated = None
        obs, _, terminated, _, _ = env.step(action)
        ours, done = step(jnp.asarray(state, jnp.float32), jnp.int32(action), gym12)
        np.testing.assert_allclose(np.asarray(ours), obs, rtol=1e-5, atol=1e-5)
        assert bool(done) == terminated


def test_thesis_thresholds_are_15_degrees_and_2_4():
    p = CartPoleParams()
    assert p.theta_threshold == math.radians(15) and p.x_threshold == 2.4 and p.max_steps == 200
    _, done = step(jnp.array([0.0, 0.0, math.radians(14.0), 0.0]), jnp.int32(0), p)
    assert not bool(done)
    _, done = step(jnp.array([2.395, 1.0, 0.0, 0.0]), jnp.int32(1), p)
    assert bool(done)


def test_discretizer_covers_all_states_and_adapts_to_velocities():
    d = Discretizer()
    p = CartPoleParams()
    import jax

    rng = np.random.default_rng(1)
    obs = jnp.asarray(rng.uniform([-2.4, -1, -0.26, -1], [2.4, 1, 0.26, 1], size=(4000, 4)),
                      jnp.float32)
    idx = jax.vmap(lambda o: d.index(o, jnp.array([1.0, 1.0]), p))(obs)
    assert set(np.asarray(idx).tolist()) == set(range(d.n_states))
    obs = jnp.array([0.0, 0.9, 0.0, 0.0])
    narrow = int(d.index(obs, jnp.array([0.5, 0.5]), p))
    wide = int(d.index(obs, jnp.array([5.0, 5.0]), p))
    assert narrow != wide  # the same velocity falls in another bin once the range has grown
