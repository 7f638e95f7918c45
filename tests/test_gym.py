"""The primitive environments behind gymnasium's API (issue #16 item 1): gymnasium's own
env checker on all eight tasks, seeding, truncation at the atomic budget, the atomic
baseline's plain Box env, and a spec file by path."""

from __future__ import annotations

import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

import maple_cli.gym as mgym

ROOT = Path(__file__).resolve().parents[1]
UNBOUNDED = "observation space m"  # the checker's note on (-inf, inf) boxes: intended


def checked(env: gymnasium.Env) -> None:
    """check_env, with every warning but the unbounded-observation note an error."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    bad = [str(w.message) for w in caught if UNBOUNDED not in str(w.message)]
    bad = [m for m in bad if "gymnasium" in m or "WARN" in m]
    assert not bad, bad


@pytest.mark.parametrize("name", sorted(mgym.SHIPPED))
def test_env_checker_passes_on_every_task(name: str) -> None:
    env = gymnasium.make(f"maple/{name}-v0")
    try:
        checked(env)
        assert isinstance(env.action_space, spaces.Tuple)
        k = env.action_space[0].n
        assert k == len(env.unwrapped.primitive_names) >= 3
        obs, info = env.reset(seed=5)
        assert obs.dtype == np.float32 and env.observation_space.contains(obs)
        assert info["primitive_names"][0] == "atomic"
        again, _ = env.reset(seed=5)
        assert np.array_equal(obs, again)
    finally:
        env.close()


def test_episode_is_truncated_at_the_atomic_budget_and_never_terminates() -> None:
    env = gymnasium.make("maple/Lift-v0")
    env.reset(seed=1)
    env.action_space.seed(1)
    calls, truncated, terminated = 0, False, False
    while not (truncated or terminated):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        calls += 1
        assert np.isfinite(reward) and "eef" not in info and "objects" not in info
        assert info["primitive"] in env.unwrapped.primitive_names
    assert truncated and not terminated
    assert info["steps_used"] >= env.unwrapped.experiment.task.horizon == 150
    assert 1 < calls <= 150
    env.close()


def test_atomic_baseline_is_a_plain_box_env() -> None:
    env = gymnasium.make("maple/LiftAtomic-v0")
    try:
        checked(env)
        assert isinstance(env.action_space, spaces.Box) and env.action_space.shape == (5,)
        env.reset(seed=0)
        _, _, _, _, info = env.step(np.zeros(5, np.float32))
        assert info["primitive"] == "atomic" and info["atomic_steps"] == 1
    finally:
        env.close()


def test_make_from_a_spec_file_with_baseline_and_overrides() -> None:
    env = mgym.make(ROOT / "specs/door.yaml", baseline="non_atomic", overrides=["task.horizon=20"])
    try:
        assert "atomic" not in env.unwrapped.primitive_names
        assert env.unwrapped.experiment.task.horizon == 20
        env.reset(seed=0)
        truncated = False
        while not truncated:
            *_, truncated, info = env.step(env.action_space.sample())
        assert info["steps_used"] >= 20
    finally:
        env.close()
