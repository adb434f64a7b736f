"""``explore``: Algorithm 5 (policy gradient with exploration), whose first stage is Algorithm 4
(the iterative exploration strategy that simulates a covering reset model from s0).

Exploration step n (Alg 5 lines 5-15): D_n Visits of the cover pi~^n estimate d-hat^n; the
poorly visited states K^n = {s: d-hat^n(s) <= beta_n} get the inner reward r^n = 1{K^n};
policy gradient on r^n from the simulated reset ensemble(s0, pi~^n) (5.2) gives pi^{n+1},
whose last E iterates join the cover. The final stage (line 18 on) is Algorithm 1 or 2 on the
MDP's reward from ensemble(s0, pi~^N). Beyond the thesis (docs/exploration.md): a warm start
of each inner problem, an early end when K^n is empty, counts accumulated over the members,
a pool of at most P members, and the task policy learning from the inner trajectories by
truncated importance weights (``estimators.reuse``).

``make_method`` takes the inner reward as a parameter (``InnerReward``): ``pcpg`` and
``maxent`` are this method with PC-PG's and MaxEnt's inner rewards.
"""

from __future__ import annotations

import jax

from pgexplore.engine.protocol import Method
from pgexplore.exact.gradients import softmax
from pgexplore.methods.explore import records
from pgexplore.methods.explore.build import build as build_explore
from pgexplore.methods.explore.config import ExploreConfig
from pgexplore.methods.explore.episode import make_episode
from pgexplore.methods.explore.state import KNOWN, InnerReward

# XLA's CPU backend compiles each fused kernel through its MLIR fusion emitters (its
# default). Algorithm 5's program holds about twice the kernels of Algorithm 1's, and XLA's
# older emitters compile it in about 0.55 s less (2.4 -> 1.8 s in one process) for 3-5% more
# time per chunk, the same numbers; on Algorithm 1 they cost 12% of REINFORCE's throughput, so
# only Algorithm 5 and its variants ask for them (benchmarks/README.md, "Algorithm 5's compile").
EMITTER_OPTION = "xla_cpu_use_fusion_emitters"


def hold(static, keep, new, old):
    """The states after a row, ``old`` on padding rows. The ensemble (N + 1, E, S, A), too
    large to select per episode, is guarded where it is written (``episode.store``). One
    branch instead of a select per field: 8 kernels fewer to compile (Algorithm 5's compile
    0.08 s less); a select costs nothing extra on large states, where the branch's copies
    cost 5% (workload (d), 10,000 states)."""
    ens = new.ensemble
    new, old = new._replace(ensemble=None), old._replace(ensemble=None)
    return jax.lax.cond(keep, lambda a, b: a, lambda a, b: b, new, old)._replace(ensemble=ens)


def make_method(name: str, inner: InnerReward, config: type = ExploreConfig, build=build_explore
                ) -> Method:
    """Algorithm 5 with the inner reward ``inner``, its options ``config`` and its host side
    ``build(config, ctx)``."""
    from pgexplore.methods.explore.state import init

    return Method(name=name, config=config, init=init, episode=make_episode(inner), build=build,
                  final_policy=softmax, two_copies=lambda static: static.own.update.normalizes,
                  hold=hold,
                  summary=lambda program, states: records.summary(program, states, inner),
                  results=records.results, compiler_options=((EMITTER_OPTION, False),))


METHOD = make_method("explore", KNOWN)


