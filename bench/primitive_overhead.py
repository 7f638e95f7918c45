"""Atomic steps per second through the primitive layer vs bare robosuite env.step (Lift).

Both run in one process on the same robosuite env, in interleaved blocks (so load from
other processes hits both alike): `bare` calls env.step with a precomputed robosuite action;
`atomic` makes one PAMDP call of the atomic primitive per step (the worst case: per-call
work on every step); `reach` runs reach calls (lift-hover-lower, up to 15 steps each), the
per-step cost inside a multi-step primitive. Writes bench/results/primitive_overhead.{json,md}.

    .venv/bin/python bench/primitive_overhead.py [--steps 600] [--blocks 5]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from maple_cli.envs import build_env
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]


def bare(env, steps: int) -> float:
    rs = env.env
    env.reset(0)
    action = env.ctrl.goal_to_env(env.ctrl.pos(), env.ctrl.yaw(), 0.0)
    t = time.perf_counter()
    for _ in range(steps):
        rs.step(action)
    return time.perf_counter() - t


def atomic(env, steps: int) -> float:
    env.reset(0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.3, 0.3, size=(steps, env.max_param_dim))
    t = time.perf_counter()
    for i in range(steps):
        if env.steps_used >= env.horizon:
            env.reset(i)
        env.step(0, acts[i])
    return time.perf_counter() - t


def reach(env, steps: int) -> tuple[float, int]:
    env.reset(0)
    rng = np.random.default_rng(1)
    done, n = 0, 0
    t = time.perf_counter()
    while done < steps:
        if env.steps_used >= env.horizon:
            env.reset(n)
        _, _, _, info = env.step(1, rng.uniform(-1, 1, size=env.max_param_dim))
        done += info["atomic_steps"]
        n += 1
    return time.perf_counter() - t, done


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--blocks", type=int, default=5)
    args = ap.parse_args()
    env = build_env(load_spec(ROOT / "specs/lift.yaml"))
    bare(env, 50), atomic(env, 50), reach(env, 50)  # warm-up
    tb, ta, tr, nr = [], [], [], 0
    for _ in range(args.blocks):
        tb.append(bare(env, args.steps))
        ta.append(atomic(env, args.steps))
        t, n = reach(env, args.steps)
        tr.append(t)
        nr += n
    ms_bare = 1e3 * sum(tb) / (args.blocks * args.steps)
    ms_atomic = 1e3 * sum(ta) / (args.blocks * args.steps)
    ms_reach = 1e3 * sum(tr) / nr
    result = {
        "task": "Lift",
        "steps_per_block": args.steps,
        "blocks": args.blocks,
        "ms_per_step": {"bare": ms_bare, "atomic": ms_atomic, "reach": ms_reach},
        "steps_per_s": {"bare": 1e3 / ms_bare, "atomic": 1e3 / ms_atomic, "reach": 1e3 / ms_reach},
        "overhead_pct": {
            "atomic": 100 * (ms_atomic / ms_bare - 1),
            "reach": 100 * (ms_reach / ms_bare - 1),
        },
        "machine": platform.processor() or platform.machine(),
        "command": "python bench/primitive_overhead.py "
        f"--steps {args.steps} --blocks {args.blocks}",
    }
    out = ROOT / "bench/results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "primitive_overhead.json").write_text(json.dumps(result, indent=2) + "\n")
    lines = [
        "| path | ms / atomic step | atomic steps / s | overhead vs bare |",
        "|---|---|---|---|",
        f"| bare robosuite env.step | {ms_bare:.2f} | {1e3 / ms_bare:.0f} | - |",
    ]
    for k in ("atomic", "reach"):
        ms = result["ms_per_step"][k]
        lines.append(
            f"| PAMDP `{k}` calls | {ms:.2f} | {1e3 / ms:.0f} | {result['overhead_pct'][k]:+.1f}% |"
        )
    (out / "primitive_overhead.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
