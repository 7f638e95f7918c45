"""The primitive environments as gymnasium environments, for other RL libraries.

    import gymnasium, maple_cli.gym
    env = gymnasium.make("maple/PegInsertion-v0")          # a shipped task spec
    env = maple_cli.gym.make("my_task.yaml", baseline="non_atomic")

One gymnasium step is one primitive call. The action is the parameterised action
`Tuple(Discrete(k), Box(-1, 1, (d,)))`: the primitive's index in the spec's library and the
padded parameter vector (the first d_a entries are the primitive's, the rest are ignored),
as MAPLE's agent emits them. A one-primitive library (the atomic baseline,
`maple/LiftAtomic-v0`) is a plain `Box(-1, 1, (d,))`. The reward is MAPLE's: the task
reward of the call's last atomic step minus the affordance penalty. The episode never
terminates (the tasks have no terminal states); it is truncated when the spec's atomic-step
budget (task.horizon) is spent. `info` is the call's record (primitive, parameters in world
units, atomic steps, affordance score, task reward and success), without the per-step poses.

Kept apart from the runner: the runner drives PrimitiveEnv directly and needs none of this.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from maple_cli.envs import build_env
from maple_cli.spec.loader import SPECS_DIR, load_spec
from maple_cli.spec.schema import ExperimentSpec

HEAVY_INFO = ("eef", "objects")
"""Per-atomic-step pose lists of PrimitiveEnv's info, left out of the gymnasium info."""

SHIPPED = {
    "Lift": "lift.yaml",
    "Stack": "stack.yaml",
    "PickPlaceCan": "pick_place_can.yaml",
    "Door": "door.yaml",
    "NutAssemblyRound": "nut_assembly.yaml",
    "Wipe": "wipe.yaml",
    "Cleanup": "cleanup.yaml",
    "PegInsertion": "peg_insertion.yaml",
}
"""Registered names: `maple/<Name>-v0` (MAPLE's library) and `maple/<Name>Atomic-v0`."""


class PrimitiveGymEnv(gymnasium.Env):
    """A task spec's PAMDP (maple_cli.envs.PrimitiveEnv) behind gymnasium's API."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        spec: str | Path | ExperimentSpec,
        baseline: str = "maple",
        overrides: Sequence[str] = (),
    ) -> None:
        if not isinstance(spec, ExperimentSpec):
            spec = load_spec(Path(spec), baseline=baseline, overrides=list(overrides))
        self.experiment = spec
        """The resolved spec (gymnasium's make sets `spec` to its own EnvSpec)."""
        self.pamdp = build_env(spec)
        self.k = len(self.pamdp.library)
        d = self.pamdp.max_param_dim
        params = spaces.Box(-1.0, 1.0, (d,), np.float32)
        self.action_space = (
            params if self.k == 1 else spaces.Tuple((spaces.Discrete(self.k), params))
        )
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.pamdp.obs_dim,), np.float32)

    @property
    def primitive_names(self) -> list[str]:
        """The Discrete action's meaning: the library in order."""
        return list(self.pamdp.names)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        # Unseeded resets draw the task's seed from the env's own generator, so a sequence
        # of resets after one seeded reset is reproducible (gymnasium's convention).
        episode_seed = seed if seed is not None else int(self.np_random.integers(2**31))
        obs = self.pamdp.reset(episode_seed)
        return obs, {"primitive_names": self.primitive_names}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.k == 1:
            index, params = 0, action
        else:
            index, params = action
        obs, reward, done, info = self.pamdp.step(int(index), np.asarray(params, np.float32))
        info = {k: v for k, v in info.items() if k not in HEAVY_INFO}
        return obs, float(reward), False, bool(done), info

    def close(self) -> None:
        self.pamdp.close()


def make(
    spec: str | Path, baseline: str = "maple", overrides: Sequence[str] = (), **kwargs: Any
) -> gymnasium.Env:
    """gymnasium.make on a spec file (with gymnasium's wrappers: the checker, order
    enforcement); `baseline` and `overrides` as `maple run`'s --baseline and --set."""
    return gymnasium.make(
        "maple/Spec-v0", spec=str(spec), baseline=baseline, overrides=list(overrides), **kwargs
    )


def register_all() -> None:
    """Register `maple/Spec-v0` (any spec file, `spec=` keyword) and the shipped tasks."""
    entry = f"{__name__}:PrimitiveGymEnv"
    registered = gymnasium.registry
    if "maple/Spec-v0" not in registered:
        gymnasium.register("maple/Spec-v0", entry_point=entry)
    for name, file in SHIPPED.items():
        for suffix, baseline in (("", "maple"), ("Atomic", "atomic")):
            env_id = f"maple/{name}{suffix}-v0"
            if env_id not in registered:
                kw = {"spec": str(SPECS_DIR / file), "baseline": baseline}
                gymnasium.register(env_id, entry_point=entry, kwargs=kw)


register_all()
