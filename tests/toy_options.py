"""A small option-friendly task with the PrimitiveEnv API, for DAC's learning test.

One primitive (`atomic`, d = 2): a point on the plane moves by 0.15 x the action each step.
It must reach goal A = (0.6, 0), then goal B = (0, 0.6) (the observation holds the point, a
flag for "A reached" and a little noise in the start): two sub-tasks in sequence, each a
constant direction, the structure options suit. Reward per
step: 1 on reaching A, 2 on reaching B (then the episode ends), minus 0.1 x the distance to
the current goal. Horizon 30 steps.
"""

from __future__ import annotations

import numpy as np

from maple_cli.envs.watch import AtomicStepHook


class TwoGoals(AtomicStepHook):
    names = ["atomic"]
    param_dims = [2]
    max_param_dim = 2
    obs_dim = 3
    horizon = 30

    def __init__(self, seed: int = 0) -> None:
        self._rng = np.random.default_rng(seed)
        self.reset()

    def _obs(self) -> np.ndarray:
        return np.array([*self._pos, float(self._phase)], np.float32)

    def reset(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._pos = self._rng.uniform(-0.1, 0.1, 2)
        self._a = np.array([0.6, 0.0])
        self._b = np.array([0.0, 0.6])
        self._phase = 0
        self._used = 0
        return self._obs()

    def step(self, index: int, params: np.ndarray) -> tuple[np.ndarray, float, bool, dict]:
        self._pos = np.clip(self._pos + 0.15 * np.clip(params[:2], -1, 1), -1.5, 1.5)
        self._used += 1
        goal = self._a if self._phase == 0 else self._b
        dist = float(np.linalg.norm(self._pos - goal))
        reward, success = -0.1 * dist, False
        if dist < 0.15:
            reward += 1.0 if self._phase == 0 else 2.0
            success = self._phase == 1
            self._phase = 1
        self._atomic_step_done()
        done = success or self._used >= self.horizon
        info = {
            "primitive": "atomic",
            "params_world": {"action": [float(v) for v in params[:2]]},
            "atomic_steps": 1,
            "steps_used": self._used,
            "primitive_success": True,
            "affordance": 1.0,
            "task_reward": reward,
            "task_reward_sum": reward,
            "task_success": success,
            "task_success_any": success,
            "discard": False,
            "eef": [],
            "objects": {},
        }
        return self._obs(), reward, done, info

    def close(self) -> None:
        pass
