"""A tiny parameterised-action MDP with the PrimitiveEnv API (docs/contracts.md).

Two primitives: `miss` (d_a = 1, 2 atomic steps, reward 0, episode goes on) and `hit`
(d_a = 2, 3 atomic steps, ends the episode with reward 1 - |x - target|, target drawn per
episode and shown in the observation). The best return is 1: call `hit` at once with
x = target. A call that would overrun the 6-step budget is discarded and ends the episode,
as the real environment's would. A subclass may set `names`/`param_dims` to a sub-library
(e.g. ["hit"], [2]). Cheap enough for learning tests of agent and runner.
"""

from __future__ import annotations

import numpy as np

from maple_cli.envs.watch import AtomicStepHook


class ToyPAMDP(AtomicStepHook):
    """PrimitiveEnv of the two-primitive target task (no simulator)."""

    names = ["miss", "hit"]
    param_dims = [1, 2]
    max_param_dim = 2
    obs_dim = 3
    horizon = 6
    _cost = {"miss": 2, "hit": 3}

    def __init__(self, seed: int = 0) -> None:
        self._rng = np.random.default_rng(seed)
        self._target = np.zeros(2, np.float32)
        self._used = 0

    def _obs(self) -> np.ndarray:
        return np.array([*self._target, self._used / self.horizon], np.float32)

    def reset(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._target = self._rng.uniform(-0.6, 0.6, size=2).astype(np.float32)
        self._used = 0
        return self._obs()

    def step(self, index: int, params: np.ndarray) -> tuple[np.ndarray, float, bool, dict]:
        if not 0 <= index < len(self.names):
            raise ValueError(f"toy PAMDP: primitive index {index} outside 0..{len(self.names)}")
        name = self.names[index]
        x = np.clip(np.asarray(params, np.float32), -1.0, 1.0)[: self.param_dims[index]]
        cost = self._cost[name]
        discard = self._used + cost > self.horizon
        self._used = min(self._used + cost, self.horizon)
        hit = name == "hit" and not discard
        reward = float(1.0 - np.abs(x - self._target).sum()) if hit else 0.0
        success = hit and float(np.abs(x - self._target).sum()) < 0.1
        for _ in range(cost):
            self._atomic_step_done()
        done = hit or discard or self._used >= self.horizon
        info = {
            "primitive": name,
            "params_world": {"x": x.tolist()},
            "atomic_steps": cost,
            "steps_used": self._used,
            "primitive_success": hit,
            "affordance": 1.0,
            "task_reward": reward,
            "task_reward_sum": reward,
            "task_success": success,
            "task_success_any": success,
            "discard": discard,
            "eef": [],
            "objects": {},
        }
        return self._obs(), reward, done, info

    def close(self) -> None:
        pass
