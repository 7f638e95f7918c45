"""How far a task's plan episode moves when its start is nudged by ~1e-14: the task's own
sensitivity, to read the fast control loop's deviations from robosuite's against.

For each seed the task's scripted plan runs twice under one control loop (default `exact`,
robosuite's maths bit for bit): as it is, and with `--eps` added to the arm's first joint
velocity right after the reset. Prints the largest qpos deviation over the episode, both
successes and both task rewards (docs/benchmarks.md, "The Cholesky OSC").

    .venv/bin/python bench/plan_sensitivity.py cleanup --seeds 0 1 [--eps 1e-14]
        [--loop exact|fast|robosuite]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from maple_cli.envs import build_env
from maple_cli.plans import load_plan, run_episode
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]


def episode(env, plan, seed: int, eps: float):
    """(qpos after every atomic step, EpisodeResult), with `eps` on qvel[0] after reset."""
    trace: list[np.ndarray] = []
    reset = env.env.reset

    def nudged_reset(*args, **kwargs):
        out = reset(*args, **kwargs)
        env.env.sim.data.qvel[0] += eps
        return out

    env.env.reset = nudged_reset
    try:
        with env.watching(lambda: trace.append(env.env.sim.data.qpos.copy())):
            res = run_episode(env, plan, seed=seed)
    finally:
        env.env.reset = reset
    return np.array(trace), res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("task")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--eps", type=float, default=1e-14)
    ap.add_argument("--loop", choices=["exact", "fast", "robosuite"], default="exact")
    args = ap.parse_args()
    spec = load_spec(ROOT / f"specs/{args.task}.yaml", overrides=[f"task.control_loop={args.loop}"])
    env = build_env(spec)
    try:
        env.reset(0)  # the plan's expressions are checked against a live state
        plan = load_plan(ROOT / f"specs/plans/{args.task}.yaml", env)
        for seed in args.seeds:
            (a, ra), (b, rb) = episode(env, plan, seed, 0.0), episode(env, plan, seed, args.eps)
            n = min(len(a), len(b))
            dev = float(np.max(np.abs(a[:n] - b[:n]))) if n else 0.0
            print(
                f"{args.task} seed {seed} ({args.loop}, eps {args.eps:g}): steps {len(a)} / "
                f"{len(b)}, largest qpos deviation {dev:.2g}, success {ra.success} / "
                f"{rb.success}, task reward {ra.task_reward:.2f} / {rb.task_reward:.2f}"
            )
    finally:
        env.close()


if __name__ == "__main__":
    main()
