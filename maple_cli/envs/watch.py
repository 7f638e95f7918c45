"""The atomic-step hook of a PAMDP environment (docs/contracts.md): one callable run after
every atomic step (a video recorder, a check), set for one block at a time so that it
never outlives the episode it watches."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager


class AtomicStepHook:
    """Mixin of every PAMDP environment, the real one and the tests' toys alike, so that the
    runner sets the hook the same way on any of them."""

    on_atomic_step: Callable[[], None] | None = None
    """Called after every atomic step; None: nobody watches."""

    @contextmanager
    def watching(self, hook: Callable[[], None] | None) -> Iterator[None]:
        """`on_atomic_step = hook` for the block (None: no hook), the previous hook back
        after it (also on an error)."""
        previous, self.on_atomic_step = self.on_atomic_step, hook
        try:
            yield
        finally:
            self.on_atomic_step = previous

    def _atomic_step_done(self) -> None:
        """The environment's call after each atomic step it takes."""
        if self.on_atomic_step is not None:
            self.on_atomic_step()
