"""Replay a logged episode from its seed and its calls, filmed: `maple episodes RUN --video N`.

The run's spec (its spec.yaml) rebuilds the task; the episode's logged seed resets it to the
same initial state, and the logged calls (primitive and parameters, the policy's output at
full precision) are run again in order. MuJoCo is deterministic and rendering does not step
it, so the replay is the logged episode; it is checked call by call against the log (the
primitive, its atomic steps, its last-step task reward and success), and any departure is
reported rather than hidden.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from maple_cli import run_folder as rf
from maple_cli.logging.readers import read_calls, read_episodes
from maple_cli.logging.video import Recorder, camera_names


class ReplayError(Exception):
    """An episode that cannot be replayed (bad input: one line naming the fix)."""


@dataclass
class Replay:
    episode: dict
    """The logged EpisodeSummary."""
    frames: list[np.ndarray] = field(default_factory=list)
    calls: int = 0
    mismatches: list[str] = field(default_factory=list)
    """Where the replay departed from the log (empty: it is the logged episode)."""
    fps: int = 10
    """Frames per second of real time (the run's control rate)."""


def logged_episode(run: Path, index: int) -> tuple[dict, list[dict]]:
    """Episode `index` (its position in the run's log, as `maple episodes` numbers it) and
    its logged calls in order."""
    episodes = read_episodes(run).episodes
    if not 0 <= index < len(episodes):
        raise ReplayError(
            f"{run}: no logged episode #{index}; the log holds #0-#{len(episodes) - 1} "
            "(see `maple episodes RUN`)"
            if episodes
            else f"{run}: no readable logged episode"
        )
    ep = episodes[index]
    if "seed" not in ep:
        raise ReplayError(
            f"{run}: episode #{index} has no logged seed (written by an older maple); "
            "only episodes logged with their seed can be replayed"
        )
    mode, number = ep.get("mode"), ep.get("episode")
    calls = [c for c in read_calls(run, modes=(mode,)) if c.get("episode") == number]
    calls.sort(key=lambda c: c.get("call", 0))
    if not calls or [c.get("call") for c in calls] != list(range(len(calls))):
        raise ReplayError(
            f"{run}: episode #{index}'s calls are not all in the log (a damaged segment?); "
            "pick another episode"
        )
    return ep, calls


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)


def replay(run: Path, index: int, camera: str | None = None) -> Replay:
    """Run logged episode `index` of `run` again with the run's video settings (or another
    camera), filmed."""
    from maple_cli.envs import build_env
    from maple_cli.runner import saved_spec

    ep, calls = logged_episode(run, index)
    spec = saved_spec(Path(run) / rf.SPEC_YAML)
    v = spec.logging.video
    env = build_env(spec, render=True)
    try:
        names = list(env.names)
        unknown = sorted({c["primitive"] for c in calls} - set(names))
        if unknown:
            raise ReplayError(
                f"{run}: episode #{index} calls {', '.join(unknown)}, which the run's library "
                f"lacks ({', '.join(names)}); its spec.yaml is not the one it ran with"
            )
        cameras = camera_names(env)
        camera = camera or v.camera
        if camera not in cameras:
            raise ReplayError(
                f"--camera {camera}: not a camera of {spec.task.env} (known: {', '.join(cameras)})"
            )
        rec = Recorder(env, width=v.width, height=v.height, camera=camera)
        out = Replay(episode=ep, fps=spec.task.control_freq)
        env.reset(seed=int(ep["seed"]))
        with env.watching(rec.grab):
            for c in calls:
                i = names.index(c["primitive"])
                x = np.zeros(env.max_param_dim)
                p = np.asarray(c["params"], dtype=float)
                x[: len(p)] = p
                _, _, done, info = env.step(i, x)
                out.calls += 1
                _compare(out, c, info)
                if done or info.get("discard"):
                    break
        out.frames = rec.frames
        return out
    finally:
        env.close()


def _compare(out: Replay, logged: dict, info: dict) -> None:
    """Record the first ways this call departs from its log line."""
    k = logged.get("call")
    checks = [
        ("atomic steps", logged.get("atomic_steps"), info["atomic_steps"]),
        ("task reward", logged.get("task_reward"), info["task_reward"]),
        ("task success", logged.get("task_success"), info["task_success"]),
    ]
    for what, was, now in checks:
        if was is None:
            continue
        same = _close(float(was), float(now)) if isinstance(was, float) else was == now
        if not same:
            out.mismatches.append(f"call {k}: {what} {now} (logged {was})")
