"""The policy-gradient family's schedules (chapter 5) and step rules, built host-side as one row
per episode (``PgSchedule``; its ``rows()`` is the engine's ``Schedule``).

Every algorithm is run as a scan over episodes; this module decides, for each episode n
(one call to the real sampling model): its kind, step size, regularization, horizon and
the restart / exploration-step events. The budget is exactly the number of rows.

Presets:
- ``theory``: Theorem 5.1 / Corollary 5.2 / Theorem 5.3 as stated. H^k = ceil(log_{1/gamma}(k+1))
  (at least ``min_horizon``), alpha^k = C_alpha / (sqrt(k+3) log2(k+3)) with
  C_alpha = 0.99 C_2 / (M_2 beta_lambda), C_2 = 1, M_2 = 2 (Theorem 4.7),
  beta_lambda = 8/(1-gamma)^2 + 2 lambda/S; lambda = eps (1-gamma) / (2 ||d_rho^* / mu||_inf)
  with eps = K^(-1/6) (Corollary 5.2), or eps_l = T_l^(-1/6) per phase (Theorem 5.3).
  C_alpha is about 1e-4 on crossroads depth 20: it learns nothing in the thesis' budgets.
- ``practical``: the same shapes with constants that learn in those budgets: a constant
  horizon ceil(3/(1-gamma)), C_alpha = ``step_size`` (default 50), and lambda from the same
  formula (0 when the mismatch coefficient is infinite, i.e. without coverage).

Two step rules (``StepRule.rule``), each over minibatches of M trajectories (4.13): one
update per M episodes, the M estimates averaged:
- ``decay``: alpha^j = C_alpha / (sqrt(j + 3) log2(j + 3)) at update j (Theorem 5.1).
- ``rms``: theta += C g / sqrt(v_j), v_j the bias-corrected running mean (decay RMS_DECAY) of
  ||g||^2 over the updates so far: a step of about C in logit space whatever the scale of
  the returns, which otherwise spans (1 - gamma) gamma^H (a sparse reward at depth H) to 1
  (the dense exploration rewards 1{K^n}). A global RMSprop scale (Tieleman and Hinton 2012;
  AdaGrad-Norm of Ward, Wu and Bottou 2019 with a forgetting factor): linear in g over a
  few updates, so it keeps the average direction, where normalizing each minibatch by its
  own norm (Mei et al. 2021's normalized PG, exact gradients) does not: measured on
  crossroads depth 50, the per-batch normalization drove the good action at the end of the
  learned chain to probability 0 in 3 of 3 seeds, the running scale in none.
- ``rms-state`` (Algorithm 5's inner problems only): the same recursion per state, row s of
  theta moving by C g_s / sqrt(v_s), v_s the running mean of ||g_s||^2 over the updates that
  touched s: a deep, rarely visited state's row moves as far as a shallow one's (RMSprop's
  per-coordinate scale, Tieleman and Hinton 2012, taken per row). The final stage keeps its
  ``step_rule``.
"""


from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pgexplore.engine.schedule import Schedule, episode_horizons
from pgexplore.errors import InvalidArgumentError

if TYPE_CHECKING:  # the options and the schedules load without JAX (tests/test_layout.py)
    from pgexplore.engine.protocol import Context

RMS_DECAY = 0.99   # forgetting factor of the ``rms`` rule's running mean of ||g||^2
RULES = ("decay", "rms")
# A row may also be scaled by its own running mean (``rms-state``: Algorithm 5's inner problems).
STEP_RULES = (*RULES, "rms-state")

# The kinds of a row (``PgSchedule.kind``):
KIND_PG = 0        # a policy-gradient episode on the task's reward
KIND_ESTIMATE = 1  # Algorithm 5 line 5: one Visit of pi~^n to estimate d^{pi~^n}
KIND_INNER = 2     # Algorithm 5 lines 9-14: policy gradient on the exploration reward r^n


@dataclass(frozen=True)
class PgSchedule:
    """The policy-gradient methods' per-episode arrays (Algorithms 1, 2 and 5; length = budget
    in calls to the real sampling model); ``rows()`` is the loop's ``Schedule`` of them.

    kind: KIND_*.  alpha, lambda_: step size and regularization.  horizon: H^n.
    apply: the episode ends a minibatch: theta moves by alpha times the summed estimates
    (alpha already divided by the batch size under ``decay``).  normalize: the update
    follows the ``rms`` rule.  restart: set theta to the floor-safe point before this
    episode (Alg 2 line 9, Alg 5 lines 7 and 18), with pi >= ``floor``.  phase: phase (Alg 2)
    or exploration step (Alg 5) index.  step_start: first inner episode of an exploration
    step (compute K^n, reset rewards).  step_end: its last inner episode (pi^{n+1} is
    complete).  slot: ensemble slot this inner iterate is stored in, or -1.  final_start:
    first episode of Algorithm 5's final optimization.
    """

    kind: np.ndarray
    alpha: np.ndarray
    lambda_: np.ndarray
    horizon: np.ndarray
    apply: np.ndarray
    normalize: np.ndarray
    restart: np.ndarray
    floor: np.ndarray
    phase: np.ndarray
    step_start: np.ndarray
    step_end: np.ndarray
    slot: np.ndarray
    final_start: np.ndarray

    @property
    def max_horizon(self) -> int:
        return int(self.horizon.max())

    def as_arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    def rows(self) -> Schedule:
        """The loop's schedule: the horizon, and every other column as the method's own."""
        own = self.as_arrays()
        return Schedule(own.pop("horizon"), own,
                        hint=lambda k: f" (step size {float(self.alpha[k]):.3g}); lower --step-size")


def theory_step_constant(gamma: float, lambda_: float, n_states: int) -> float:
    """C_alpha = 0.99 C_2/(M_2 beta_lambda) with C_2 = 1, M_2 = 2 (Thm 4.7, 5.1)."""
    beta_lambda = 8.0 / (1.0 - gamma) ** 2 + 2.0 * lambda_ / n_states
    return 0.99 / (2.0 * beta_lambda)


def decaying_steps(c_alpha: float, k: np.ndarray) -> np.ndarray:
    """alpha^k = C_alpha / (sqrt(k + 3) log2(k + 3)) (Theorem 5.1)."""
    return c_alpha / (np.sqrt(k + 3.0) * np.log2(k + 3.0))


def regularization(epsilon: float, gamma: float, mismatch: float) -> float:
    """lambda = epsilon (1 - gamma) / (2 ||d_rho^* / mu||_inf) (Thm 5.1); 0 if it is infinite."""
    if not math.isfinite(mismatch) or mismatch <= 0:
        return 0.0
    return epsilon * (1.0 - gamma) / (2.0 * mismatch)


# Default step constants: C_alpha of the ``decay`` rule under the practical preset, and the
# step length of the ``rms`` rule on the task's reward (Algorithm 5's inner problems have their
# own, ``methods.explore.schedule``).

DECAY_STEP_SIZE = 50.0
RMS_STEP_SIZE = 0.6


@dataclass(frozen=True)
class StepRule:
    """How the per-episode numbers are chosen (resolved from a preset and overrides)."""

    preset: str
    gamma: float
    n_states: int
    mismatch: float
    step_size: float | None = None     # C_alpha (decaying), alpha (constant) or C (rms)
    constant_step: bool = False
    horizon: int | None = None         # constant H overrides the preset's
    horizon_scale: float = 1.0
    min_horizon: int = 1
    lambda_: float | None = None       # given lambda overrides the formula
    rule: str = "decay"                # decay | rms | rms-state (Algorithm 5's inner problems)
    batch: int = 1                     # M trajectories per update (4.13)
    floor: float = 0.0                 # restart floor on pi (epsilon_pp)

    def __post_init__(self) -> None:
        if self.preset not in ("theory", "practical"):
            raise InvalidArgumentError(f"preset {self.preset!r} must be 'theory' or 'practical'")
        if self.rule not in STEP_RULES:
            raise InvalidArgumentError(
                f"step rule {self.rule!r} must be one of {', '.join(STEP_RULES)}")

    @property
    def normalizes(self) -> bool:
        """The update divides by a running scale (``rms`` or ``rms-state``)."""
        return self.rule != "decay"

    def lam(self, epsilon: float) -> float:
        return self.lambda_ if self.lambda_ is not None else regularization(
            epsilon, self.gamma, self.mismatch)

    def constant(self, lam: float) -> float:
        """The step constant: C_alpha (decay), alpha (constant) or the rms step length."""
        if self.step_size is not None:
            return self.step_size
        if self.normalizes:
            return RMS_STEP_SIZE
        if self.preset == "theory":
            return theory_step_constant(self.gamma, lam, self.n_states)
        return DECAY_STEP_SIZE

    def steps(self, k: np.ndarray, lam: float) -> tuple[np.ndarray, np.ndarray]:
        """(alpha, apply) per episode k = 0, 1, ... of one stage: episode k belongs to update
        j = k // M and applies it when it ends a minibatch (or the stage). Under ``decay`` the
        alpha of an applying episode is alpha^j / (its batch's size), so that theta moves by
        alpha^j times the mean estimate (4.13); under ``rms`` it is the step length C."""
        M = self.batch
        apply = ((k + 1) % M == 0) | (k == k.max(initial=0))
        c = self.constant(lam)
        if self.normalizes:
            return np.where(apply, c, 0.0), apply
        j = k // M
        alpha = np.full(k.shape, c) if self.constant_step else decaying_steps(c, j)
        size = np.minimum(M, k.size - j * M)
        return np.where(apply, alpha / size, 0.0), apply

    def horizons(self, k: np.ndarray) -> np.ndarray:
        return episode_horizons(self.preset, self.gamma, k, self.horizon, self.horizon_scale,
                                self.min_horizon)


def stage_rows(n: int, kind: int, lam, horizon, phase: int, rule: StepRule | None = None
          ) -> dict[str, np.ndarray]:
    """n rows of one stage; ``rule`` None: rows without updates (Visit-only estimates)."""
    z = np.zeros(n, dtype=bool)
    if rule is None:
        alpha, apply, normalize, floor = np.zeros(n), z.copy(), False, 0.0
    else:
        alpha, apply = rule.steps(np.arange(n), lam)
        normalize, floor = rule.normalizes, rule.floor
    return {"kind": np.full(n, kind, np.int32), "alpha": np.asarray(alpha, np.float32),
            "lambda_": np.broadcast_to(lam, (n,)).astype(np.float32),
            "horizon": np.broadcast_to(horizon, (n,)).astype(np.int32),
            "apply": np.asarray(apply, bool), "normalize": np.full(n, normalize),
            "restart": z.copy(), "floor": np.full(n, floor, np.float32),
            "phase": np.full(n, phase, np.int32), "step_start": z.copy(), "step_end": z.copy(),
            "slot": np.full(n, -1, np.int32), "final_start": z.copy()}


def concat_rows(parts: list[dict[str, np.ndarray]]) -> PgSchedule:
    return PgSchedule(**{k: np.concatenate([p[k] for p in parts]) for k in parts[0]})


def pg_schedule(episodes: int, rule: StepRule) -> PgSchedule:
    """Algorithm 1 for ``episodes`` episodes; epsilon = K^(-1/6) (Corollary 5.2)."""
    k = np.arange(episodes)
    lam = rule.lam(episodes ** (-1.0 / 6.0))
    part = stage_rows(episodes, KIND_PG, lam, rule.horizons(k), 0, rule)
    part["restart"][0] = True
    return concat_rows([part])


def phase_lengths(episodes: int, t0: int) -> list[int]:
    """T_l = 2^l T_0 until the budget is spent (the last phase is cut at the budget)."""
    out, total, length = [], 0, t0
    while total < episodes:
        out.append(min(length, episodes - total))
        total += out[-1]
        length *= 2
    return out


def phased_schedule(episodes: int, rule: StepRule, t0: int = 1) -> PgSchedule:
    """Algorithm 2 with the doubling trick of Theorem 5.3: T_l = 2^l T_0, eps_l = T_l^(-1/6),
    lambda^l = eps_l lambda-bar, alpha^{l,k} restarting at k = 0; restart at each phase."""
    parts = []
    for phase, T in enumerate(phase_lengths(episodes, t0)):
        full_T = t0 * 2**phase
        k = np.arange(T)
        lam = rule.lam(full_T ** (-1.0 / 6.0))
        part = stage_rows(T, KIND_PG, lam, rule.horizons(k), phase, rule)
        part["restart"][0] = True
        parts.append(part)
    return concat_rows(parts)


# ---- a resolved config into its step rule and schedule (Algorithms 1 and 2) ----------------

def epsilon_pp(config, n_actions: int) -> float:
    """The restart floor epsilon_pp: the config's, or 1/(2|A|) (Corollary 5.4)."""
    return config.epsilon_pp if config.epsilon_pp is not None else 1.0 / (2 * n_actions)


def lambda_(config, ctx: Context) -> float | None:
    """The config's lambda; else None (the formula) where V* is known, 0 where it is not."""
    return config.lambda_ if config.lambda_ is not None or ctx.exact else 0.0


def step_rule(config, ctx: Context, step_size: float | None = None) -> StepRule:
    """The rule of Algorithms 1 and 2, and of Algorithm 5's final stage, from a resolved config
    (``resolved()``: its preset's choices filled in, once per build); ``step_size`` is the
    method's default for the config's step_size."""
    size = config.step_size if config.step_size is not None else (
        step_size if config.step_rule == "rms" else None)
    return StepRule(preset=config.preset, gamma=ctx.gamma, n_states=ctx.n_states,
                    mismatch=ctx.mismatch, step_size=size, constant_step=config.constant_step,
                    horizon=config.horizon, lambda_=lambda_(config, ctx), rule=config.step_rule,
                    batch=config.minibatch, floor=epsilon_pp(config, ctx.n_actions))


def algorithm_1(config, episodes: int, rule: StepRule) -> PgSchedule:
    return pg_schedule(episodes, rule)


def algorithm_2(config, episodes: int, rule: StepRule) -> PgSchedule:
    return phased_schedule(episodes, rule, config.t0)
