"""The episode loop shared by Algorithms 1, 2 and 5, as a pure JAX scan over a Schedule.

One row of the schedule is one call to the real sampling model. ``run_chunk`` advances R
independent runs (vmap) over a chunk of rows (lax.scan); the per-episode key is
``fold_in(run_key, episode)``, so a run's numbers do not depend on R, on the chunking or on
where a resumed run restarted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pgexplore.algorithms.metrics import dense_values, pairwise_sum, sparse_values
from pgexplore.algorithms.schedules import KIND_ESTIMATE, KIND_INNER, KIND_PG, RMS_DECAY
from pgexplore.estimators.estimators import (
    CriticState,
    EstimatorParams,
    EstimatorSpec,
    estimate,
    init_critic,
    scatter_add,
)
from pgexplore.estimators.returns import discounted_returns
from pgexplore.estimators.reuse import reuse_gradient
from pgexplore.policies import policy_cdf, row_max, row_sum, sample_from_cdf, softmax_policy
from pgexplore.sampling.models import Counters, visit_runs
from pgexplore.sampling.rollout import Trajectory, rollout_from_uniforms
from pgexplore.sampling.tables import EnvTables, is_deterministic
from pgexplore.sampling.threefry import uniform_columns


@dataclass(frozen=True)
class EngineStatic:
    """Sizes and choices that fix the compiled program.

    sampling: "reset" (mu-reset, mu = start or uniform) or "generative" (reset to state
    n mod S, round robin).  explore: Algorithm 5 (Visit-simulated resets).  steps: N.
    ensemble_size: E iterates kept per step.  metrics: how the exact err/regret terms are
    computed on the rows that ask for them: off | dense | sparse (``algorithms.metrics``);
    metric_grid: some row skips the metrics (a real branch on the row's flag).
    metric_sweeps: the sparse way's cap on warm-started sweeps.
    restarts: the schedule has restart rows (the epsilon_pp mixing is compiled in).
    truncates: some row's horizon H^k is below max_horizon (trajectories are cut to it).
    accumulates: some update sums several episodes (minibatch (4.13); the sum is carried).
    normalizes: some update follows the ``rms`` rule (its running scale is carried).
    state_rms: the inner problems' updates scale each state's row by its own running mean
    (``rms-state``, ``rms_state_scale``); the final stage keeps the global scale.
    cumulative_counts: Algorithm 5 estimates d^{pi~^n} from the Visits of every member so
    far, each member's D Visits drawn when it joined (else D fresh Visits of pi~^n per step).
    reuse: Algorithm 5's task policy learns from the inner trajectories too
    (``estimators.reuse``), and the final stage starts from it.
    pool: the cover keeps at most this many members (0: all N + 1): once full, each step's
    member replaces the one with the least share of the Visits (``_victim``).
    inner: the inner problems' reward. "known": Algorithm 5's r^n = 1{K^n}. "maxent": MaxEnt's
    (Hazan et al. 2019) Frank-Wolfe reward, the smoothed entropy gradient -log(d-hat + 1/S) - 1
    rescaled to [0, 1] (the uniform mixture of the members is Frank-Wolfe with step 1/(n + 1)).
    "pcpg": PC-PG's (Agarwal et al. 2020) r + b^n, b^n = ``bonus`` on K^n (the tabular
    indicator bonus); its policy is the task policy, so the final stage continues it.
    count_bonus: Algorithms 1 and 2 learn from r + bonus / sqrt(n(s) + 1), n(s) the run's
    visits of s in its earlier episodes (``d_counts``; 0 on terminal states): a count-based
    exploration bonus, which decays as the states are visited.
    """

    n_states: int
    n_actions: int
    max_horizon: int
    spec: EstimatorSpec
    sampling: str = "reset"
    explore: bool = False
    steps: int = 0
    ensemble_size: int = 1
    metrics: str = "dense"
    metric_grid: bool = False
    metric_sweeps: int = 1
    restarts: bool = True
    truncates: bool = True
    accumulates: bool = False
    normalizes: bool = False
    state_rms: bool = False
    cumulative_counts: bool = False
    reuse: bool = False
    pool: int = 0
    inner: str = "known"
    count_bonus: bool = False


class EngineParams(NamedTuple):
    """Numbers of a run (traced). P: the dense (S, A, S) kernel of the dense metrics, prob:
    the (S, A, K) successor probabilities of the sparse ones ((1, 1, 1) placeholders when
    unused); rho: error distribution; v_star: V*(rho).
    Algorithm 5: warm_start: theta^{n,0} starts from the last inner iterate (projected onto
    the row's floor) instead of 0; stop_empty: a run whose K^n is empty ends its exploration
    there and spends the rest of its exploration calls on the final stage, with
    final_alpha / final_normalize / final_batch (the final stage's first step, its rule and
    its minibatch). reuse_truncation: c-bar of the reuse weights; reuse_alpha: the task policy's
    step length there (the ``rms`` rule); reuse_floor: epsilon_pp, the floor the final stage
    starts from. bonus: PC-PG's bonus on K^n, c r_max / (1 - gamma); with ``count_bonus``,
    the c r_max of its bonus."""

    env: EnvTables
    P: jax.Array
    prob: jax.Array
    mu_cdf: jax.Array
    rho: jax.Array
    v_star: jax.Array
    estimator: EstimatorParams
    explore_beta: jax.Array
    visit_prob: jax.Array
    final_visit_prob: jax.Array
    estimate_episodes: jax.Array
    warm_start: jax.Array
    stop_empty: jax.Array
    final_alpha: jax.Array
    final_normalize: jax.Array
    final_batch: jax.Array
    reuse_truncation: jax.Array
    reuse_alpha: jax.Array
    reuse_floor: jax.Array
    bonus: jax.Array


class RunState(NamedTuple):
    """Everything one run carries from episode to episode (checkpointed as is).

    grad_sum: the estimates summed since the last update ((1, 1) when no update sums
    several); grad_n: how many.  rms: (2,) the ``rms`` rule's running mean of ||g||^2 and
    its update count, reset at each restart ((S + 1, 2) with ``state_rms``: each state's row,
    then the global one).  Algorithm 5: members: policies in the ensemble
    pi~ that Visit follows (pi^0 included); step_on: this step's iterates are being stored;
    final: the run is in its final optimization (Alg 5 line 18 on).  metric_v: V^{pi_k} at
    the last metric row, the sparse metrics' warm start ((1,) otherwise).  theta_task /
    task_rms: with reuse, the task policy learned from the inner trajectories and its rms
    state ((1, 1) / unused otherwise).  target: the ensemble slot this step's member goes to;
    newest: the slot of the last completed member; exclude: a slot Visit leaves out (the one
    being replaced, -1: none); member_counts: with a pool, each slot's Visit counts ((1, 1)
    otherwise)."""

    theta: jax.Array
    critic: CriticState
    counters: Counters
    reward: jax.Array
    d_counts: jax.Array
    ensemble: jax.Array      # (N + 1, E, S, A) policy tables; row 0 is pi^0 (uniform)
    dhat_hist: jax.Array     # (max(N, 1), S) estimated d^{pi~^n}
    k_hist: jax.Array        # (max(N, 1), S) poorly visited sets K^n
    grad_sum: jax.Array
    grad_n: jax.Array
    rms: jax.Array
    members: jax.Array
    step_on: jax.Array
    final: jax.Array
    metric_v: jax.Array
    theta_task: jax.Array
    task_rms: jax.Array
    target: jax.Array
    newest: jax.Array
    exclude: jax.Array
    member_counts: jax.Array


class EpisodeRecord(NamedTuple):
    """Per-episode outputs: return (normalized, under the MDP's reward, also on the inner
    problems of Algorithm 5, whose reward differs; NaN on its Visit-only estimate episodes),
    length, calls and steps so far, V^{pi_k}(rho),
    err_rho(pi_k) (1.29), the regret term V*(rho) - V_{H^k}^{pi_k}(rho) of (5.12) (these three
    NaN off the metric grid), and whether theta is still finite after the update (a NaN
    stops the run on the host). The regret is summed on the host (``regret_curve``)."""

    ret: jax.Array
    length: jax.Array
    calls: jax.Array
    steps: jax.Array
    value: jax.Array
    error: jax.Array
    regret_term: jax.Array
    finite: jax.Array


class PackedRecords(NamedTuple):
    """What ``run_chunk`` returns per episode, in two arrays rather than one per field:
    ``floats`` (T, 3, R) = (ret, value, regret term), ``counts`` (T, 4, R) int32 = (length, calls,
    steps, finite). Each output array of the episode loop is an update and a transpose to
    compile; ``unpack_records`` makes the ``EpisodeRecord`` on the host."""

    floats: jax.Array
    counts: jax.Array


def unpack_records(packed: PackedRecords, v_star) -> EpisodeRecord:
    """NumPy ``EpisodeRecord`` of (R, T) arrays; err = V*(rho) - V in float32 (IEEE
    subtraction: the bits the program gave when it computed err itself)."""
    ret, value, term = np.asarray(packed.floats).transpose(1, 2, 0)
    length, calls, steps, finite = np.asarray(packed.counts).transpose(1, 2, 0)
    return EpisodeRecord(ret, length, calls, steps, value, np.float32(v_star) - value, term,
                         finite.astype(bool))


def regret_curve(term: np.ndarray) -> np.ndarray:
    """Regret (5.12) per episode from the terms of ``EpisodeRecord`` (R, K), float64: the sum
    of the terms so far, each term off the metric grid taken by linear interpolation between
    the grid points on either side (the grid holds episode 0 and the last; with every episode
    on it this is the plain running sum). NaN where no term was computed (metrics off)."""
    term = np.asarray(term, np.float64)
    out = np.full(term.shape, np.nan)
    k = np.arange(term.shape[1])
    for r in range(term.shape[0]):
        on = np.isfinite(term[r])
        if on.any():
            out[r] = np.cumsum(np.interp(k, k[on], term[r, on]))
    return out


def init_state(static: EngineStatic, params: EngineParams) -> RunState:
    """One run's starting state, as NumPy arrays (the driver stacks and places them; building
    them with jnp compiled a small program per leaf, about 1 s of a run's start-up)."""
    S, A, N, E = static.n_states, static.n_actions, static.steps, static.ensemble_size
    f32 = np.float32
    return RunState(
        theta=np.zeros((S, A), f32), critic=CriticState(np.zeros(S, f32), np.zeros(S, f32)),
        counters=Counters(np.zeros((), np.int32), np.zeros((), np.int32)),
        reward=np.asarray(params.env.r),
        d_counts=np.zeros(S, f32),
        ensemble=np.full((static.pool or N + 1, E, S, A), 1.0 / A, f32),
        dhat_hist=np.zeros((max(N, 1), S), f32),
        k_hist=np.zeros((max(N, 1), S), bool),
        grad_sum=np.zeros((S, A) if static.accumulates else (1, 1), f32),
        grad_n=np.zeros((), np.int32), rms=np.zeros((S + 1, 2) if static.state_rms else 2, f32),
        members=np.ones((), np.int32), step_on=np.zeros((), bool),
        final=np.asarray(not static.explore),
        metric_v=np.zeros(S if static.metrics == "sparse" else 1, f32),
        theta_task=np.zeros((S, A) if static.reuse else (1, 1), f32),
        task_rms=np.zeros(2, f32),
        target=np.ones((), np.int32), newest=np.zeros((), np.int32),
        exclude=np.full((), -1, np.int32),
        member_counts=np.zeros((static.pool, S) if static.pool else (1, 1), f32),
    )


def count_bonus_reward(r: jax.Array, counts: jax.Array, terminal: jax.Array,
                       bonus: jax.Array) -> jax.Array:
    """r(s, a) + bonus / sqrt(n(s) + 1) on the non-terminal states (S, A): pg-bonus's reward,
    n (S,) the visits so far (a count bonus in the manner of MBIE-EB, Strehl and Littman 2008,
    on states)."""
    # sqrt and a division, both correctly rounded: rsqrt's vectorized and scalar code gave
    # other bits for a batch of one run than for several.
    return r + jnp.where(terminal, 0.0, bonus / jnp.sqrt(counts + 1.0))[:, None]


def safe_theta(theta: jax.Array, epsilon_pp: jax.Array) -> jax.Array:
    """The logits closest to ``theta`` (mixing toward uniform) with pi(a|s) >= epsilon_pp.

    pi' = (1 - eta) pi + eta / A per state with the smallest eta in [0, 1] that works
    (Algorithm 2 line 9). A state already above the floor (eta = 0) keeps its logits as they
    are, so theta = 0 (uniform) is returned unchanged, bit for bit (log pi recentred gave up to
    5e-7 instead of 0 for 7, 8, 10, 11 or 12 actions).
    """
    A = theta.shape[1]
    pi = softmax_policy(theta)
    low = -row_max(-pi)
    eta = jnp.clip((epsilon_pp - low) / jnp.maximum(1.0 / A - low, 1e-30), 0.0, 1.0)
    mixed = (1.0 - eta) * pi + eta / A
    out = jnp.log(mixed)
    return jnp.where(eta > 0.0, out - row_sum(out) / A, theta)


def truncate(traj: Trajectory, horizon: jax.Array) -> Trajectory:
    """Cut a trajectory sampled with the maximum horizon to its scheduled H^k."""
    H = traj.states.shape[0]
    t = jnp.arange(H)
    cut = traj.length > horizon
    valid = traj.valid & (t < horizon)
    ext = jnp.concatenate([traj.states, traj.last_state[None]])
    last = jnp.where(cut, ext[jnp.minimum(horizon, H)], traj.last_state)
    return Trajectory(traj.states, traj.actions, jnp.where(valid, traj.rewards, 0.0), valid, last,
                      jnp.minimum(traj.length, horizon), traj.terminated & ~cut,
                      traj.truncated | cut)


def _discounted_return(traj: Trajectory, gamma: jax.Array, spec: EstimatorSpec) -> jax.Array:
    """(1 - gamma) sum_t gamma^t r_t, the episode's normalized return.

    For the REINFORCE estimators it is Q-hat_0, computed by the same call as theirs, which
    XLA then computes once (measured: the separate sum over t cost about 1.8 ns per step of
    REINFORCE at R = 100); the others sum over t.
    """
    if spec.name in ("reinforce", "reinforce-baseline"):
        return discounted_returns(traj, gamma)[0]
    t = jnp.arange(traj.rewards.shape[0], dtype=traj.rewards.dtype)
    return (1.0 - gamma) * jnp.sum(gamma**t * traj.rewards)


def _uniform_index(u: jax.Array, n: jax.Array | int) -> jax.Array:
    """floor(u n) in {0, ..., n - 1}: each index within 2^-23 of probability 1/n (a float32
    uniform has 2^23 levels)."""
    return jnp.minimum((u * n).astype(jnp.int32), n - 1)


def _member_cdf(u_step: jax.Array, u_slot: jax.Array, ensemble: jax.Array,
                n_valid: jax.Array, newest: jax.Array, newest_slot: jax.Array,
                exclude: jax.Array) -> jax.Array:
    """The CDF of an ensemble member of pi~^n: a slot uniformly among the first n_valid but
    ``exclude`` (a pool's slot being rewritten; -1: none), or ``newest_slot`` when
    ``newest``, then an iterate uniformly (the ensemble of ensembles, Definition 5.7 and Alg 5
    line 15).

    The CDF is taken of the chosen (S, A) table only, not of the whole (N + 1, E, S, A)
    ensemble (row by row, so the same bits)."""
    skip = exclude >= 0
    pick = _uniform_index(u_step, n_valid - skip.astype(n_valid.dtype))
    pick = pick + (skip & (pick >= exclude)).astype(pick.dtype)
    step = jnp.where(newest, newest_slot, pick)
    member = ensemble[step, _uniform_index(u_slot, ensemble.shape[1])]
    return policy_cdf(member)


def _start_states(noise: EpisodeNoise, static: EngineStatic, params: EngineParams, row: dict,
                  ensemble: jax.Array | None, episode, states: RunState
                  ) -> tuple[jax.Array, jax.Array]:
    """One call to the (possibly simulated) reset for each of R runs: (s0, Visit steps
    charged), each (R,). Algorithm 5 Visits a member of its pi~: always on estimate rows
    (q = 1; the newest member with cumulative counts), else with q of the row; a run in its
    final stage Visits with the final stage's q on every row."""
    u_mu, u_step, u_slot, u_mix = noise.u_reset
    if static.sampling == "generative":
        s = jnp.broadcast_to((episode % static.n_states).astype(jnp.int32), u_mu.shape)
    else:
        s = jax.vmap(sample_from_cdf, in_axes=(None, 0))(params.mu_cdf, u_mu)
    if not static.explore:
        return s, jnp.zeros(s.shape, jnp.int32)
    estimating = (row["kind"] == KIND_ESTIMATE) & ~states.final
    newest = estimating & static.cumulative_counts
    member_cdf = jax.vmap(_member_cdf)(u_step, u_slot, ensemble, states.members, newest,
                                       states.newest, states.exclude)
    s_v, steps = visit_runs(noise.key, params.env, member_cdf, s)
    visit_prob = jnp.where(estimating, 1.0,
                           jnp.where((row["kind"] == KIND_INNER) & ~states.final, params.visit_prob,
                                     params.final_visit_prob))
    use = u_mix < visit_prob
    return jnp.where(use, s_v, s), jnp.where(use, steps, 0)


class EpisodeNoise(NamedTuple):
    """One episode's randomness: the key of its Visit (Algorithm 5 only, else None), the
    reset's uniforms (start state; Visit's ensemble step and member, and whether to Visit)
    and the rollout's uniforms."""

    key: jax.Array | None
    u_reset: jax.Array
    u_action: jax.Array
    u_next: jax.Array | None


RESET_UNIFORMS = 4


def episode_noises(static: EngineStatic, keys: jax.Array, env: EnvTables) -> EpisodeNoise:
    """The numbers of one episode of R runs from their keys (R,), in one uniform call (each
    Threefry call site costs compile time, about 0.1 s): the reset's RESET_UNIFORMS, then H
    for the actions and, unless the MDP is deterministic, H for the next states. Arrays are
    runs-minor, (n, R), column i the numbers ``uniform(keys[i], n)`` in that order:
    Threefry on counters-major blocks runs faster than a vmap of it (4.5 -> 3.0 ns per
    number) and the rollout's loop over t reads row t as it is. Algorithm 5's Visit draws from
    the same keys: its ``counter_uniform`` blocks are disjoint from these, so no split."""
    H, lead = static.max_horizon, RESET_UNIFORMS
    deterministic = is_deterministic(env)
    u = uniform_columns(keys, lead + (H if deterministic else 2 * H))
    u_next = None if deterministic else u[lead + H:]
    return EpisodeNoise(keys if static.explore else None, u[:lead], u[lead:lead + H], u_next)


NOISE_AXES = EpisodeNoise(0, 1, 1, 1)  # one run's numbers: key i, column i of the rest


def _running_scale(rms: jax.Array, norm2: jax.Array) -> tuple[jax.Array, jax.Array]:
    """One step of the ``rms`` recursion for state(s) rms (..., 2) = (v, updates so far) and
    squared norm(s) norm2 (...): (1 / sqrt(v-hat), the updated (v, n)), v-hat bias-corrected."""
    v = RMS_DECAY * rms[..., 0] + (1.0 - RMS_DECAY) * norm2
    n = rms[..., 1] + 1.0
    v_hat = v / (1.0 - RMS_DECAY ** n)
    return jax.lax.rsqrt(jnp.where(v_hat > 0.0, v_hat, 1.0)), jnp.stack([v, n], axis=-1)


def rms_scale(rms: jax.Array, grad: jax.Array, alpha: jax.Array, apply: jax.Array,
              normalize: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(the step's alpha, the new running state) of the ``rms`` rule for ``grad``: alpha /
    sqrt(v-hat) with v the running mean of ||grad||^2 (decay RMS_DECAY, bias-corrected), rms =
    (v, updates so far); ``alpha`` as it is where not ``normalize``."""
    # A sum of exactly zero (no reward seen) carries no scale and is not averaged in. The
    # scale is one number per run, applied by a product (a division fused into the table's
    # update rounded differently under XLA's two CPU emitters).
    norm2 = pairwise_sum((grad * grad).reshape(-1))
    inv, moved = _running_scale(rms, norm2)
    return (jnp.where(normalize, alpha * inv, alpha),
            jnp.where(apply & normalize & (norm2 > 0.0), moved, rms))


def rms_state_scale(rms: jax.Array, grad: jax.Array, alpha: jax.Array, apply: jax.Array,
                    normalize: jax.Array, final: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``rms_scale`` per state for grad (S, A): alpha / sqrt(v-hat_s) (S, 1), v_s the running
    mean of ||grad_s||^2 over the updates with grad_s != 0, each row bias-corrected by its own
    count; rms (S + 1, 2), the last row the global rule's state, which applies when ``final``
    (the final stage keeps the global scale; both are carried, only the one applied moves)."""
    g_alpha, g_rms = rms_scale(rms[-1], grad, alpha, apply, normalize & final)
    rows = rms[:-1]
    norm2 = row_sum(grad * grad)[..., 0]
    inv, moved = _running_scale(rows, norm2)
    moves = apply & normalize & ~final & (norm2 > 0.0)
    rows = jnp.where(moves[:, None], moved, rows)
    per_state = jnp.where(normalize, alpha * inv, alpha)[:, None]
    return (jnp.where(final, g_alpha, per_state), jnp.concatenate([rows, g_rms[None]]))


def _update(static: EngineStatic, st: RunState, grad: jax.Array, alpha: jax.Array,
            apply: jax.Array, normalize: jax.Array) -> RunState:
    """theta after one more estimate: summed into the minibatch, applied when ``apply``
    (theta += alpha sum, ``decay``; or alpha sum / sqrt(v-hat), ``rms``, v the running mean
    of ||sum||^2 with decay RMS_DECAY, bias-corrected; the scale of the sum cancels)."""
    if static.accumulates:
        grad = st.grad_sum + grad
    rms = st.rms
    if static.state_rms:
        alpha, rms = rms_state_scale(rms, grad, alpha, apply, normalize, st.final)
    elif static.normalizes:
        alpha, rms = rms_scale(rms, grad, alpha, apply, normalize)
    step = alpha * grad
    if static.accumulates:
        theta = jnp.where(apply, st.theta + step, st.theta)
        return st._replace(theta=theta, grad_sum=jnp.where(apply, 0.0, grad),
                           grad_n=jnp.where(apply, 0, st.grad_n + 1), rms=rms)
    return st._replace(theta=st.theta + step, rms=rms)


def _victim(member_counts: jax.Array, counts: jax.Array, members: jax.Array) -> jax.Array:
    """The pool slot to replace: the member with the least share of the Visits, sum_s
    n_j(s) / n(s) (n_j its D Visits' counts, n all members'): the one whose states the others
    visit anyway (the thesis' Conclusions: fitness = visitation of poorly visited states)."""
    share = (member_counts / jnp.maximum(counts, 1.0)).sum(axis=1)
    valid = jnp.arange(member_counts.shape[0]) < members
    return jnp.argmin(jnp.where(valid, share, jnp.inf)).astype(jnp.int32)


def _fresh_optimizer(st: RunState) -> RunState:
    """A stage starts: no minibatch in progress, no running scale."""
    return st._replace(grad_sum=jnp.zeros_like(st.grad_sum), grad_n=jnp.zeros_like(st.grad_n),
                       rms=jnp.zeros_like(st.rms))


def _select(pred: jax.Array, a, b):
    """a where ``pred`` else b, leaf by leaf; ``pred`` has the leaves' leading (run) shape."""
    def pick(x, y):
        return jnp.where(pred.reshape(pred.shape + (1,) * (x.ndim - pred.ndim)), x, y)

    return jax.tree.map(pick, a, b)


def episode_step(static: EngineStatic, params: EngineParams, states: RunState, row: dict,
                 noise: EpisodeNoise, episode: jax.Array
                 ) -> tuple[RunState, tuple[jax.Array, jax.Array], jax.Array]:
    """One row of the schedule for R runs (leading axis of ``states``; ``noise`` runs-minor):
    one call to the real sampling model each. Returns the new states, (return, length) (R,)
    of the episodes and pi_k (R, S, A), the policies they sampled with.

    The row is shared by all runs, so its branches are real branches, taken here, outside
    the vmap over runs, and each branch vmaps a one-run function: JAX then traces each
    function once, batched, rather than once per run and again under the cond's batching
    rule (Algorithm 5's tracing 0.48 -> 0.44 s; the same program). Where runs differ (a run
    of Algorithm 5 that ended its exploration early), selects per run decide.
    """
    S = static.n_states
    env = params.env
    # Algorithm 5's ensemble (N + 1, E, S, A) stays out of every branch below (a branch copies
    # what passes through it); it is read for the reset and written at the end.
    ensemble = states.ensemble
    if static.explore:
        states = states._replace(ensemble=None)

    # Alg 5 line 18: theta^0 of the final stage, 0 (uniform) or, with reuse, the task policy
    # learned from the inner trajectories, floored at epsilon_pp; PC-PG's policy goes on.
    def _final_start(st: RunState) -> jax.Array:
        if static.reuse:
            return safe_theta(st.theta_task, params.reuse_floor)
        if static.inner == "pcpg":
            return safe_theta(st.theta, params.reuse_floor)
        return jnp.zeros_like(st.theta)

    # Algorithm 5 lines 6-8: a new exploration step n. K^n = {s: d-hat(s) <= beta_n}, beta_n =
    # beta / |pi~^n| (the thesis' beta/n, counted from |pi~^0| = 1), r^n = 1{K^n}; theta^{n,0}
    # is 0 or (warm start) the last iterate, floored by the restart below. A run whose K^n is
    # empty ends its exploration (``stop_empty``).
    def begin_step(st: RunState) -> RunState:
        n = jnp.minimum(row["phase"], max(static.steps - 1, 0))
        counted = st.members if static.cumulative_counts else 1
        dhat = st.d_counts / (jnp.maximum(params.estimate_episodes, 1.0) * counted)
        K = (dhat <= params.explore_beta / st.members) & ~env.terminal
        st = st._replace(dhat_hist=st.dhat_hist.at[n].set(dhat), k_hist=st.k_hist.at[n].set(K))
        st = _fresh_optimizer(st._replace(critic=init_critic(S)))
        if static.inner == "maxent":
            # MaxEnt's Frank-Wolfe step: the entropy's gradient -log(d-hat + sigma) - 1, mapped
            # affinely onto [0, 1] (the linear subproblem's maximizer is the same); no stop.
            sigma = 1.0 / S
            grad = jnp.log((1.0 + sigma) / (dhat + sigma)) / jnp.log((1.0 + sigma) / sigma)
            task = jnp.where(env.terminal, 0.0, grad)
            stop = jnp.asarray(False)
        else:
            task = K.astype(env.r.dtype) * (params.bonus if static.inner == "pcpg" else 1.0)
            stop = params.stop_empty & ~jnp.any(K)
        reward = jnp.broadcast_to(task[:, None].astype(env.r.dtype), env.r.shape)
        inner = st._replace(
            theta=jnp.where(params.warm_start, st.theta, 0.0), step_on=jnp.asarray(True),
            reward=reward + env.r if static.inner == "pcpg" else reward,
            d_counts=st.d_counts if static.cumulative_counts else jnp.zeros_like(st.d_counts))
        if static.pool:
            inner = _make_room(inner)
        final = st._replace(theta=_final_start(st), reward=env.r, final=jnp.asarray(True))
        return _select(stop, final, inner)

    # A full pool: this step's member replaces the one owning the least of the Visits.
    def _make_room(st: RunState) -> RunState:
        full = st.members >= static.pool
        victim = _victim(st.member_counts, st.d_counts, st.members)
        target = jnp.where(full, victim, st.members)
        counts = jnp.where(full, st.member_counts[victim], 0.0)
        return st._replace(target=target, exclude=jnp.where(full, victim, -1),
                           d_counts=st.d_counts - counts,
                           member_counts=st.member_counts.at[target].set(
                               jnp.where(full, 0.0, st.member_counts[target])))

    # Alg 5 line 18 (runs that ended their exploration early are there already).
    def begin_final(st: RunState) -> RunState:
        fresh = _fresh_optimizer(st._replace(theta=_final_start(st), critic=init_critic(S),
                                             reward=env.r, final=jnp.asarray(True)))
        return _select(st.final, st, fresh)

    unchanged = lambda st: st  # noqa: E731
    was_final = states.final
    if static.explore:
        states = jax.lax.cond(row["step_start"],
                              jax.vmap(lambda st: _select(st.final, st, begin_step(st))),
                              unchanged, states)
        states = jax.lax.cond(row["final_start"], jax.vmap(begin_final), unchanged, states)
    # On a large table the mixing costs several full passes, and only restart rows need it.
    # A run in its final stage ignores the restarts of exploration rows, and one that got
    # there early keeps its iterate at the final stage's first row.
    if static.restarts:
        def restart(st: RunState, was_final) -> RunState:
            on = jnp.where(row["final_start"], ~was_final, (row["kind"] == KIND_PG) | ~st.final)
            fresh = _fresh_optimizer(st._replace(theta=safe_theta(st.theta, row["floor"])))
            return _select(on, fresh, st)

        states = jax.lax.cond(row["restart"], jax.vmap(restart), lambda st, _: st, states,
                              was_final)
    pi = jax.vmap(softmax_policy)(states.theta)

    # One reset per row, outside the estimate/gradient branch, so that Visit (a loop) is
    # compiled once.
    s0, vsteps = _start_states(noise, static, params, row, ensemble, episode, states)

    def estimate_episode(st: RunState, s0, vsteps):
        counters = Counters(st.counters.resets + 1, st.counters.steps + vsteps)
        st = st._replace(d_counts=st.d_counts.at[s0].add(1.0), counters=counters)
        if static.pool:
            st = st._replace(member_counts=st.member_counts.at[st.newest, s0].add(1.0))
        return st, (jnp.float32(jnp.nan), jnp.int32(0))

    def gradient_episode(st: RunState, noise: EpisodeNoise, pi, s0, vsteps):
        # Algorithm 5's inner problems reward per run (1{K^n}); Algorithms 1 and 2 share the
        # MDP's reward, so the rollout's (s, a) rows are built once for all runs, not per run.
        task_env = env._replace(r=st.reward) if static.explore else env
        if static.count_bonus:
            task_env = env._replace(r=count_bonus_reward(env.r, st.d_counts, env.terminal,
                                                         params.bonus))
        traj = rollout_from_uniforms(task_env, policy_cdf(pi), s0, noise.u_action, noise.u_next)
        if static.truncates:
            traj = truncate(traj, row["horizon"])
        est_params = params.estimator._replace(lambda_=row["lambda_"])
        grad, critic = estimate(traj, st.theta, st.critic, env.terminal, env.gamma,
                                static.max_horizon, static.spec, est_params)
        alpha, apply, normalize = row["alpha"], row["apply"], row["normalize"]
        if static.explore:
            # A run already in its final stage, on an exploration row: the final stage's step.
            early = st.final & (row["kind"] != KIND_PG)
            alpha = jnp.where(early, params.final_alpha, alpha)
            apply = jnp.where(early, st.grad_n + 1 >= params.final_batch, apply)
            normalize = jnp.where(early, params.final_normalize, normalize)
        counters = Counters(st.counters.resets + 1, st.counters.steps + vsteps + traj.length)
        if static.reuse:
            # The task policy learns from this inner trajectory (behaviour pi, known exactly).
            target = softmax_policy(st.theta_task)
            g_task = reuse_gradient(traj, target, pi, env.r[traj.states, traj.actions], env.gamma,
                                    params.reuse_truncation)
            learn = ~st.final & (row["kind"] == KIND_INNER)
            step, task_rms = rms_scale(st.task_rms, g_task, params.reuse_alpha, learn,
                                       jnp.asarray(True))
            st = st._replace(theta_task=jnp.where(learn, st.theta_task + step * g_task, st.theta_task),
                             task_rms=task_rms)
        st = _update(static, st._replace(critic=critic, counters=counters), grad, alpha, apply,
                     normalize)
        if static.count_bonus:
            st = st._replace(d_counts=scatter_add(st.d_counts, traj.states,
                                                  traj.valid.astype(st.d_counts.dtype)))
        if static.explore or static.count_bonus:
            # The episode's return under the MDP's reward, whatever reward the step optimizes
            # (a fixed-order sum: the same bits under either of XLA's CPU emitters).
            t = jnp.arange(traj.rewards.shape[0], dtype=traj.rewards.dtype)
            r_true = jnp.where(traj.valid, env.r[traj.states, traj.actions], 0.0)
            return st, ((1.0 - env.gamma) * pairwise_sum(env.gamma**t * r_true), traj.length)
        return st, (_discounted_return(traj, env.gamma, static.spec), traj.length)

    gradient_runs = jax.vmap(gradient_episode, in_axes=(0, NOISE_AXES, 0, 0, 0))
    if not static.explore:
        states, (ret, length) = gradient_runs(states, noise, pi, s0, vsteps)
        return states, (ret, length), pi

    def mixed(st, nz):
        # Every run samples a trajectory; on an estimate row the runs still exploring keep
        # their Visit-only estimate instead.
        grad_st, out = gradient_runs(st, nz, pi, s0, vsteps)
        est_st, est_out = jax.vmap(estimate_episode)(st, s0, vsteps)
        take = (row["kind"] == KIND_ESTIMATE) & ~st.final
        return _select(take, est_st, grad_st), _select(take, est_out, out)

    all_estimate = (row["kind"] == KIND_ESTIMATE) & ~jnp.any(states.final)
    states, (ret, length) = jax.lax.cond(
        all_estimate, lambda st, nz: jax.vmap(estimate_episode)(st, s0, vsteps), mixed, states,
        noise)

    # Algorithm 5 line 15: pi_k joins the ensemble, one (S, A) table written in place; the
    # padding rows of a chunk (not active) leave it as it was (``run_chunk`` does not).
    slot = jnp.maximum(row["slot"], 0)

    def store(ens, pi, s0, st):
        # ``s0 >= 0`` (always true) makes the write depend on Visit, hence on the member's
        # read of the ensemble: without that order XLA copied the whole ensemble twice per
        # episode to keep the read safe from the in-place write (an explore chunk 3.7 -> 1.4 s;
        # a test checks).
        keep = ((row["kind"] == KIND_INNER) & (row["slot"] >= 0) & row["active"] & st.step_on
                & (s0 >= 0))
        step = jnp.minimum(st.target, ens.shape[0] - 1)
        return ens.at[step, slot].set(jnp.where(keep, pi, ens[step, slot]))

    ensemble = jax.vmap(store)(ensemble, pi, s0, states)
    # The step's last iterate is stored: pi^{n+1} joins pi~ (in a new slot, or in place of the
    # member it replaced).
    done = row["step_end"] & states.step_on & row["active"]
    grew = done & (states.target == states.members)
    states = states._replace(members=states.members + grew.astype(jnp.int32),
                             step_on=states.step_on & ~done,
                             newest=jnp.where(done, states.target, states.newest),
                             target=jnp.where(done, states.members + grew.astype(jnp.int32),
                                              states.target),
                             exclude=jnp.where(done, -1, states.exclude))
    if static.reuse:
        # The metrics follow the task policy: the one learning from the exploration.
        pi = _select(states.final, pi, jax.vmap(softmax_policy)(states.theta_task))
    return states._replace(ensemble=ensemble), (ret, length), pi


def episode_metrics(static: EngineStatic, params: EngineParams, pi: jax.Array, horizon: jax.Array,
                    V0: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(V^{pi_k}(rho), V*(rho) - truncated V (5.1), the sparse warm start for next time): the
    error's and the regret's terms, for pi (R, S, A); V0 (R, S) is this time's warm start."""
    env = params.env
    if static.metrics == "sparse":
        value, trunc, V = sparse_values(env.succ, params.prob, env.r, env.gamma, pi, params.rho,
                                        horizon, V0, static.metric_sweeps)
        return value, params.v_star - trunc, V
    value, trunc = dense_values(params.P, env.r, env.gamma, pi, params.rho, horizon,
                                static.max_horizon)
    return value, params.v_star - trunc, V0


def as_two_runs(chunk, static, params, states, run_keys: jax.Array, rows: dict,
                episodes: jax.Array):
    """``chunk`` (a ``run_chunk``) for one run, computed as two copies of it and cut back:
    XLA compiles a batch of one differently, and some reductions then round otherwise."""
    two = lambda x: jnp.concatenate([x, x])  # noqa: E731
    out = chunk(static, params, jax.tree.map(two, states), two(run_keys), rows, episodes)
    return jax.tree.map(lambda x: x[:1], out[0]), jax.tree.map(lambda x: x[..., :1], out[1])


def run_chunk(static: EngineStatic, params: EngineParams, states: RunState, run_keys: jax.Array,
              rows: dict, episodes: jax.Array) -> tuple[RunState, PackedRecords]:
    """Advance R runs (leading axis of ``states`` and ``run_keys``) over a chunk of rows.

    ``rows`` holds the chunk's schedule arrays plus ``active`` (padding rows leave the state
    untouched); ``episodes`` are the global episode indices of the rows. Sampling, updates
    and the exact metrics run for all R runs at once (the noise runs-minor,
    ``episode_noises``). Episode n of run i uses the key fold_in(run_key_i, n) whatever the
    chunking, so a resumed run gets the same numbers. Records come packed, run axis last
    (``PackedRecords``). With the ``rms`` rule a batch of one run is computed as two copies:
    XLA compiles a batch of one differently, and the rule's scale came out in other bits
    (Algorithm 1 with ``rms``, 1 run against the same run among 3).
    """
    if run_keys.shape[0] == 1 and static.normalizes:
        return as_two_runs(run_chunk, static, params, states, run_keys, rows, episodes)
    def metrics(pis, V0, horizon):
        if pis.shape[0] == 1:
            # XLA compiles a batch of one differently, its reductions in another order (a
            # lone run's curves differed in the last bits from its curves among other runs).
            out = episode_metrics(static, params, jnp.concatenate([pis, pis]), horizon,
                                  jnp.concatenate([V0, V0]))
            return jax.tree.map(lambda x: x[:1], out)
        return episode_metrics(static, params, pis, horizon, V0)

    def skip(pis, V0, horizon):
        nan = jnp.full(pis.shape[:1], jnp.nan, jnp.float32)
        return nan, nan, V0

    # Where pi_k is softmax(theta) of the state the row starts from (no restart or exploration
    # row changes theta first), a grid's metric branch runs before the step, on the carried
    # theta: a branch on the step's (R, S, A) policies needs them materialized every episode,
    # 2.4 ms an episode at 100,000 states (14.5-17.2 ms without metrics; docs/metrics.md).
    before = static.metrics != "off" and static.metric_grid and not (static.explore
                                                                     or static.restarts)

    def episode(sts, x):
        row, n = x
        noise = episode_noises(static, jax.vmap(lambda k: jax.random.fold_in(k, n))(run_keys),
                               params.env)
        if before:
            value, regret_term, metric_v = jax.lax.cond(
                row["metric"], lambda th, V0, h: metrics(jax.vmap(softmax_policy)(th), V0, h),
                skip, sts.theta, sts.metric_v, row["horizon"])
        new, (ret, length), pis = episode_step(static, params, sts, row, noise, n)
        if static.metrics == "off":
            value = regret_term = jnp.full(pis.shape[:1], jnp.nan, jnp.float32)
        else:
            if not before:  # the branch on the step's policies
                args = (pis, new.metric_v, row["horizon"])
                value, regret_term, metric_v = (
                    jax.lax.cond(row["metric"], metrics, skip, *args) if static.metric_grid
                    else metrics(*args))
            new = new._replace(metric_v=metric_v)
        keep = row["active"]
        # Padding rows leave the state as it was; the ensemble (N + 1, E, S, A), too large to
        # select per episode, is guarded where it is written (``episode_step``).
        new_ensemble = new.ensemble
        new, old = new._replace(ensemble=None), sts._replace(ensemble=None)
        if static.explore:
            # One branch instead of a select per field: 8 kernels fewer to compile (Algorithm
            # 5's compile 0.08 s less); a select costs nothing extra on large states, where
            # the branch's copies cost 5% (workload (d), 10,000 states).
            new = jax.lax.cond(keep, lambda a, b: a, lambda a, b: b, new, old)
        else:
            new = jax.tree.map(lambda a, b: jnp.where(keep, a, b), new, old)
        new = new._replace(ensemble=new_ensemble)
        finite = jnp.all(jnp.isfinite(new.theta), axis=(1, 2))
        return new, PackedRecords(
            jnp.stack([ret, value, regret_term]),
            jnp.stack([length, new.counters.resets, new.counters.steps, finite.astype(jnp.int32)]))

    return jax.lax.scan(episode, states, (rows, episodes))


__all__ = ["KIND_PG", "EngineParams", "EngineStatic", "EpisodeNoise", "EpisodeRecord", "PackedRecords",
           "RunState", "as_two_runs", "episode_metrics", "episode_noises", "episode_step", "init_state",
           "regret_curve", "run_chunk", "safe_theta", "truncate", "unpack_records"]
