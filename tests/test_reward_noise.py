"""Gaussian reward noise: the MDP's ``reward_noise``, its files and specs, the sampler's draws,
bsuite's deep_sea_stochastic and TabulaRL's stochastic chain, rebuilt from their sources."""

import json
import subprocess
import sys

import jax
import numpy as np
import pytest
from scipy import stats

from pgexplore.algorithms import RunConfig, run
from pgexplore.envs import from_spec
from pgexplore.errors import InvalidMDPError, SpecError
from pgexplore.exact import solve
from pgexplore.mdp.finite import FiniteMDP
from pgexplore.mdp.io import load_json, load_npz, mdp_from_dict, save
from pgexplore.mdp.sparse import sparse_from_dense
from pgexplore.policies import policy_cdf
from pgexplore.sampling.rollout import rollout
from pgexplore.sampling.tables import env_tables


def _two_state(**kw) -> FiniteMDP:
    P = np.zeros((2, 2, 2))
    P[:, :, 1] = 1.0
    return FiniteMDP(P, [[1.0, 0.0], [0.0, 0.0]], gamma=0.9, terminal=[1], **kw)


def test_reward_noise_is_validated_naming_the_pair():
    assert _two_state().reward_noise is None
    assert _two_state(reward_noise=0.0).reward_noise is None  # zero everywhere: no noise
    noise = _two_state(reward_noise=0.5).reward_noise
    assert noise.tolist() == [[0.5, 0.5], [0.0, 0.0]]  # the terminal state draws none
    with pytest.raises(InvalidMDPError, match=r"reward_noise\[0, 1\] = -1.0 must be a number >= 0"):
        _two_state(reward_noise=[[0.1, -1.0], [0.0, 0.0]])
    with pytest.raises(InvalidMDPError, match=r"reward_noise\[0, 0\] = nan"):
        _two_state(reward_noise=float("nan"))
    with pytest.raises(InvalidMDPError, match=r"reward_noise has shape \(3,\)"):
        _two_state(reward_noise=[1.0, 2.0, 3.0])
    with pytest.raises(InvalidMDPError, match="not finite"):
        _two_state(reward_noise=float("inf"))


def test_files_take_a_number_or_triples_and_round_trip(tmp_path):
    base = {"P": _two_state().P.tolist(), "r": [[1, 0], [0, 0]], "terminal": [1]}
    assert mdp_from_dict({**base, "reward_noise": 2}).reward_noise[0].tolist() == [2.0, 2.0]
    m = mdp_from_dict({**base, "reward_noise": [[0, 1, 0.25]]})
    assert m.reward_noise.tolist() == [[0.0, 0.25], [0.0, 0.0]]
    with pytest.raises(InvalidMDPError, match=r"reward_noise\[0\]: sigma = -1.0 for state 0, action 1"):
        mdp_from_dict({**base, "reward_noise": [[0, 1, -1]]})
    with pytest.raises(InvalidMDPError, match=r"reward_noise\[1\]: a = 2 is out of range"):
        mdp_from_dict({**base, "reward_noise": [[0, 1, 1], [0, 2, 1]]})
    with pytest.raises(Exception, match="given twice"):
        mdp_from_dict({**base, "reward_noise": [[0, 1, 1], [0, 1, 2]]})
    for suffix, load in ((".json", load_json), (".npz", load_npz)):
        back = load(save(m, tmp_path / f"m{suffix}"))
        assert back.reward_noise.tolist() == m.reward_noise.tolist()
    assert sparse_from_dense(m).reward_noise.tolist() == m.reward_noise.tolist()


def test_specs_take_reward_noise_and_deepsea_stochastic_has_bsuites_corners():
    assert np.all(from_spec("riverswim:reward_noise=0.5").reward_noise == 0.5)
    sea = from_spec("deepsea:size=4,deterministic=false")
    noisy = {sea.state_names[s] for s in np.flatnonzero(sea.reward_noise.max(-1) > 0)}
    assert noisy == {"r3c0", "r3c3"} and sea.reward_noise.max() == 1.0
    assert from_spec("deepsea:size=4").reward_noise is None
    assert np.all(from_spec("deepsea:size=4,deterministic=false,reward_noise=0.2")
                  .reward_noise[:-1] == 0.2)
    with pytest.raises(SpecError, match=r"reward_noise = -1\.0 must be >= 0"):
        from_spec("riverswim:reward_noise=-1")


@pytest.mark.parametrize("args", [["riverswim:reward_noise=-1"], ["deepsea:reward_noise=nan"]])
def test_bad_noise_exits_2_with_one_line(args):
    out = subprocess.run([sys.executable, "-m", "pgexplore", "solve", *args], capture_output=True,
                         text=True)
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1 and "reward_noise" in out.stderr


def test_the_sampler_draws_mean_plus_sigma_times_a_standard_normal():
    """20,000 one-step episodes of r(0, 0) = 1 with sigma 0.5: the draws' mean and variance
    are those of N(1, 0.25) (t and chi-square tests at the 0.001 level; fixed keys), and
    every drawn reward minus r is sigma times a normal of the rollout's own key."""
    mdp = _two_state(reward_noise=0.5)
    env = env_tables(mdp, 0.9)
    cdf = policy_cdf(np.array([[1.0, 0.0], [1.0, 0.0]], np.float32))
    keys = jax.random.split(jax.random.key(0), 20_000)
    r = np.asarray(jax.vmap(lambda k: rollout(k, env, cdf, 0, 3).rewards[0])(keys), np.float64)
    assert stats.ttest_1samp(r, 1.0).pvalue > 1e-3
    chi2 = (r.size - 1) * r.var(ddof=1) / 0.25
    assert 1e-3 < stats.chi2.cdf(chi2, r.size - 1) < 1 - 1e-3
    again = np.asarray(jax.vmap(lambda k: rollout(k, env, cdf, 0, 3).rewards[0])(keys))
    np.testing.assert_array_equal(r, again)


def test_same_seed_same_noisy_returns_noise_free_returns_differ_run_i_independent_of_r():
    noisy = RunConfig(mdp="stochastic-chain:n_states=6", algorithm="qlearning", runs=3,
                      episodes=40, seed=1, metrics=False)
    a, b = run(noisy)[2]["ret"], run(noisy)[2]["ret"]
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    quiet_spec = "stochastic-chain:n_states=6,reward_noise=0"
    quiet = run(noisy.replace(mdp=quiet_spec))[2]["ret"]
    assert not np.array_equal(np.asarray(a), np.asarray(quiet))
    one = run(noisy.replace(runs=1))[2]["ret"]
    np.testing.assert_array_equal(np.asarray(one)[0], np.asarray(a)[0])
    for algorithm in ("pg", "ucbvi", "psrl"):  # each method's returns carry the noise
        cfg = noisy.replace(algorithm=algorithm, runs=2)
        assert not np.array_equal(np.asarray(run(cfg)[2]["ret"]),
                                  np.asarray(run(cfg.replace(mdp=quiet_spec))[2]["ret"]))


class BsuiteDeepSea:
    """bsuite's ``environments/deep_sea.py`` (v0.3.5) ``_step``, transcribed: the reward of
    right in the last column, N(0, 1) noise in the last row's corner cells, right succeeding
    with probability 1 - 1/N (``rng.rand() > 1/N``) and paying the move cost either way.
    Its random numbers are set per query, so the test reads each cell's outcomes."""

    def __init__(self, size, mapping_seed):
        self.size = size
        self.mapping = np.random.RandomState(mapping_seed).binomial(1, 0.5, [size, size])

    def step(self, row, column, action, u, z):
        reward = 0.0
        right = action == self.mapping[row, column]
        if column == self.size - 1 and right:
            reward += 1.0
        if row == self.size - 1 and column in (0, self.size - 1):
            reward += z
        if right:
            if u > 1 / self.size:
                column = int(np.clip(column + 1, 0, self.size - 1))
            reward -= 0.01 / self.size
        else:
            column = int(np.clip(column - 1, 0, self.size - 1))
        return row + 1, column, reward


@pytest.mark.parametrize("size,seed", [(4, 0), (7, 3)])
def test_deepsea_stochastic_v_star_is_bsuites_queried_cell_by_cell(size, seed):
    """Each cell and action of bsuite's step, queried with the slip draw u on either side of
    1/N and the noise z at 0 and 1: the mean reward (z = 0), its deviation (z = 1 minus z =
    0), and the two outcomes' probabilities 1 - 1/N and 1/N. V* of that model by a plain
    value iteration equals pgexplore's V* of deepsea:size=N,deterministic=false, and the
    noise table equals the deviations read."""
    env = BsuiteDeepSea(size, seed)
    N, S = size, size * size + 1
    P, r, sd = np.zeros((S, 2, S)), np.zeros((S, 2)), np.zeros((S, 2))
    index = lambda row, col: S - 1 if row == N else row * N + col  # noqa: E731
    for row in range(N):
        for col in range(N):
            s = index(row, col)
            for a in range(2):
                ok = env.step(row, col, a, 1.0, 0.0)
                slip = env.step(row, col, a, 0.0, 0.0)
                r[s, a] = ok[2]
                sd[s, a] = env.step(row, col, a, 1.0, 1.0)[2] - ok[2]
                if ok[:2] == slip[:2]:
                    P[s, a, index(*ok[:2])] = 1.0
                else:
                    P[s, a, index(*ok[:2])] += 1 - 1 / N
                    P[s, a, index(*slip[:2])] += 1 / N
    P[S - 1, :, S - 1] = 1.0
    ours = from_spec(f"deepsea:size={N},deterministic=false,layout_seed={seed}")
    g = ours.gamma
    V = np.zeros(S)
    for _ in range(5 * N):  # every path ends within N steps
        V = np.where(np.arange(S) == S - 1, 0.0, (r + g * P @ V).max(-1))
    np.testing.assert_allclose(solve(ours, g).V, (1 - g) * V, atol=1e-12)
    np.testing.assert_array_equal(ours.reward_noise, sd)
    np.testing.assert_allclose(ours.r, r, atol=1e-15)


def test_stochastic_chain_is_tabularls_chain():
    """TabulaRL's make_stochasticChain(N), transcribed: left to max(s - 1, 0); right to
    min(s + 1, N - 1) with 1 - 1/N, else max(s - 1, 0); r(0, left) ~ N(0, 1), r(N-1, right)
    ~ N(1, 1)."""
    N = 5
    m = from_spec(f"stochastic-chain:n_states={N}")
    P = np.zeros((N, 2, N))
    for s in range(N):
        P[s, 0][max(0, s - 1)] = 1.0
        P[s, 1][min(N - 1, s + 1)] = 1.0 - 1.0 / N
        P[s, 1][max(0, s - 1)] += 1.0 / N
    np.testing.assert_array_equal(m.P, P)
    assert m.r.tolist() == [[0, 0]] * (N - 1) + [[0, 1]]
    sd = np.zeros((N, 2))
    sd[0, 0] = sd[N - 1, 1] = 1.0
    np.testing.assert_array_equal(m.reward_noise, sd)
    assert m.start.tolist() == [1.0] + [0.0] * (N - 1) and m.gamma == N / (N + 1)
    pi = solve(m, m.gamma).Q.argmax(-1)
    assert pi.tolist() == [1] * N  # right everywhere is optimal


def test_the_gymnasium_env_draws_the_noise():
    from pgexplore.gym import FiniteMDPEnv

    env = FiniteMDPEnv(_two_state(reward_noise=0.5))
    draws = []
    for i in range(2000):
        env.reset(seed=i)
        draws.append(env.step(0)[1])
    draws = np.asarray(draws)
    assert stats.ttest_1samp(draws, 1.0).pvalue > 1e-3
    assert 0.45 < draws.std() < 0.55
    env.reset(seed=7)
    first = env.step(0)[1]
    env.reset(seed=7)
    assert env.step(0)[1] == first


def test_json_of_a_noisy_builtin_round_trips(tmp_path):
    m = from_spec("deepsea:size=3,deterministic=false")
    back = load_json(save(m, tmp_path / "sea.json"))
    np.testing.assert_array_equal(back.reward_noise, m.reward_noise)
    assert json.loads((tmp_path / "sea.json").read_text())["reward_noise"][0][2] == 1.0
