"""The value family's options (random, Q-learning, UCB-Q, UCBVI, optimistic NPG, PSRL, RLSVI):
a frozen dataclass per method with its defaults and declared range checks, and the family's
constants. No JAX: the command line checks a command line before the engine loads."""

from __future__ import annotations

from dataclasses import dataclass, fields

from pgexplore.engine.options import Int, Num, OneOf, check_fields, option
from pgexplore.engine.schedule import MAX_HORIZON
from pgexplore.errors import InvalidArgumentError


@dataclass(frozen=True)
class ValueConfig:
    """What the value-based methods share: the episodes' horizon H, from the preset as for
    Algorithm 1's rows (practical: ceil(3 / (1 - gamma)); theory: (5.9)'s log k horizons)."""

    preset: str = option("practical", "theory | practical: how the episodes' H is chosen",
                         OneOf(("theory", "practical")))
    horizon: int | None = option(None, "constant trajectory length H", Int(1, MAX_HORIZON))

    def __post_init__(self) -> None:
        check_fields(self)

    def resolved(self):
        return self


def check_setting_keys(name: str, config, finite: bool, pairs: tuple = (),
                       discounted_only: tuple = ()) -> None:
    """Refuse a key of the other setting, given (not at its default), naming the one that
    applies: ``pairs`` ((discounted key, finite key), ...), e.g. ("bonus_scale",
    "stage_bonus_scale"), the finite keys defaulting to None; ``discounted_only``: keys with no
    finite counterpart (the finite setting plans by backward induction over the H steps)."""
    defaults = {f.name: f.default for f in fields(config)}
    for discounted, staged in pairs:
        if finite and getattr(config, discounted) != defaults[discounted]:
            raise InvalidArgumentError(
                f"{name} {discounted} = {getattr(config, discounted)!r} applies to the "
                f"discounted setting; setting = finite takes {staged}")
        if not finite and getattr(config, staged) is not None:
            raise InvalidArgumentError(
                f"{name} {staged} = {getattr(config, staged)!r} applies to setting = finite; "
                f"the discounted setting takes {discounted}")
    for key in discounted_only if finite else ():
        if getattr(config, key) != defaults[key]:
            raise InvalidArgumentError(
                f"{name} {key} = {getattr(config, key)!r} applies to the discounted setting; "
                "setting = finite plans by backward induction over the H steps")


REWARDS = ("auto", "known", "empirical")


BONUSES = ("hoeffding", "bernstein")


@dataclass(frozen=True)
class QLearningConfig(ValueConfig):
    """Q-learning's exploration rate and step."""

    epsilon_greedy: float = option(0.1, "probability of a uniform action", Num(0, 1))
    learning_rate: float = option(0.1, "constant step alpha", Num(0, 1, lo_open=True))


UCB_EPSILON = 0.1  # the accuracy eps_1 that sets H


UCB_DELTA = 0.1    # the failure probability delta of iota


UCB_BONUS_SCALE = 1e-4
# The finite setting's c of c r_max sqrt(H^3 iota/t): Jin et al. (2018) leave it an absolute
# constant, 1 under preset theory; the default is measured (docs/baselines.md).
UCB_Q_PAPER_SCALE = 1.0
UCB_Q_STAGE_SCALE = 1e-3


@dataclass(frozen=True)
class UcbQConfig(ValueConfig):
    """UCB-Q's bonus constant c; the finite setting's c."""

    bonus_scale: float = option(UCB_BONUS_SCALE, "c of the bonus c r_max/(1 - gamma) sqrt(H iota/k)",
                                Num(0))
    stage_bonus_scale: float | None = option(
        None, "setting = finite: c of the bonus c r_max sqrt(H^3 iota/t) (default: measured; "
              "preset theory: 1)", Num(0))


UCBVI_SWEEPS = 20        # value-iteration sweeps per episode (warm-started)


UCBVI_DELTA = 0.1


UCBVI_BONUS_SCALE = 1e-3
# The finite setting's c of c H r_max L sqrt(1/n): Azar, Osband and Munos (2017), Alg. 3,
# take 7 (preset theory); the default is measured (docs/baselines.md, "UCBVI in the finite
# setting").
UCBVI_PAPER_SCALE = 7.0
UCBVI_BF_PAPER_SCALE = 1.0  # UCBVI-BF's constants (8, 14/3, 100^2) sit in its three terms
UCBVI_STAGE_SCALE = 0.003


@dataclass(frozen=True)
class UcbviConfig(ValueConfig):
    """UCBVI's bonus constant c, its width and its rewards; the finite setting's c."""

    bonus_scale: float = option(UCBVI_BONUS_SCALE, "c of the bonus c V_max sqrt(L/n)", Num(0),
                                was="ucbvi_bonus_scale")
    bonus: str = option("hoeffding", "hoeffding (UCBVI-CH) | bernstein (UCBVI-BF)",
                        OneOf(BONUSES), was="ucbvi_bonus")
    stage_bonus_scale: float | None = option(
        None, "setting = finite: c of the bonus c H r_max L sqrt(1/n) (default: measured; "
              "preset theory: Azar et al.'s 7, UCBVI-BF's 1)", Num(0))
    rewards: str = option("auto", "auto: empirical on an MDP with reward noise, else known "
                                  "| known: r(s, a) | empirical: the mean reward drawn",
                          OneOf(REWARDS), was="ucbvi_rewards")


NPG_STEP = 30.0
NPG_DELTA = 0.1
NPG_BONUS_SCALE = 1e-4
NPG_LOGIT_FLOOR = 30.0
NPG_VARIANCE_BONUS = 0.3
NPG_ENTROPY = 0.0
NPG_STEP_GROWTH = 1.02  # g of eta_k = eta g^k (measured: docs/optimistic_npg.md)
NPG_SWEEPS = 20  # the discounted evaluation's warm-started sweeps an update
NPG_STEP_CAP = 1e6  # eta_k's ceiling under step_growth (greedy in the last Q-hat well before)
PSRL_PRIOR_MASS = 0.01


BARRIER_FLOOR = 1e-6


@dataclass(frozen=True)
class OptimisticNpgConfig(ValueConfig):
    """Optimistic NPG's step, schedule, update period, bonus, rewards, sweeps and barrier."""

    step: float = option(NPG_STEP, "eta of pi <- pi exp(eta Q-hat), Q-hat normalized (1.11)",
                         Num(0, lo_open=True), was="npg_step")
    step_schedule: str = option(
        "constant", "constant: step | theory: sqrt(2 ln A / U)/r_max for U updates",
        OneOf(("constant", "theory")), was="npg_step_schedule")
    step_growth: float = option(NPG_STEP_GROWTH, "g: eta_k = step g^k at the k-th update, capped "
                                                 "at 1e6 (PMD's increasing steps; 1: constant; "
                                                 "the theory step does not grow)",
                                Num(1), was="npg_step_growth")
    update_every: int = option(1, "K: one optimistic evaluation and step every K episodes",
                               Int(), was="npg_update_every")
    bonus_scale: float = option(NPG_BONUS_SCALE, "c of the bonus (c V_max sqrt(L/n), Hoeffding)",
                                Num(0), was="npg_bonus_scale")
    bonus: str = option("hoeffding", "hoeffding | bernstein (optimism.py)", OneOf(BONUSES),
                        was="npg_bonus")
    stage_bonus_scale: float | None = option(
        None, "setting = finite: c of the bonus c H r_max L sqrt(1/n) (default ucbvi's "
              "measured one)", Num(0))
    rewards: str = option("auto", "auto: empirical on an MDP with reward noise, else known "
                                  "| known: r(s, a) | empirical: the mean reward drawn",
                          OneOf(REWARDS), was="npg_rewards")
    sweeps: int = option(NPG_SWEEPS, "policy-evaluation sweeps an update, warm-started "
                                     "(the discounted setting)", Int(), was="npg_sweeps")
    barrier: float = option(0.0, "lambda of the log barrier (4.1) in the step (0: off)", Num(0),
                            was="npg_barrier")
    logit_floor: float = option(NPG_LOGIT_FLOOR, "logits clipped at -floor below each row's best",
                                Num(0, lo_open=True), was="npg_logit_floor")
    entropy: float = option(NPG_ENTROPY, "tau: logits contracted by 1 - eta tau each step "
                                         "(entropy-regularized NPG; 0: off)", Num(0),
                            was="npg_entropy")
    critic: str = option("optimistic", "optimistic: Q-hat on the counts' model with the "
                                       "bonuses | posterior: Q on a model drawn from "
                                       "PSRL's posterior, no bonus",
                         OneOf(("optimistic", "posterior")), was="npg_critic")
    prior_mass: float = option(PSRL_PRIOR_MASS, "the posterior critic's Dirichlet prior mass per "
                                                "(s, a), as PSRL's prior_mass",
                               Num(0, lo_open=True), was="npg_prior_mass")
    variance_bonus: float = option(NPG_VARIANCE_BONUS, "c_v of the target's variance width c_v "
                                                       "sqrt(2 L (Var_r + gamma^2 Var V)/n) "
                                                       "(0: off)", Num(0), was="npg_variance_bonus")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.entropy > 0 and self.step_growth > 1:
            raise InvalidArgumentError(f"entropy = {self.entropy} needs a constant step (its "
                                       f"contraction 1 - eta tau must stay positive): set "
                                       f"step_growth = 1, not {self.step_growth}")
        if self.entropy * self.step >= 1:
            raise InvalidArgumentError(f"entropy * step must be below 1 (the logits' "
                                       f"contraction), got {self.entropy} * {self.step}")


PSRL_ACTS = ("plan", "stationary")
PSRL_ELSEWHERE = ("auto", "one", "all")
PSRL_DRAWS = ("johnk", "gamma")  # methods.value.dirichlet
# elsewhere = auto draws the exact posterior (all) up to this many entries S^2 A: its draw
# costs S^2 A components an episode against S A (K + 1), 2-5x the episode's time at this size
# and 7-17x at DeepSea 10's 20,402 (benchmarks/RESULTS.md, "PSRL's exact posterior").
PSRL_EXACT_ENTRIES = 4096


@dataclass(frozen=True)
class PsrlConfig(ValueConfig):
    """PSRL's priors, resampling period and planning sweeps."""

    prior_mass: float = option(PSRL_PRIOR_MASS, "Dirichlet prior mass per (s, a), spread "
                                                "evenly over the S states (alpha0 = mass/S)",
                               Num(0, lo_open=True), was="psrl_prior_mass")
    resample_every: int = option(1, "K: a new model from the posterior every K episodes", Int(),
                                 was="psrl_resample_every")
    acts: str = option("plan", "plan: the sampled model's H-step plan, a rule per step "
                               "(Osband et al. 2013) | stationary: one greedy policy of "
                               "warm-started sweeps for the episode", OneOf(PSRL_ACTS))
    elsewhere: str = option("auto", "with acts = plan: the posterior mass of the states no "
                                    "draw reached, spread over them as the exact Dirichlet "
                                    "(all; S^2 A memory), on one random state (one), or all up "
                                    f"to S^2 A = {PSRL_EXACT_ENTRIES} and one beyond (auto)",
                            OneOf(PSRL_ELSEWHERE))
    draw: str = option("johnk", "the Dirichlet sampler: johnk (Johnk's rejection method with "
                                "an exact fallback, 15x faster at DeepSea 50) | gamma "
                                "(normalized Gamma draws): the same distribution, other bits",
                       OneOf(PSRL_DRAWS))
    sweeps: int | None = option(None, "with acts = stationary: value-iteration sweeps per "
                                      "sample (default H), warm-started", Int(),
                                was="psrl_sweeps")
    rewards: str = option("auto", "auto: a Normal posterior on an MDP with reward noise, "
                                  "else known | known | empirical", OneOf(REWARDS),
                          was="psrl_rewards")
    reward_prior_mean: float = option(0.0, "mu0 of each mean reward's Normal prior", Num(),
                                      was="psrl_reward_prior_mean")
    reward_prior_precision: float = option(1.0, "tau0 of each mean reward's Normal prior",
                                           Num(0, lo_open=True), was="psrl_reward_prior_precision")
    noise_precision: float = option(1.0, "tau: the reward noise precision the posterior "
                                         "assumes", Num(0, lo_open=True), was="psrl_noise_precision")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.acts == "stationary" and self.elsewhere == "all":
            raise InvalidArgumentError("elsewhere = 'all' applies to acts = 'plan'; the "
                                       "stationary variant samples with 'one'")
        if self.acts == "plan" and self.sweeps is not None:
            raise InvalidArgumentError(
                f"sweeps = {self.sweeps}: the H-step plan (acts = 'plan') is H backward "
                "steps; sweeps applies to acts = 'stationary'")

    def elsewhere_for(self, n_states: int, n_actions: int) -> str:
        """The posterior's elsewhere mass as drawn on an MDP of ``n_states`` x ``n_actions``:
        ``elsewhere``, with auto read as all where S^2 A <= ``PSRL_EXACT_ENTRIES`` under acts
        = plan, else one."""
        if self.elsewhere != "auto":
            return self.elsewhere
        small = n_states * n_states * n_actions <= PSRL_EXACT_ENTRIES
        return "all" if self.acts == "plan" and small else "one"


RLSVI_NOISE_SCALE = 0.1
RLSVI_STAGE_NOISE_SCALE = 0.3  # the finite setting's sigma (measured: docs/baselines.md)


@dataclass(frozen=True)
class RlsviConfig(ValueConfig):
    """RLSVI's noise scale, prior and planning sweeps."""

    noise_scale: float = option(RLSVI_NOISE_SCALE, "sigma: backup noise sigma r_max/sqrt(n + "
                                                   "lambda)", Num(0), was="rlsvi_noise_scale")
    stage_noise_scale: float | None = option(
        None, "setting = finite: sigma of each stage's noise (default: measured, 0.3)", Num(0))
    prior_count: float = option(1.0, "lambda: the prior's pseudo-count", Num(0, lo_open=True),
                                was="rlsvi_prior_count")
    prior_mean: float = option(0.0, "mu0: each Q's prior mean, a normalized value (x V_max)",
                               Num(), was="rlsvi_prior_mean")
    sweeps: int | None = option(None, "value-iteration sweeps per episode (default H), "
                                      "warm-started", Int(), was="rlsvi_sweeps")
    rewards: str = option("auto", "auto: empirical on an MDP with reward noise, else known "
                                  "| known | empirical", OneOf(REWARDS), was="rlsvi_rewards")
