"""Every method's options: a frozen dataclass per method (``--algorithm``), with the defaults,
presets and range checks it declares (each field's ``check``, run by ``options.check_fields``;
``__post_init__`` keeps only the checks across fields), and nothing that imports JAX, so that
the command line builds its option table and checks a command line before the engine loads (an input error
answers in about a second).

Each method's module imports its class from here (``ucbvi.UcbviConfig`` is
``configs.UcbviConfig``); the registry names them (``methods.CONFIGS``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

from pgexplore.algorithms.methods.presets import (
    PRACTICAL,
    PRACTICAL_EXPLORE,
    PRACTICAL_MAXENT,
    PRACTICAL_PCPG,
    THESIS,
    THESIS_EXPLORE,
)
from pgexplore.algorithms.options import Int, Num, OneOf, check_fields, option
from pgexplore.algorithms.schedules import INNER_RULES, KEEPS, RULES
from pgexplore.errors import InvalidArgumentError
from pgexplore.estimators.names import BARRIER_STATES, BASELINES, ESTIMATORS


@dataclass(frozen=True)
class ValueConfig:
    """What the value-based methods share: the episodes' horizon H, from the preset as for
    Algorithm 1's rows (practical: ceil(3 / (1 - gamma)); theory: (5.9)'s log k horizons)."""

    preset: str = option("practical", "theory | practical: how the episodes' H is chosen",
                         OneOf(("theory", "practical")))
    horizon: int | None = option(None, "constant trajectory length H", Int())

    def __post_init__(self) -> None:
        check_fields(self)

    def resolved(self):
        return self


REWARDS = ("auto", "known", "empirical")


BONUSES = ("hoeffding", "bernstein")


@dataclass(frozen=True)
class PGConfig:
    """Algorithm 1's options: the estimator of section 4.3, the step rule (Theorem 5.1's
    decaying alpha_k or the ``rms`` rule), the minibatch M of (4.13), H, lambda of (4.1) and the
    restart floor epsilon_pp. A None is filled in by the preset (``PRESETS``, ``resolved``) or
    by the formula the thesis gives for it."""

    estimator: str | None = option(None, "reinforce | reinforce-baseline | actor-critic | nstep | "
                                          "td-lambda | npg (default: the preset's)",
                                   OneOf(ESTIMATORS))
    baseline: str = option("running", "reinforce-baseline: constant | running | critic",
                           OneOf(BASELINES))
    baseline_window: int | None = option(None, "running baseline (4.12): the mean of a state's "
                                               "returns weighs its earlier visits as at most W "
                                               "(0: every visit)", Int(0))
    nstep: int = option(3, "n of the nstep estimator", Int())
    td_lambda: float = option(0.9, "lambda of TD(lambda)", Num(0, 1))
    critic_lr: float = option(0.1, "critic step size in [0, 1]", Num(0, 1))
    beta: float = option(1.0, "truncation beta of (4.10)", Num(0, 1))
    preset: str = option("practical", "theory | practical schedules",
                         OneOf(("theory", "practical")))
    step_size: float | None = option(None, "C_alpha (decay), alpha (--constant-step) or the step "
                                           "length (rms)", Num(0, lo_open=True))
    constant_step: bool = option(False, "constant step size (decay rule)")
    step_rule: str | None = option(None, "decay (Thm 5.1) | rms (running-scale step)",
                                   OneOf(RULES))
    minibatch: int | None = option(None, "trajectories per update, (4.13)", Int())
    horizon: int | None = option(None, "constant trajectory length H", Int())
    lambda_: float | None = option(None, "regularization lambda of (4.1) (default: Corollary 5.4's "
                                         "formula from the mismatch coefficient)", Num(0))
    epsilon_pp: float | None = option(None, "restart floor on pi (default 1/(2|A|))",
                                        Num(0, 1))
    barrier_states: str | None = option(None, "where the log barrier (4.1) applies: all | "
                                              "unrewarded (no positive return seen there yet)",
                                        OneOf(BARRIER_STATES))

    PRESETS: ClassVar[dict] = {"theory": THESIS, "practical": THESIS}

    def __post_init__(self) -> None:
        check_fields(self)
        if self.constant_step and self.step_size is None:
            raise InvalidArgumentError("constant_step = true needs a step_size")

    def preset_values(self) -> dict:
        return self.PRESETS[self.preset]

    def resolved(self):
        """The choices left open (None) filled in by the preset; a given value always wins."""
        fill = self.preset_values()
        return replace(self, **{k: v for k, v in fill.items() if getattr(self, k) is None})


T0_HELP = "Algorithm 2's first phase length T_0"


@dataclass(frozen=True)
class PhasedConfig(PGConfig):
    """Algorithm 2's options: Algorithm 1's and the first phase's length T_0."""

    t0: int = option(1, T0_HELP, Int())


COUNT_BONUS = 1.0       # its c


BONUS_STEP_SIZE = 0.3   # its rms step length


@dataclass(frozen=True)
class PgBonusConfig(PGConfig):
    """pg-bonus's options: Algorithm 1's and the bonus constant c."""

    count_bonus: float | None = option(None, "learn from r + c r_max / sqrt(n(s) + 1), n(s) the "
                                             "run's visits of s in its earlier episodes (default 1)",
                                      Num(0), strict=True)

    PRESETS: ClassVar[dict] = {"theory": THESIS, "practical": PRACTICAL}


COUNTS = ("cumulative", "step")


@dataclass(frozen=True)
class ExploreOptions:
    """Algorithm 5's own options, composed with Algorithm 1's (``PGConfig``, for both stages)
    into the config of each of its methods (explore, maxent, pcpg): T_0 of a phased final
    stage, the exploration steps N, the share of the budget they get, D_n, beta_n, the cover's
    size, the inner problems' own rule, and the final stage (Alg 5 line 18: Algorithm 1 or 2
    from ensemble(s0, pi~^N)). Each method's config is ``(ExploreOptions, PGConfig)`` and its
    own presets, one level deep."""

    t0: int = option(1, T0_HELP, Int())

    explore_steps: int = option(10, "Algorithm 5's N (section 6.2.3 uses N = 10)", Int())
    explore_fraction: float = option(0.5, "share of the budget for exploration (section 6.2.2)",
                                     Num(0, 1, lo_open=True, hi_open=True))
    estimate_episodes: int = option(50, "D_n Visit episodes per step to estimate d^{pi~^n}",
                                   Int())
    explore_threshold: float | None = option(None, "beta of beta_n = beta/|pi~^n| (default 1/|S|)",
                                                Num(0, lo_open=True))
    ensemble_size: int = option(32, "iterates kept per exploration step", Int())
    explore_step_size: float | None = option(None, (
        "step constant of the inner problems (default, rms: 0.3; explore: 0.3 at 237.5 or more "
        "updates per inner problem, 0.3 sqrt(237.5/U) at U fewer)"),
        Num(0, lo_open=True))
    explore_step_rule: str | None = option(None, "decay | rms | rms-state (each state's row by "
                                                 "its own running scale) for the inner problems",
                                        OneOf(INNER_RULES))
    explore_minibatch: int | None = option(None, "trajectories per inner update", Int())
    explore_warm_start: bool | None = option(None, "start each inner problem from the last iterate")
    explore_epsilon_pp: float | None = option(None, "floor on pi of a warm start",
                                                Num(0, 1))
    ensemble_keep: str | None = option(None, "iterates forming pi^{n+1}: last | spaced",
                                         OneOf(KEEPS))
    ensemble_pool: int | None = option(None, "keep at most this many members in the cover, "
                                             "replacing the one with the least share of the "
                                             "Visits (default: all N + 1)", Int(2))
    explore_counts: str | None = option(None, "d-hat from every member's Visits (cumulative) or "
                                              "per step (step)", OneOf(COUNTS))
    explore_stop: bool | None = option(None, "an empty K^n ends the run's exploration")
    explore_reuse: bool | None = option(None, "the task policy also learns from the inner "
                                              "trajectories by truncated per-decision "
                                              "importance weights")
    reuse_truncation: float = option(1.0, "c-bar of those weights, min(c-bar, pi/b) (inf: none)",
                                     Num(0, lo_open=True, finite=False))
    final_algorithm: str = option("pg", "Algorithm 5's last stage: pg | phased",
                                 OneOf(("pg", "phased")))
    visit_prob: float = option(0.5, "Visit share q of the inner problems' simulated resets (5.2)",
                               Num(0, 1))
    final_visit_prob: float = option(1.0, "the same for the final stage (Alg 5 line 17)",
                                     Num(0, 1))
    final_lambda: float | None = option(None, (
        "log-barrier lambda (4.1) of the final stage, annealed linearly to 0 over it, in place "
        "of the lambda rule there (0 turns it off)"), Num(0), strict=True, instead="lambda")

    def __post_init__(self) -> None:
        super().__post_init__()  # PGConfig's, next in each method's config
        if self.ensemble_pool is not None:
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


@dataclass(frozen=True)
class ExploreConfig(ExploreOptions, PGConfig):
    """Algorithm 5's options (``ExploreOptions``) and Algorithm 1's."""

    PRESETS: ClassVar[dict] = {"theory": THESIS_EXPLORE, "practical": PRACTICAL_EXPLORE}


@dataclass(frozen=True)
class MaxentConfig(ExploreOptions, PGConfig):
    """MaxEnt's options: Algorithm 5's (its inner reward has no option of its own)."""

    PRESETS: ClassVar[dict] = {"theory": THESIS_EXPLORE, "practical": PRACTICAL_MAXENT}


@dataclass(frozen=True)
class PcpgConfig(ExploreOptions, PGConfig):
    """PC-PG's options: Algorithm 5's and the bonus constant c."""

    pcpg_bonus_scale: float = option(1.0, "c of the bonus c r_max/(1 - gamma) on the states of "
                                          "K^n, added to r (default 1, the paper's 1/(1 - gamma))",
                                     Num(0))

    PRESETS: ClassVar[dict] = {"theory": THESIS_EXPLORE, "practical": PRACTICAL_PCPG}

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.visit_prob != ExploreOptions.visit_prob:
            raise InvalidArgumentError(
                f"visit_prob = {self.visit_prob!r} does not apply to pcpg: its inner problems "
                "reset from the cover's distribution rho_cov itself (q = 1)")




@dataclass(frozen=True)
class QLearningConfig(ValueConfig):
    """Q-learning's exploration rate and step."""

    epsilon_greedy: float = option(0.1, "probability of a uniform action", Num(0, 1))
    learning_rate: float = option(0.1, "constant step alpha", Num(0, 1, lo_open=True))


UCB_EPSILON = 0.1  # the accuracy eps_1 that sets H


UCB_DELTA = 0.1    # the failure probability delta of iota


UCB_BONUS_SCALE = 1e-4


@dataclass(frozen=True)
class UcbQConfig(ValueConfig):
    """UCB-Q's bonus constant c."""

    bonus_scale: float = option(UCB_BONUS_SCALE, "c of the bonus c r_max/(1 - gamma) sqrt(H iota/k)",
                                Num(0))


UCBVI_SWEEPS = 20        # value-iteration sweeps per episode (warm-started)


UCBVI_DELTA = 0.1


UCBVI_BONUS_SCALE = 1e-3


@dataclass(frozen=True)
class UcbviConfig(ValueConfig):
    """UCBVI's bonus constant c."""

    ucbvi_bonus_scale: float = option(UCBVI_BONUS_SCALE, "c of the bonus c V_max sqrt(L/n)", Num(0))
    ucbvi_bonus: str = option("hoeffding", "hoeffding (UCBVI-CH) | bernstein (UCBVI-BF)",
                              OneOf(BONUSES))
    ucbvi_rewards: str = option("auto", "auto: empirical on an MDP with reward noise, else known "
                                        "| known: r(s, a) | empirical: the mean reward drawn",
                                OneOf(REWARDS))


NPG_STEP = 30.0
NPG_DELTA = 0.1
NPG_BONUS_SCALE = 1e-4
NPG_LOGIT_FLOOR = 30.0
NPG_VARIANCE_BONUS = 0.3
NPG_ENTROPY = 0.0
NPG_STEP_GROWTH = 1.02  # g of eta_k = eta g^k (measured: docs/optimistic_npg.md)
NPG_STEP_CAP = 1e6  # eta_k's ceiling under npg_step_growth (greedy in the last Q-hat well before)
PSRL_PRIOR_MASS = 0.01


BARRIER_FLOOR = 1e-6


@dataclass(frozen=True)
class OptimisticNpgConfig(ValueConfig):
    """Optimistic NPG's step, schedule, update period, bonus, rewards, sweeps and barrier."""

    npg_step: float = option(NPG_STEP, "eta of pi <- pi exp(eta Q-hat), Q-hat normalized (1.11)",
                             Num(0, lo_open=True))
    npg_step_schedule: str = option(
        "constant", "constant: npg_step | theory: sqrt(2 ln A / U)/r_max for U updates",
        OneOf(("constant", "theory")))
    npg_step_growth: float = option(NPG_STEP_GROWTH, "g: eta_k = npg_step g^k at the k-th update, "
                                                     "capped at 1e6 (PMD's increasing steps; 1: "
                                                     "constant; the theory step does not grow)",
                                    Num(1))
    npg_update_every: int = option(1, "K: one optimistic evaluation and step every K episodes",
                                   Int())
    npg_bonus_scale: float = option(NPG_BONUS_SCALE, "c of the bonus (c V_max sqrt(L/n), Hoeffding)",
                                    Num(0))
    npg_bonus: str = option("hoeffding", "hoeffding | bernstein (optimism.py)", OneOf(BONUSES))
    npg_rewards: str = option("auto", "auto: empirical on an MDP with reward noise, else known "
                                      "| known: r(s, a) | empirical: the mean reward drawn",
                              OneOf(REWARDS))
    npg_sweeps: int = option(20, "policy-evaluation sweeps an update, warm-started", Int())
    npg_barrier: float = option(0.0, "lambda of the log barrier (4.1) in the step (0: off)", Num(0))
    npg_logit_floor: float = option(NPG_LOGIT_FLOOR, "logits clipped at -floor below each row's best",
                                    Num(0, lo_open=True))
    npg_entropy: float = option(NPG_ENTROPY, "tau: logits contracted by 1 - eta tau each step "
                                     "(entropy-regularized NPG; 0: off)", Num(0))
    npg_critic: str = option("optimistic", "optimistic: Q-hat on the counts' model with the "
                                           "bonuses | posterior: Q on a model drawn from "
                                           "PSRL's posterior, no bonus",
                             OneOf(("optimistic", "posterior")))
    npg_prior_mass: float = option(PSRL_PRIOR_MASS, "the posterior critic's Dirichlet prior mass per "
                                         "(s, a), as psrl_prior_mass", Num(0, lo_open=True))
    npg_variance_bonus: float = option(NPG_VARIANCE_BONUS, "c_v of the target's variance width c_v sqrt(2 L "
                                            "(Var_r + gamma^2 Var V)/n) (0: off)", Num(0))

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.npg_entropy > 0 and self.npg_step_growth > 1:
            raise InvalidArgumentError(f"npg_entropy = {self.npg_entropy} needs a constant step (its "
                                       f"contraction 1 - eta tau must stay positive): set "
                                       f"npg_step_growth = 1, not {self.npg_step_growth}")
        if self.npg_entropy * self.npg_step >= 1:
            raise InvalidArgumentError(f"npg_entropy * npg_step must be below 1 (the logits' "
                                       f"contraction), got {self.npg_entropy} * {self.npg_step}")


@dataclass(frozen=True)
class PsrlConfig(ValueConfig):
    """PSRL's priors, resampling period and planning sweeps."""

    psrl_prior_mass: float = option(PSRL_PRIOR_MASS, "Dirichlet prior mass per (s, a), spread "
                                    "evenly over the S states (alpha0 = mass/S)", Num(0, lo_open=True))
    psrl_resample_every: int = option(1, "K: a new model from the posterior every K episodes", Int())
    psrl_sweeps: int | None = option(None, "value-iteration sweeps per sample (default H), "
                                           "warm-started", Int())
    psrl_rewards: str = option("auto", "auto: a Normal posterior on an MDP with reward noise, "
                                       "else known | known | empirical", OneOf(REWARDS))
    psrl_reward_prior_mean: float = option(0.0, "mu0 of each mean reward's Normal prior", Num())
    psrl_reward_prior_precision: float = option(1.0, "tau0 of each mean reward's Normal prior",
                                                Num(0, lo_open=True))
    psrl_noise_precision: float = option(1.0, "tau: the reward noise precision the posterior "
                                              "assumes", Num(0, lo_open=True))


RLSVI_NOISE_SCALE = 0.1


@dataclass(frozen=True)
class RlsviConfig(ValueConfig):
    """RLSVI's noise scale, prior and planning sweeps."""

    rlsvi_noise_scale: float = option(RLSVI_NOISE_SCALE, "sigma: backup noise sigma r_max/sqrt(n + "
                                                         "lambda)", Num(0))
    rlsvi_prior_count: float = option(1.0, "lambda: the prior's pseudo-count", Num(0, lo_open=True))
    rlsvi_prior_mean: float = option(0.0, "mu0: each Q's prior mean, a normalized value (x V_max)",
                                     Num())
    rlsvi_sweeps: int | None = option(None, "value-iteration sweeps per episode (default H), "
                                            "warm-started", Int())
    rlsvi_rewards: str = option("auto", "auto: empirical on an MDP with reward noise, else known "
                                        "| known | empirical", OneOf(REWARDS))
