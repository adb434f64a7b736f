"""Every method's options: a frozen dataclass per method (``--algorithm``), with the defaults,
presets and range checks it declares, and nothing that imports JAX, so that the command line
builds its option table and checks a command line before the engine loads (an input error
answers in about a second).

Each method's module imports its class from here (``ucbvi.UcbviConfig`` is
``configs.UcbviConfig``); the registry names them (``methods.CONFIGS``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

from pgexplore.algorithms.options import number, one_of, option, positive_int
from pgexplore.errors import InvalidArgumentError


@dataclass(frozen=True)
class ValueConfig:
    """What the value-based methods share: the episodes' horizon H, from the preset as for
    Algorithm 1's rows (practical: ceil(3 / (1 - gamma)); theory: (5.9)'s log k horizons)."""

    preset: str = option("practical", "theory | practical: how the episodes' H is chosen")
    horizon: int | None = option(None, "constant trajectory length H")

    def __post_init__(self) -> None:
        one_of("preset", self.preset, ("theory", "practical"))
        positive_int("horizon", self.horizon, optional=True)

    def resolved(self):
        return self


REWARDS = ("auto", "known", "empirical")


BONUSES = ("hoeffding", "bernstein")


# The thesis as written: REINFORCE (4.10), one trajectory per decaying step (Theorem 5.1),
# the barrier (4.1) at every state, the running baseline over every visit.
THESIS = {"estimator": "reinforce", "step_rule": "decay", "minibatch": 1, "barrier_states": "all",
          "baseline_window": 0}


@dataclass(frozen=True)
class PGConfig:
    """Algorithm 1's options: the estimator of section 4.3, the step rule (Theorem 5.1's
    decaying alpha_k or the ``rms`` rule), the minibatch M of (4.13), H, lambda of (4.1) and the
    restart floor epsilon_pp. A None is filled in by the preset (``PRESETS``, ``resolved``) or
    by the formula the thesis gives for it."""

    estimator: str | None = option(None, "reinforce | reinforce-baseline | actor-critic | nstep | "
                                          "td-lambda | npg (default: the preset's)")
    baseline: str = option("running", "reinforce-baseline: constant | running | critic")
    baseline_window: int | None = option(None, "running baseline (4.12): the mean of a state's "
                                               "returns weighs its earlier visits as at most W "
                                               "(0: every visit)")
    nstep: int = option(3, "n of the nstep estimator")
    td_lambda: float = option(0.9, "lambda of TD(lambda)")
    critic_lr: float = option(0.1, "critic step size in [0, 1]")
    beta: float = option(1.0, "truncation beta of (4.10)")
    preset: str = option("practical", "theory | practical schedules")
    step_size: float | None = option(None, "C_alpha (decay), alpha (--constant-step) or the step "
                                           "length (rms)")
    constant_step: bool = option(False, "constant step size (decay rule)")
    step_rule: str | None = option(None, "decay (Thm 5.1) | rms (running-scale step)")
    minibatch: int | None = option(None, "trajectories per update, (4.13)")
    horizon: int | None = option(None, "constant trajectory length H")
    lambda_: float | None = option(None, "regularization lambda of (4.1) (default: Corollary 5.4's "
                                         "formula from the mismatch coefficient)")
    epsilon_pp: float | None = option(None, "restart floor on pi (default 1/(2|A|))")
    barrier_states: str | None = option(None, "where the log barrier (4.1) applies: all | "
                                              "unrewarded (no positive return seen there yet)")

    PRESETS: ClassVar[dict] = {"theory": THESIS, "practical": THESIS}

    def __post_init__(self) -> None:
        from pgexplore.algorithms.schedules import RULES
        from pgexplore.estimators.names import BARRIER_STATES, BASELINES, ESTIMATORS

        if self.estimator is not None:
            one_of("estimator", self.estimator, ESTIMATORS)
        one_of("baseline", self.baseline, BASELINES)
        one_of("preset", self.preset, ("theory", "practical"))
        if self.step_rule is not None:
            one_of("step_rule", self.step_rule, RULES)
        if self.barrier_states is not None:
            one_of("barrier_states", self.barrier_states, BARRIER_STATES)
        positive_int("baseline_window", self.baseline_window, 0, optional=True)
        positive_int("nstep", self.nstep)
        positive_int("minibatch", self.minibatch, optional=True)
        positive_int("horizon", self.horizon, optional=True)
        number("td_lambda", self.td_lambda, 0, 1)
        number("critic_lr", self.critic_lr, 0, 1)
        number("beta", self.beta, 0, 1)
        number("step_size", self.step_size, 0, lo_open=True, optional=True)
        number("lambda", self.lambda_, 0, optional=True)
        number("epsilon_pp", self.epsilon_pp, 0, 1, optional=True)
        if self.constant_step and self.step_size is None:
            raise InvalidArgumentError("constant_step = true needs a step_size")

    def preset_values(self) -> dict:
        return self.PRESETS[self.preset]

    def resolved(self):
        """The choices left open (None) filled in by the preset; a given value always wins."""
        fill = self.preset_values()
        return replace(self, **{k: v for k, v in fill.items() if getattr(self, k) is None})


@dataclass(frozen=True)
class PhasedConfig(PGConfig):
    """Algorithm 2's options: Algorithm 1's and the first phase's length T_0."""

    t0: int = option(1, "Algorithm 2's first phase length T_0")

    def __post_init__(self) -> None:
        super().__post_init__()
        positive_int("t0", self.t0)


COUNT_BONUS = 1.0       # its c


BONUS_STEP_SIZE = 0.3   # its rms step length


# REINFORCE with a running baseline, minibatches of 4 and the rms step.
PRACTICAL = {**THESIS, "estimator": "reinforce-baseline", "step_rule": "rms", "minibatch": 4}


@dataclass(frozen=True)
class PgBonusConfig(PGConfig):
    """pg-bonus's options: Algorithm 1's and the bonus constant c."""

    count_bonus: float | None = option(None, "learn from r + c r_max / sqrt(n(s) + 1), n(s) the "
                                             "run's visits of s in its earlier episodes (default 1)",
                                      strict=True)

    PRESETS: ClassVar[dict] = {"theory": THESIS, "practical": PRACTICAL}

    def __post_init__(self) -> None:
        super().__post_init__()
        number("count_bonus", self.count_bonus, 0, optional=True)


COUNTS = ("cumulative", "step")


# The thesis as written: D fresh Visits per step, theta^{n,0} = 0, every iterate (thinned
# evenly), inner problems by the decaying rule, one trajectory per update.
THESIS_EXPLORE = {**THESIS, "explore_step_rule": "decay", "explore_minibatch": 1,
                  "explore_warm_start": False, "explore_epsilon_pp": None, "ensemble_keep": "spaced",
                  "explore_counts": "step", "explore_stop": False, "explore_reuse": False,
                  "final_lambda": None}


# The practical preset (docs/exploration.md has the measurements behind each): REINFORCE with
# a running baseline (4.12) over about the last 5 visits of a state, both stages with the rms
# rule over minibatches of 4, a warm start floored at 0.05, the last E iterates, counts
# accumulated over the members, an early end of exploration, the task policy learning from
# the exploration, and the final stage's log barrier 1e-3 (annealed) on the states no
# positive return reached yet.
PRACTICAL_EXPLORE = {"estimator": "reinforce-baseline", "step_rule": "rms", "minibatch": 4,
                     "explore_step_rule": "rms", "explore_minibatch": 4, "explore_warm_start": True,
                     "explore_epsilon_pp": 0.05, "ensemble_keep": "last",
                     "explore_counts": "cumulative", "explore_stop": True, "explore_reuse": True,
                     "final_lambda": 1e-3, "barrier_states": "unrewarded", "baseline_window": 5}


@dataclass(frozen=True)
class ExploreConfig(PhasedConfig):
    """Algorithm 5's options: Algorithm 1's (for both stages), the exploration steps N, the
    share of the budget they get, D_n, beta_n, the cover's size, the inner problems' own rule,
    and the final stage (Alg 5 line 18: Algorithm 1 or 2 from ensemble(s0, pi~^N))."""

    explore_steps: int = option(10, "Algorithm 5's N (section 6.2.3 uses N = 10)")
    explore_fraction: float = option(0.5, "share of the budget for exploration (section 6.2.2)")
    estimate_episodes: int = option(50, "D_n Visit episodes per step to estimate d^{pi~^n}")
    explore_threshold: float | None = option(None, "beta of beta_n = beta/|pi~^n| (default 1/|S|)")
    ensemble_size: int = option(32, "iterates kept per exploration step")
    explore_step_size: float | None = option(None, (
        "step constant of the inner problems (default, rms: 0.3; explore: 0.3 at 237.5 or more "
        "updates per inner problem, 0.3 sqrt(237.5/U) at U fewer)"))
    explore_step_rule: str | None = option(None, "decay | rms | rms-state (each state's row by "
                                                 "its own running scale) for the inner problems")
    explore_minibatch: int | None = option(None, "trajectories per inner update")
    explore_warm_start: bool | None = option(None, "start each inner problem from the last iterate")
    explore_epsilon_pp: float | None = option(None, "floor on pi of a warm start")
    ensemble_keep: str | None = option(None, "iterates forming pi^{n+1}: last | spaced")
    ensemble_pool: int | None = option(None, "keep at most this many members in the cover, "
                                             "replacing the one with the least share of the "
                                             "Visits (default: all N + 1)")
    explore_counts: str | None = option(None, "d-hat from every member's Visits (cumulative) or "
                                              "per step (step)")
    explore_stop: bool | None = option(None, "an empty K^n ends the run's exploration")
    explore_reuse: bool | None = option(None, "the task policy also learns from the inner "
                                              "trajectories by truncated per-decision "
                                              "importance weights")
    reuse_truncation: float = option(1.0, "c-bar of those weights, min(c-bar, pi/b) (inf: none)")
    final_algorithm: str = option("pg", "Algorithm 5's last stage: pg | phased")
    visit_prob: float = option(0.5, "Visit share q of the inner problems' simulated resets (5.2)")
    final_visit_prob: float = option(1.0, "the same for the final stage (Alg 5 line 17)")
    final_lambda: float | None = option(None, (
        "log-barrier lambda (4.1) of the final stage, annealed linearly to 0 over it, in place "
        "of the lambda rule there (0 turns it off)"), strict=True)

    PRESETS: ClassVar[dict] = {"theory": THESIS_EXPLORE, "practical": PRACTICAL_EXPLORE}

    def __post_init__(self) -> None:
        from pgexplore.algorithms.schedules import INNER_RULES, KEEPS

        super().__post_init__()
        for key in ("explore_steps", "estimate_episodes", "ensemble_size"):
            positive_int(key, getattr(self, key))
        positive_int("explore_minibatch", self.explore_minibatch, optional=True)
        for key, allowed in (("explore_step_rule", INNER_RULES), ("ensemble_keep", KEEPS),
                             ("explore_counts", COUNTS)):
            if getattr(self, key) is not None:
                one_of(key, getattr(self, key), allowed)
        number("explore_fraction", self.explore_fraction, 0, 1, lo_open=True, hi_open=True)
        number("explore_threshold", self.explore_threshold, 0, lo_open=True, optional=True)
        number("explore_step_size", self.explore_step_size, 0, lo_open=True, optional=True)
        number("explore_epsilon_pp", self.explore_epsilon_pp, 0, 1, optional=True)
        number("visit_prob", self.visit_prob, 0, 1)
        number("final_visit_prob", self.final_visit_prob, 0, 1)
        number("final_lambda", self.final_lambda, 0, optional=True)
        one_of("final_algorithm", self.final_algorithm, ("pg", "phased"))
        c = self.reuse_truncation
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not c > 0:
            raise InvalidArgumentError(f"reuse_truncation = {c!r} must be a number > 0")
        if self.ensemble_pool is not None:
            positive_int("ensemble_pool", self.ensemble_pool, 2)
            counts = self.explore_counts or self.preset_values()["explore_counts"]
            if counts != "cumulative":
                raise InvalidArgumentError("ensemble_pool needs explore_counts = cumulative (each "
                                           "member's own Visits decide which one to replace)")

    def preset_values(self) -> dict:
        fill = self.PRESETS[self.preset]
        if self.lambda_ is not None:  # a given lambda applies to every stage
            fill = {**fill, "final_lambda": None}
        return fill

    def check_run(self, run) -> None:
        """The checks that need the run's shared options."""
        if run.sampling == "generative":
            raise InvalidArgumentError(f"algorithm = {run.algorithm} simulates resets from the real "
                                       "reset model: use sampling = start or uniform, not generative")


# MaxEnt and PC-PG: Algorithm 5's practical choices but no final barrier (with it MaxEnt lost
# crossroads and lock runs, PC-PG came out level); PC-PG's policy optimizes r + b^n and is its
# own task policy, so nothing is reused (``explore_reuse`` can still turn it on). The
# baseline's window helped PC-PG as it helps Algorithm 5 (the lock) and was mixed for MaxEnt
# (crossroads runs lost), which averages every visit.
PRACTICAL_PCPG = {**PRACTICAL_EXPLORE, "final_lambda": None, "explore_reuse": False}


PRACTICAL_MAXENT = {**PRACTICAL_EXPLORE, "final_lambda": None, "baseline_window": 0}


@dataclass(frozen=True)
class MaxentConfig(ExploreConfig):
    """MaxEnt's options: Algorithm 5's (its inner reward has no option of its own)."""

    PRESETS: ClassVar[dict] = {"theory": THESIS_EXPLORE, "practical": PRACTICAL_MAXENT}


@dataclass(frozen=True)
class PcpgConfig(ExploreConfig):
    """PC-PG's options: Algorithm 5's and the bonus constant c."""

    pcpg_bonus_scale: float = option(1.0, "c of the bonus c r_max/(1 - gamma) on the states of "
                                          "K^n, added to r (default 1, the paper's 1/(1 - gamma))")

    PRESETS: ClassVar[dict] = {"theory": THESIS_EXPLORE, "practical": PRACTICAL_PCPG}

    def __post_init__(self) -> None:
        super().__post_init__()
        number("pcpg_bonus_scale", self.pcpg_bonus_scale, 0)
        if self.visit_prob != ExploreConfig.visit_prob:
            raise InvalidArgumentError(
                f"visit_prob = {self.visit_prob!r} does not apply to pcpg: its inner problems "
                "reset from the cover's distribution rho_cov itself (q = 1)")




@dataclass(frozen=True)
class QLearningConfig(ValueConfig):
    """Q-learning's exploration rate and step."""

    epsilon_greedy: float = option(0.1, "probability of a uniform action")
    learning_rate: float = option(0.1, "constant step alpha")

    def __post_init__(self) -> None:
        super().__post_init__()
        number("epsilon_greedy", self.epsilon_greedy, 0, 1)
        number("learning_rate", self.learning_rate, 0, 1, lo_open=True)


UCB_EPSILON = 0.1  # the accuracy eps_1 that sets H


UCB_DELTA = 0.1    # the failure probability delta of iota


UCB_BONUS_SCALE = 1e-4


@dataclass(frozen=True)
class UcbQConfig(ValueConfig):
    """UCB-Q's bonus constant c."""

    bonus_scale: float = option(UCB_BONUS_SCALE, "c of the bonus c r_max/(1 - gamma) sqrt(H iota/k)")

    def __post_init__(self) -> None:
        super().__post_init__()
        number("bonus_scale", self.bonus_scale, 0)


UCBVI_SWEEPS = 20        # value-iteration sweeps per episode (warm-started)


UCBVI_DELTA = 0.1


UCBVI_BONUS_SCALE = 1e-3


@dataclass(frozen=True)
class UcbviConfig(ValueConfig):
    """UCBVI's bonus constant c."""

    ucbvi_bonus_scale: float = option(UCBVI_BONUS_SCALE, "c of the bonus c V_max sqrt(L/n)")
    ucbvi_bonus: str = option("hoeffding", "hoeffding (UCBVI-CH) | bernstein (UCBVI-BF)")
    ucbvi_rewards: str = option("auto", "auto: empirical on an MDP with reward noise, else known "
                                        "| known: r(s, a) | empirical: the mean reward drawn")

    def __post_init__(self) -> None:
        super().__post_init__()
        number("ucbvi_bonus_scale", self.ucbvi_bonus_scale, 0)
        one_of("ucbvi_bonus", self.ucbvi_bonus, BONUSES)
        one_of("ucbvi_rewards", self.ucbvi_rewards, REWARDS)


NPG_STEP = 30.0
NPG_DELTA = 0.1
NPG_BONUS_SCALE = 1e-4
NPG_LOGIT_FLOOR = 30.0
NPG_VARIANCE_BONUS = 0.3
NPG_ENTROPY = 0.0
PSRL_PRIOR_MASS = 0.01


BARRIER_FLOOR = 1e-6


@dataclass(frozen=True)
class OptimisticNpgConfig(ValueConfig):
    """Optimistic NPG's step, schedule, update period, bonus, rewards, sweeps and barrier."""

    npg_step: float = option(NPG_STEP, "eta of pi <- pi exp(eta Q-hat), Q-hat normalized (1.11)")
    npg_step_schedule: str = option(
        "constant", "constant: npg_step | theory: sqrt(2 ln A / U)/r_max for U updates")
    npg_update_every: int = option(1, "K: one optimistic evaluation and step every K episodes")
    npg_bonus_scale: float = option(NPG_BONUS_SCALE, "c of the bonus (c V_max sqrt(L/n), Hoeffding)")
    npg_bonus: str = option("hoeffding", "hoeffding | bernstein (optimism.py)")
    npg_rewards: str = option("auto", "auto: empirical on an MDP with reward noise, else known "
                                      "| known: r(s, a) | empirical: the mean reward drawn")
    npg_sweeps: int = option(20, "policy-evaluation sweeps an update, warm-started")
    npg_barrier: float = option(0.0, "lambda of the log barrier (4.1) in the step (0: off)")
    npg_logit_floor: float = option(NPG_LOGIT_FLOOR, "logits clipped at -floor below each row's best")
    npg_entropy: float = option(NPG_ENTROPY, "tau: logits contracted by 1 - eta tau each step "
                                     "(entropy-regularized NPG; 0: off)")
    npg_critic: str = option("optimistic", "optimistic: Q-hat on the counts' model with the "
                                           "bonuses | posterior: Q on a model drawn from "
                                           "PSRL's posterior, no bonus")
    npg_prior_mass: float = option(PSRL_PRIOR_MASS, "the posterior critic's Dirichlet prior mass per "
                                         "(s, a), as psrl_prior_mass")
    npg_variance_bonus: float = option(NPG_VARIANCE_BONUS, "c_v of the target's variance width c_v sqrt(2 L "
                                            "(Var_r + gamma^2 Var V)/n) (0: off)")

    def __post_init__(self) -> None:
        super().__post_init__()
        number("npg_step", self.npg_step, 0, lo_open=True)
        one_of("npg_step_schedule", self.npg_step_schedule, ("constant", "theory"))
        positive_int("npg_update_every", self.npg_update_every)
        number("npg_bonus_scale", self.npg_bonus_scale, 0)
        one_of("npg_bonus", self.npg_bonus, BONUSES)
        one_of("npg_rewards", self.npg_rewards, REWARDS)
        positive_int("npg_sweeps", self.npg_sweeps)
        number("npg_barrier", self.npg_barrier, 0)
        number("npg_logit_floor", self.npg_logit_floor, 0, lo_open=True)
        number("npg_variance_bonus", self.npg_variance_bonus, 0)
        one_of("npg_critic", self.npg_critic, ("optimistic", "posterior"))
        number("npg_entropy", self.npg_entropy, 0)
        if self.npg_entropy * self.npg_step >= 1:
            raise InvalidArgumentError(f"npg_entropy * npg_step must be below 1 (the logits' "
                                       f"contraction), got {self.npg_entropy} * {self.npg_step}")
        number("npg_prior_mass", self.npg_prior_mass, 0, lo_open=True)



@dataclass(frozen=True)
class PsrlConfig(ValueConfig):
    """PSRL's priors, resampling period and planning sweeps."""

    psrl_prior_mass: float = option(PSRL_PRIOR_MASS, "Dirichlet prior mass per (s, a), spread "
                                    "evenly over the S states (alpha0 = mass/S)")
    psrl_resample_every: int = option(1, "K: a new model from the posterior every K episodes")
    psrl_sweeps: int | None = option(None, "value-iteration sweeps per sample (default H), "
                                           "warm-started")
    psrl_rewards: str = option("auto", "auto: a Normal posterior on an MDP with reward noise, "
                                       "else known | known | empirical")
    psrl_reward_prior_mean: float = option(0.0, "mu0 of each mean reward's Normal prior")
    psrl_reward_prior_precision: float = option(1.0, "tau0 of each mean reward's Normal prior")
    psrl_noise_precision: float = option(1.0, "tau: the reward noise precision the posterior "
                                              "assumes")

    def __post_init__(self) -> None:
        super().__post_init__()
        number("psrl_prior_mass", self.psrl_prior_mass, 0, lo_open=True)
        positive_int("psrl_resample_every", self.psrl_resample_every)
        positive_int("psrl_sweeps", self.psrl_sweeps, optional=True)
        one_of("psrl_rewards", self.psrl_rewards, REWARDS)
        number("psrl_reward_prior_mean", self.psrl_reward_prior_mean)
        number("psrl_reward_prior_precision", self.psrl_reward_prior_precision, 0, lo_open=True)
        number("psrl_noise_precision", self.psrl_noise_precision, 0, lo_open=True)


RLSVI_NOISE_SCALE = 0.1


@dataclass(frozen=True)
class RlsviConfig(ValueConfig):
    """RLSVI's noise scale, prior and planning sweeps."""

    rlsvi_noise_scale: float = option(RLSVI_NOISE_SCALE, "sigma: backup noise sigma r_max/sqrt(n + "
                                                         "lambda)")
    rlsvi_prior_count: float = option(1.0, "lambda: the prior's pseudo-count")
    rlsvi_prior_mean: float = option(0.0, "mu0: each Q's prior mean, a normalized value (x V_max)")
    rlsvi_sweeps: int | None = option(None, "value-iteration sweeps per episode (default H), "
                                            "warm-started")
    rlsvi_rewards: str = option("auto", "auto: empirical on an MDP with reward noise, else known "
                                        "| known | empirical")

    def __post_init__(self) -> None:
        super().__post_init__()
        number("rlsvi_noise_scale", self.rlsvi_noise_scale, 0)
        number("rlsvi_prior_count", self.rlsvi_prior_count, 0, lo_open=True)
        number("rlsvi_prior_mean", self.rlsvi_prior_mean)
        positive_int("rlsvi_sweeps", self.rlsvi_sweeps, optional=True)
        one_of("rlsvi_rewards", self.rlsvi_rewards, REWARDS)
