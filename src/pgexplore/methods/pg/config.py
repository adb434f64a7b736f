"""The policy-gradient family's options (Algorithms 1 and 2, pg-bonus): a frozen dataclass per
method, with the defaults, presets (``presets.py``) and range checks it declares (each
field's ``check``, run by ``options.check_fields``; ``__post_init__`` keeps only the checks
across fields). No JAX: the command line checks a command line before the engine loads."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

from pgexplore.engine.options import Int, Num, OneOf, check_fields, option
from pgexplore.engine.schedule import MAX_HORIZON
from pgexplore.errors import InvalidArgumentError
from pgexplore.estimators.names import BARRIER_STATES, BASELINES, ESTIMATORS
from pgexplore.methods.pg.presets import PRACTICAL, THESIS
from pgexplore.methods.pg.schedule import RULES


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
    nstep: int = option(3, "n of the nstep estimator", Int(1, MAX_HORIZON))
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
    horizon: int | None = option(None, "constant trajectory length H", Int(1, MAX_HORIZON))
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

    def check_run(self, run) -> None:
        """A minibatch larger than the budget would never update: refused."""
        if self.minibatch is not None and self.minibatch > run.episodes:
            raise InvalidArgumentError(
                f"minibatch = {self.minibatch:,} trajectories per update is more than the "
                f"budget of {run.episodes:,} episodes: no update would ever happen")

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

