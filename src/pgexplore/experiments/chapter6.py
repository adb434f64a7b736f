"""The experiments of thesis chapter 6 as data: one entry per figure, 6.1 to 6.14, and two
beyond the thesis (B.1, B.2: crossroads depth 50 and DeepSea 20 from s0).

Every panel is a RunConfig (the thesis' counts) plus the smaller counts ``--quick`` uses. All
runs use the ``practical`` preset (the ``theory`` step constant, about 1e-4 on crossroads
depth 20, learns nothing in these budgets). Algorithms 1 and 2 use the step constant
C_alpha stated per MDP: chosen from short sweeps (recycling 10, multipath 100, combination
lock and crossroads depth 5/10 1000, crossroads depth 20 1e4) because normalized returns make
gradients small. Algorithm 5 runs with the preset's own defaults (docs/exploration.md).
Where the thesis' budget is not enough for Algorithm 5 (crossroads depth 20), the figure
shows the budget that is, as a panel of its own.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pgexplore.engine.config import RunConfig


@dataclass(frozen=True)
class Panel:
    """One run set of a figure: its config and the counts of ``--quick``."""

    key: str
    label: str
    config: RunConfig
    quick_runs: int
    quick_episodes: int
    quick_overrides: tuple[tuple[str, object], ...] = ()

    def title(self, quick: bool) -> str:
        """The label, with the budget the runs used: "N calls" names the quick budget under
        ``--quick`` (the legends said the thesis' 20,000 where the runs had 12,000)."""
        if not quick:
            return self.label
        return self.label.replace(f"{self.config.episodes:,} calls", f"{self.quick_episodes:,} calls")

    def resolved(self, quick: bool) -> RunConfig:
        if not quick:
            return self.config
        return self.config.replace(runs=self.quick_runs, episodes=self.quick_episodes,
                                   **dict(self.quick_overrides))


@dataclass(frozen=True)
class FigureSpec:
    """A thesis figure: number, caption, the claim in one sentence, panels, plot kind."""

    number: str
    name: str
    caption: str
    claim: str
    kind: str
    panels: tuple[Panel, ...] = ()
    graph: str | None = None
    options: dict = field(default_factory=dict)


def _cfg(mdp: str, algorithm: str, sampling: str, rho: str, runs: int, episodes: int,
         step: float | None, **kw) -> RunConfig:
    return RunConfig(mdp=mdp, algorithm=algorithm, sampling=sampling, rho=rho, runs=runs,
                     episodes=episodes, step_size=step, seed=kw.pop("seed", 0),
                     checkpoint_every=kw.pop("checkpoint_every", 1000), **kw)


REC = "recycling-levels"
CR5, CR10, CR20 = "crossroads:depth=5", "crossroads:depth=10", "crossroads:depth=20"
CR50, SEA20 = "crossroads:depth=50", "deepsea:size=20"

recycling_pg = Panel("recycling-pg", "Algorithm 1, s0 = high", _cfg(REC, "pg", "start", "start", 100, 1000, 10.0), 10, 300)


def _coverage_panels(prefix: str, mdp: str, step: float, runs: int, episodes: int, quick_runs: int,
                     quick_episodes: int) -> tuple[Panel, ...]:
    return (
        Panel(f"{prefix}-uu", "mu uniform, rho uniform", _cfg(mdp, "phased", "uniform", "uniform", runs, episodes, step), quick_runs, quick_episodes),
        Panel(f"{prefix}-us", "mu uniform, rho = s0", _cfg(mdp, "phased", "uniform", "start", runs, episodes, step), quick_runs, quick_episodes),
        Panel(f"{prefix}-ss", "mu = s0, rho = s0", _cfg(mdp, "phased", "start", "start", runs, episodes, step), quick_runs, quick_episodes),
    )


explore10 = Panel("explore10", "Algorithm 5, s0-reset", _cfg(CR10, "explore", "start", "start", 10, 4000, None), 5, 4000)
phased10_s0 = Panel("phased10-s0", "Algorithm 2, s0-reset", _cfg(CR10, "phased", "start", "start", 10, 4000, 1e4, estimator="reinforce-baseline"), 5, 4000)
explore20 = Panel("explore20", "Algorithm 5, s0-reset", _cfg(CR20, "explore", "start", "start", 10, 4000, None), 5, 4000)
explore20_20k = Panel("explore20-20k", "Algorithm 5, s0-reset, 20,000 calls", _cfg(CR20, "explore", "start", "start", 10, 20000, None), 5, 12000)
# Beyond the thesis. DeepSea 20 needs more exploration steps and Visits than the defaults
# (N = 20, D = 100 solved 5 of 10 runs at 50,000 calls in the full reproduce of 2026-12-15;
# the defaults N = 10, D = 50 none).
explore50 = Panel("explore50", "Algorithm 5, s0-reset, 100,000 calls", _cfg(CR50, "explore", "start", "start", 10, 100_000, None), 3, 60_000)
phased50 = Panel("phased50-s0", "Algorithm 2, s0-reset, 100,000 calls", _cfg(CR50, "phased", "start", "start", 10, 100_000, 1e4, estimator="reinforce-baseline"), 3, 60_000)
sea20 = Panel("sea20", "Algorithm 5, s0-reset, 50,000 calls", _cfg(SEA20, "explore", "start", "start", 10, 50_000, None, explore_steps=20, estimate_episodes=100), 3, 20_000)
phased_sea20 = Panel("phased-sea20", "Algorithm 2, s0-reset, 50,000 calls", _cfg(SEA20, "phased", "start", "start", 10, 50_000, 1e4, estimator="reinforce-baseline"), 3, 20_000)

FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec("6.1", "recycling-value", "Recycling robot: value of state high against episodes",
               "Single runs oscillate strongly; a moving average of 10 and the mean with a one-standard-"
               "deviation band over 100 runs show the value of state high rising toward V*.",
               "value", (recycling_pg,), graph=REC),
    FigureSpec("6.2", "recycling-regret", "Value function convergence rates on the recycling robot",
               "The regret of Algorithm 1 grows sublinearly, each run and on average.",
               "regret", (recycling_pg,)),
    FigureSpec("6.3", "recycling-phased", "Error and regret of Algorithm 2 on the recycling robot",
               "With the doubling trick the error falls phase by phase and the regret is sublinear "
               "(20 runs).", "error-regret",
               (Panel("recycling-phased", "Algorithm 2, mu uniform", _cfg(REC, "phased", "uniform", "start", 20, 1000, 10.0), 10, 500),)),
    FigureSpec("6.4", "crossroads5", "Convergence rates on consecutive crossroads traps of depth 5",
               "At depth 5 the difference between coverage (mu uniform) and an s0-reset model is "
               "visible but not significant (100 runs, about 1000 episodes).", "error-regret",
               _coverage_panels("cr5", CR5, 1000.0, 100, 1000, 10, 500), graph=CR5),
    FigureSpec("6.5", "crossroads10", "Convergence rates on crossroads traps of depth 10",
               "At depth 10 the s0-reset runs improve only if the uniform policy happens to reach "
               "the goal; their variance is higher and some runs do not improve at all.",
               "error-regret", _coverage_panels("cr10", CR10, 1000.0, 100, 1000, 10, 500), graph=CR10),
    FigureSpec("6.6", "explore10-mu", "Simulated sampling model mu^n for n = 1, 4, 7 (depth 10)",
               "Algorithm 4 moves the simulated reset distribution from the uniform policy's "
               "(1/4)^n toward the ideal gamma^n, improving the deeper states (10 runs, about 2000 "
               "calls).", "mu", (explore10,), options={"steps": (1, 4, 7)}),
    FigureSpec("6.7", "explore10-compare", "Algorithm 2 against Algorithm 5 on crossroads depth 10, s0-reset",
               "With the same budget of about 4000 calls, the exploring Algorithm 5 ends with a lower "
               "error than Algorithm 2 (10 runs).", "compare", (phased10_s0, explore10)),
    FigureSpec("6.8", "crossroads20", "Convergence rates on crossroads traps of depth 20",
               "With coverage the improvement is small but consistent; from s0 it is not even "
               "visible: the gradient never differs from zero (20 runs, 14 phases, about 16000 "
               "episodes).", "error-regret",
               _coverage_panels("cr20", CR20, 1e4, 20, 16000, 5, 2000), options={"zoom": True}),
    FigureSpec("6.9", "explore20-mu", "Simulated sampling model mu^n for n = 0, 2, 4, 6, 8 (depth 20)",
               "After N = 10 steps and about 2000 calls the final simulated distribution covers "
               "almost every state (10 runs).", "mu", (explore20, explore20_20k), options={"steps": (0, 2, 4, 6, 8)}),
    FigureSpec("6.10", "explore20-alg5", "Algorithm 5 on crossroads depth 20 without coverage",
               "Noisy, but definitely better than the flat curves of Algorithm 2 from s0 in Figure 6.8.",
               "compare", (Panel("cr20-ss-4k", "Algorithm 2, s0-reset", _cfg(CR20, "phased", "start", "start", 10, 4000, 1e4, estimator="reinforce-baseline"), 5, 4000), explore20, explore20_20k)),
    FigureSpec("6.11", "multipath", "Convergence rates in the multipath task",
               "Runs sometimes get stuck on the suboptimal path, with decreasing probability as "
               "episodes grow, both with and without coverage.", "error-regret",
               (Panel("mp-uu", "mu uniform, rho uniform", _cfg("multipath", "phased", "uniform", "uniform", 20, 1000, 100.0), 10, 500),
                Panel("mp-us", "mu uniform, rho = s0", _cfg("multipath", "phased", "uniform", "start", 20, 1000, 100.0), 10, 500),
                Panel("mp-ss", "mu = s0, rho = s0", _cfg("multipath", "phased", "start", "start", 20, 1000, 100.0), 10, 500)),
               graph="multipath"),
    FigureSpec("6.12", "lock", "Convergence rates in the diabolical combination lock",
               "Algorithm 2 makes progress on the combination lock (the thesis shows no numbers).",
               "error-regret",
               (Panel("lock-uu", "mu uniform, rho uniform", _cfg("combination-lock", "phased", "uniform", "uniform", 20, 2000, 1000.0), 10, 500),
                Panel("lock-ss", "mu = s0, rho = s0", _cfg("combination-lock", "phased", "start", "start", 20, 2000, 1000.0), 10, 500)),
               graph="combination-lock"),
    FigureSpec("6.13", "cartpole-frames", "Balancing pole: frames of the learned policy",
               "A stylized cart-pole and frames of the simulator (the thesis shows screenshots).",
               "cartpole-frames"),
    FigureSpec("6.14", "cartpole-curve", "Balanced timesteps over episodes in CartPole",
               "Algorithm 1 on a dynamically discretized CartPole learns to balance longer "
               "(10 runs).", "cartpole-curve"),
    FigureSpec("B.1", "explore50", "Beyond the thesis: crossroads depth 50 from s0",
               "Algorithm 5 learns depth 50 from an s0-reset model within 100,000 calls, where "
               "Algorithm 2 sees no reward (pgexplore's claim, not the thesis').", "compare",
               (phased50, explore50)),
    FigureSpec("B.2", "sea20", "Beyond the thesis: DeepSea 20 from s0",
               "Algorithm 5 (N = 20 steps, D = 100 Visits) learns DeepSea 20 from an s0-reset "
               "model within 50,000 calls, where Algorithm 2 sees no reward (pgexplore's claim).",
               "compare", (phased_sea20, sea20)),
)


def figures(only: list[str] | None = None) -> tuple[FigureSpec, ...]:
    """The figures to build: all, or those whose number or name is in ``only``."""
    if not only:
        return FIGURES
    wanted = set(only)
    known = {f.number for f in FIGURES} | {f.name for f in FIGURES}
    unknown = sorted(wanted - known)
    if unknown:
        from pgexplore.errors import InvalidArgumentError

        raise InvalidArgumentError(f"unknown figure {unknown[0]!r}; known: "
                                   + ", ".join(f"{f.number} ({f.name})" for f in FIGURES))
    return tuple(f for f in FIGURES if f.number in wanted or f.name in wanted)
