"""Gradient estimators of section 4.3 and their diagnostics (Assumption 3.8)."""

from pgexplore.estimators.estimators import (
    BARRIER_STATES,
    BASELINES,
    ESTIMATORS,
    REGULARIZERS,
    CriticState,
    EstimatorParams,
    EstimatorSpec,
    barrier_mask,
    estimate,
    estimate_minibatch,
    init_critic,
    regularizer_gradient,
    score_sum,
)

__all__ = [
    "BARRIER_STATES",
    "BASELINES",
    "ESTIMATORS",
    "REGULARIZERS",
    "CriticState",
    "EstimatorParams",
    "EstimatorSpec",
    "barrier_mask",
    "estimate",
    "estimate_minibatch",
    "init_critic",
    "regularizer_gradient",
    "score_sum",
]
