"""When the representation phases of Algorithm 1 run (paper App. A.2.1)."""

from __future__ import annotations

from dataclasses import dataclass, replace

from sb3_drag.checks import check_fields


@dataclass(frozen=True)
class RepresentationSchedule:
    """When representation phases run, in agent steps (all envs counted).

    Paper (App. A.2.1): every 5k steps for the first 300k, then every 10k.

    :param every: interval until ``until``
    :param until: step after which ``every_after`` applies
    :param every_after: interval after ``until``
    :param first: step of the first phase; ``None``: the model's ``learning_starts`` (so that
        its first gradient update sees an encoder trained on the warm-up frames), or ``every``
        without warm-up steps
    """

    every: int = 5_000
    until: int = 300_000
    every_after: int = 10_000
    first: int | None = None

    def __post_init__(self) -> None:
        check_fields(self)
        for name in ("every", "every_after"):
            if getattr(self, name) < 1:
                raise ValueError(f"RepresentationSchedule.{name} must be >= 1, got {getattr(self, name)}")
        if self.first is not None and self.first < 1:
            raise ValueError(f"RepresentationSchedule.first must be >= 1, got {self.first}")

    def resolved(self, learning_starts: int) -> RepresentationSchedule:
        """This schedule with ``first = None`` made explicit for a model with ``learning_starts``."""
        if self.first is not None or learning_starts <= 0:
            return self
        return replace(self, first=int(learning_starts))

    def next_after(self, step: int) -> int:
        """The first phase step strictly after ``step``."""
        first = self.first if self.first is not None else self.every
        if step < first:
            return first
        last_early = first + max(0, (self.until - first) // self.every) * self.every
        if step < last_early:
            return first + ((step - first) // self.every + 1) * self.every
        return last_early + ((step - last_early) // self.every_after + 1) * self.every_after
