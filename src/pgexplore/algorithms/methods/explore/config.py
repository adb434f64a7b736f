"""Algorithm 5's options, and the presets that fill the ones left open."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from pgexplore.algorithms.methods.pg import THESIS, PhasedConfig
from pgexplore.algorithms.options import number, one_of, option, positive_int
from pgexplore.errors import InvalidArgumentError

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


__all__ = ["ExploreConfig", "MaxentConfig", "PcpgConfig"]
