"""Algorithm 5's options (explore, maxent, pcpg): ``ExploreOptions`` composed with Algorithm
1's ``PGConfig`` one level deep, each method with its own presets (``presets.py``). No JAX."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from pgexplore.engine.options import Int, Num, OneOf, option
from pgexplore.errors import InvalidArgumentError
from pgexplore.methods.explore.presets import (
    PRACTICAL_EXPLORE,
    PRACTICAL_MAXENT,
    PRACTICAL_PCPG,
    THESIS_EXPLORE,
)
from pgexplore.methods.pg.config import T0_HELP, PGConfig
from pgexplore.methods.pg.schedule import STEP_RULES

# Which inner iterates join the cover (``ExploreShape.kept_iterates``).
KEEPS = ("last", "spaced")
# The inner problems' rules: the task's, or each state's row by its own running scale.
INNER_RULES = STEP_RULES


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
        super().check_run(run)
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

    bonus_scale: float = option(1.0, "c of the bonus c r_max/(1 - gamma) on the states of "
                                          "K^n, added to r (default 1, the paper's 1/(1 - gamma))",
                                     Num(0), was="pcpg_bonus_scale")

    PRESETS: ClassVar[dict] = {"theory": THESIS_EXPLORE, "practical": PRACTICAL_PCPG}

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.visit_prob != ExploreOptions.visit_prob:
            raise InvalidArgumentError(
                f"visit_prob = {self.visit_prob!r} does not apply to pcpg: its inner problems "
                "reset from the cover's distribution rho_cov itself (q = 1)")
