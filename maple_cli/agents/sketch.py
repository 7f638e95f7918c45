"""The fixed-sketch walk of task-sketch transfer (paper, "Task Sketch Transfer Experiments").

Each episode iterates through the sketch's primitives in order, calling each up to
`repeats` times until a call's affordance score reaches `affordance_high`, then makes
`atomic_calls` atomic calls, after which the episode is over. The walk, not the task policy,
chooses every primitive; the agent learns the parameters of the calls it is given.
"""

from __future__ import annotations

from collections.abc import Sequence

from maple_cli.spec import SpecError
from maple_cli.spec.schema import SketchSpec

ATOMIC = "atomic"


class SketchWalk:
    """Which primitive each call of an episode makes, under a fixed sketch.

    Every entry of the sketch is a step, repeats included (the paper iterates through the
    sketch's primitives): a source's reach x3 walks three reaches. Merged into one, a reach
    whose affordance is high at once would end at its step cap short of a far goal and move
    the walk on (measured on PickPlaceBread, docs/benchmarks.md)."""

    def __init__(self, spec: SketchSpec, names: Sequence[str]) -> None:
        names = list(names)
        missing = [p for p in spec.primitives if p not in names]
        if missing:
            raise SpecError(
                [
                    f"agent.sketch.primitives: {', '.join(repr(p) for p in missing)} not in "
                    f"the library ({', '.join(names)}); name library primitives"
                ]
            )
        if spec.atomic_calls and ATOMIC not in names:
            raise SpecError(
                [
                    f"agent.sketch.atomic_calls: {spec.atomic_calls} atomic calls need "
                    f"'atomic' in the library ({', '.join(names)}); or set it to 0"
                ]
            )
        self.spec = spec
        self._steps = [names.index(p) for p in spec.primitives]
        self._atomic = names.index(ATOMIC) if ATOMIC in names else -1
        self.reset()

    def reset(self) -> None:
        """A new episode: the walk starts at the sketch's first primitive."""
        self._step = self._tries = self._atomic_done = 0

    def current(self) -> int | None:
        """The primitive index of the next call, or None when the walk is over."""
        if self._step < len(self._steps):
            return self._steps[self._step]
        if self._atomic_done < self.spec.atomic_calls:
            return self._atomic
        return None

    def advance(self, affordance: float) -> None:
        """Record the call just made (its affordance score) and move the walk on."""
        if self._step < len(self._steps):
            self._tries += 1
            if affordance >= self.spec.affordance_high or self._tries >= self.spec.repeats:
                self._step += 1
                self._tries = 0
        else:
            self._atomic_done += 1
