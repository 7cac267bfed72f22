"""Goal-selection strategies (paper §4.2): ``prior`` (the default), ``mega``, ``lge``, ``goid``, ``svgg``."""

from __future__ import annotations

import inspect
from typing import Any

from sb3_drag.checks import did_you_mean
from sb3_drag.goals.base import GoalStrategy, LatentSampler, PriorGoalStrategy
from sb3_drag.goals.density import LatentDensity
from sb3_drag.goals.predictor import SuccessPredictor
from sb3_drag.goals.strategies import (
    CandidateGoalStrategy,
    DensityGoalStrategy,
    GoidGoalStrategy,
    LgeGoalStrategy,
    MegaGoalStrategy,
    PredictorGoalStrategy,
    SvggGoalStrategy,
)

GOAL_STRATEGIES: dict[str, type[GoalStrategy]] = {
    "prior": PriorGoalStrategy,
    "mega": MegaGoalStrategy,
    "lge": LgeGoalStrategy,
    "goid": GoidGoalStrategy,
    "svgg": SvggGoalStrategy,
}

#: strategy family -> (constructor argument, model class) whose settings ``make_goal_strategy`` accepts flat
_MODEL_SLOTS: dict[type, tuple[str, type]] = {
    DensityGoalStrategy: ("density", LatentDensity),
    PredictorGoalStrategy: ("predictor", SuccessPredictor),
}


def _parameters(cls: type) -> list[str]:
    return [name for name in inspect.signature(cls).parameters if name != "self"]


def make_goal_strategy(name: str, **kwargs: Any) -> GoalStrategy:
    """Build a goal strategy from its registry name and flat settings, as written in a yml file.

    The settings of the strategy's model go in the same flat dict: ``bandwidth``,
    ``n_fit_samples`` and ``refit_interval`` (:class:`LatentDensity`) for ``mega`` and ``lge``.
    ``hidden_sizes``, ``learning_rate``, ``batch_size``, ``n_gradient_steps``,
    ``train_interval``, ``history_size`` and ``weight_decay`` (:class:`SuccessPredictor`) go
    there for ``goid`` and ``svgg``.

    Example:

    >>> strategy = make_goal_strategy("svgg", temperature=2.0, train_interval=1_000)
    >>> strategy.temperature, strategy.predictor.train_interval
    (2.0, 1000)

    :param name: one of :data:`GOAL_STRATEGIES` (``prior``, ``mega``, ``lge``, ``goid``, ``svgg``)
    :param kwargs: the strategy's settings and those of its model
    :raises TypeError: ``name`` is not a string
    :raises ValueError: unknown name or setting (the closest valid one is suggested)
    """
    if not isinstance(name, str):
        raise TypeError(f"goal_strategy must be a string, one of {sorted(GOAL_STRATEGIES)}; got {name!r}")
    if name not in GOAL_STRATEGIES:
        hint = did_you_mean(name, list(GOAL_STRATEGIES))
        raise ValueError(f"unknown goal_strategy {name!r}; choose one of {sorted(GOAL_STRATEGIES)}{hint}")
    cls = GOAL_STRATEGIES[name]
    slot = next((s for family, s in _MODEL_SLOTS.items() if issubclass(cls, family)), None)
    own = [p for p in _parameters(cls) if slot is None or p != slot[0]]
    model_settings = [] if slot is None else _parameters(slot[1])
    valid = own + model_settings
    for key in kwargs:
        if key not in valid:
            hint = did_you_mean(key, valid)
            raise ValueError(f"unknown setting {key!r} for goal_strategy {name!r}; valid settings: {valid}{hint}")
    if slot is not None:
        argument, model_cls = slot
        kwargs[argument] = model_cls(**{k: kwargs.pop(k) for k in model_settings if k in kwargs})
    return cls(**kwargs)


__all__ = [
    "GOAL_STRATEGIES",
    "CandidateGoalStrategy",
    "DensityGoalStrategy",
    "GoalStrategy",
    "GoidGoalStrategy",
    "LatentDensity",
    "LatentSampler",
    "LgeGoalStrategy",
    "MegaGoalStrategy",
    "PredictorGoalStrategy",
    "PriorGoalStrategy",
    "SuccessPredictor",
    "SvggGoalStrategy",
    "make_goal_strategy",
]
