"""Algorithm 5's presets (explore, maxent, pcpg) as plain values, on top of Algorithm 1's
(``methods.pg.presets``): the choices a config leaves open (None) filled in by its ``preset``.
A given value always wins over its preset's."""

from pgexplore.methods.pg.presets import THESIS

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


# MaxEnt and PC-PG: Algorithm 5's practical choices but no final barrier (with it MaxEnt lost
# crossroads and lock runs, PC-PG came out level); PC-PG's policy optimizes r + b^n and is its
# own task policy, so nothing is reused (``explore_reuse`` can still turn it on). The
# baseline's window helped PC-PG as it helps Algorithm 5 (the lock) and was mixed for MaxEnt
# (crossroads runs lost), which averages every visit.
PRACTICAL_PCPG = {**PRACTICAL_EXPLORE, "final_lambda": None, "explore_reuse": False}


PRACTICAL_MAXENT = {**PRACTICAL_EXPLORE, "final_lambda": None, "baseline_window": 0}
