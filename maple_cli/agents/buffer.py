"""Replay buffer: preallocated numpy arrays, one transition per primitive call.

np.zeros reserves the arrays without touching their pages, so a 1e6 buffer costs its full
`nbytes` of resident memory only once it is full.
"""

from __future__ import annotations

import numpy as np
import torch

_FIELDS = (
    "obs", "call_index", "action", "params", "reward", "next_obs", "next_call_index", "done",
    "next_action",
)  # fmt: skip
NO_NEXT_ACTION = -1
"""`next_action` when the task policy chooses the next primitive (everything but a fixed
sketch, whose walk decides it: agent.sketch)."""


class ReplayBuffer:
    """Ring buffer of (s, call index, a, x, r, s', next call index, done, next action)."""

    def __init__(self, capacity: int, obs_dim: int, param_dim: int, max_calls: int) -> None:
        if capacity <= 0:
            raise ValueError(f"agent.buffer_size: must be > 0, got {capacity}")
        self.capacity = capacity
        self.obs_dim, self.param_dim, self.max_calls = obs_dim, param_dim, max_calls
        index_t = np.int16 if max_calls < 2**15 else np.int32
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.params = np.zeros((capacity, param_dim), np.float32)
        self.action = np.zeros(capacity, np.int16)
        self.call_index = np.zeros(capacity, index_t)
        self.next_call_index = np.zeros(capacity, index_t)
        self.reward = np.zeros(capacity, np.float32)
        self.done = np.zeros(capacity, np.float32)
        self.next_action = np.full(capacity, NO_NEXT_ACTION, np.int16)
        self.ptr = 0
        self.size = 0

    @property
    def nbytes(self) -> int:
        """Bytes of the preallocated arrays."""
        return sum(getattr(self, f).nbytes for f in _FIELDS)

    def add(
        self,
        obs: np.ndarray,
        call_index: int,
        action: int,
        params: np.ndarray,
        reward: float,
        next_obs: np.ndarray,
        next_call_index: int,
        done: bool,
        next_action: int = NO_NEXT_ACTION,
    ) -> None:
        """Store one primitive call; the oldest transition is overwritten when full."""
        i = self.ptr
        self.obs[i] = obs
        self.call_index[i] = call_index
        self.action[i] = action
        self.params[i] = params
        self.reward[i] = reward
        self.next_obs[i] = next_obs
        self.next_call_index[i] = next_call_index
        self.done[i] = float(done)
        self.next_action[i] = next_action
        self.ptr = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(
        self, batch_size: int, rng: np.random.Generator, device: torch.device | str = "cpu"
    ) -> dict[str, torch.Tensor]:
        """Uniform sample with replacement; index fields int64, the rest float32."""
        if self.size == 0:
            raise RuntimeError("replay buffer: sample() called before any add()")
        return self.rows(rng.integers(0, self.size, size=batch_size), device)

    def rows(self, idx: np.ndarray, device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
        """The transitions at buffer indices `idx` as a batch (the form sample() gives)."""
        out = {}
        for f in _FIELDS:
            arr = getattr(self, f)[idx]
            if arr.dtype != np.float32:
                arr = arr.astype(np.int64)
            out[f] = torch.from_numpy(arr).to(device)
        return out

    def state_dict(self) -> dict:
        """The filled part of the arrays plus the write position."""
        d: dict = {"capacity": self.capacity, "ptr": self.ptr, "size": self.size}
        d.update({f: getattr(self, f)[: self.size].copy() for f in _FIELDS})
        return d

    def load_state_dict(self, d: dict) -> None:
        if d["capacity"] != self.capacity or d["obs"].shape[1:] != self.obs.shape[1:]:
            raise ValueError(
                f"replay buffer checkpoint has capacity {d['capacity']} and obs "
                f"{d['obs'].shape[1:]}; this buffer has {self.capacity} and {self.obs.shape[1:]}"
            )
        n = int(d["size"])
        for f in _FIELDS:
            if f == "next_action" and f not in d:  # a checkpoint from before fixed sketches
                self.next_action[:n] = NO_NEXT_ACTION
                continue
            getattr(self, f)[:n] = d[f]
        self.size, self.ptr = n, int(d["ptr"])
