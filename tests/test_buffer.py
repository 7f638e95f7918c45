"""Replay buffer: storage, ring overwrite, sampling, checkpoint round trip, memory."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from maple_cli.agents import ReplayBuffer
from maple_cli.agents.buffer import NO_NEXT_ACTION


def _fill(buf: ReplayBuffer, n: int, start: int = 0) -> None:
    for i in range(start, start + n):
        obs = np.full(buf.obs_dim, i, np.float32)
        params = np.full(buf.param_dim, -i, np.float32)
        nxt = i % 5 - 1  # -1: the task policy chooses (NO_NEXT_ACTION)
        buf.add(obs, i % 7, i % 3, params, float(i), obs + 0.5, i % 7 + 1, i % 4 == 0, nxt)


def test_add_and_sample_keep_transitions_together() -> None:
    buf = ReplayBuffer(100, obs_dim=4, param_dim=3, max_calls=150)
    _fill(buf, 30)
    assert buf.size == 30
    batch = buf.sample(64, np.random.default_rng(0), "cpu")
    assert set(batch) == {
        "obs", "call_index", "action", "params", "reward", "next_obs", "next_call_index", "done",
        "next_action",
    }  # fmt: skip
    assert batch["action"].dtype == torch.int64 and batch["call_index"].dtype == torch.int64
    assert batch["obs"].dtype == torch.float32 and batch["obs"].shape == (64, 4)
    i = batch["reward"].long()  # each row is transition i, whatever i was drawn
    assert torch.equal(batch["obs"][:, 0], batch["reward"])
    assert torch.equal(batch["params"][:, 0], -batch["reward"])
    assert torch.equal(batch["next_obs"][:, 0], batch["reward"] + 0.5)
    assert torch.equal(batch["action"], i % 3)
    assert torch.equal(batch["call_index"], i % 7)
    assert torch.equal(batch["next_call_index"], i % 7 + 1)
    assert torch.equal(batch["done"], (i % 4 == 0).float())
    assert torch.equal(batch["next_action"], i % 5 - 1)
    assert i.max() < 30


def test_a_checkpoint_from_before_fixed_sketches_loads() -> None:
    a = ReplayBuffer(10, obs_dim=2, param_dim=1, max_calls=5)
    _fill(a, 6)
    old = {k: v for k, v in a.state_dict().items() if k != "next_action"}
    b = ReplayBuffer(10, obs_dim=2, param_dim=1, max_calls=5)
    b.load_state_dict(old)
    assert b.size == 6 and (b.next_action[:6] == NO_NEXT_ACTION).all()
    np.testing.assert_array_equal(b.reward[:6], a.reward[:6])


def test_ring_overwrites_the_oldest() -> None:
    buf = ReplayBuffer(10, obs_dim=2, param_dim=1, max_calls=5)
    _fill(buf, 25)
    assert buf.size == 10 and buf.ptr == 5
    assert sorted(buf.reward.tolist()) == list(range(15, 25))


def test_state_round_trip_continues_identically() -> None:
    a = ReplayBuffer(10, obs_dim=2, param_dim=1, max_calls=5)
    _fill(a, 13)
    b = ReplayBuffer(10, obs_dim=2, param_dim=1, max_calls=5)
    b.load_state_dict(a.state_dict())
    _fill(a, 4, start=100)
    _fill(b, 4, start=100)
    sa = a.sample(32, np.random.default_rng(3))
    sb = b.sample(32, np.random.default_rng(3))
    assert all(torch.equal(sa[key], sb[key]) for key in sa)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(11, obs_dim=2, param_dim=1, max_calls=5).load_state_dict(a.state_dict())


def test_empty_sample_is_a_clear_error() -> None:
    with pytest.raises(RuntimeError, match="before any add"):
        ReplayBuffer(4, 2, 1, 5).sample(2, np.random.default_rng(0))


def _resident_bytes() -> int:
    """This process's resident memory (Linux: /proc/self/statm, in pages)."""
    import os

    return int(Path("/proc/self/statm").read_text().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_paper_size_memory() -> None:
    """1e6 calls at obs 50, padded 8: ~446 MB of arrays, reserved lazily (np.zeros): resident
    memory grows with the calls stored, not with the capacity."""
    before = _resident_bytes()
    buf = ReplayBuffer(1_000_000, obs_dim=50, param_dim=8, max_calls=150)
    # obs, next_obs, params, reward, done, action, call indices, next action
    per_call = 2 * 50 * 4 + 8 * 4 + 4 + 4 + 2 + 2 * 2 + 2
    assert buf.nbytes == 1_000_000 * per_call
    assert buf.obs.dtype == np.float32 and buf.call_index.dtype == np.int16
    _fill(buf, 10_000)
    grown = _resident_bytes() - before
    assert grown < 40 * 2**20, f"{grown / 2**20:.0f} MB resident for 1% of the buffer"
