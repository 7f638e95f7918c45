"""Atomic steps per second through the primitive layer vs the bare control step (Lift).

The bare control step is the one the spec's `task.control_loop` gives the PAMDP (`--loop`:
fast, the lean loop, by default; robosuite, robosuite's env.step).

Both run in one process on the same robosuite env and the SAME physics: the layer's run
records every robosuite action it sends, and the bare run replays those actions with plain
env.step from the same seeded resets, so the two differ only by the layer's own work
(interpreter, controller mapping, affordance, success checks, pose recording, observation
vector). `atomic`: one PAMDP call of the atomic primitive per step (per-call work on every
step: the worst case); `reach`: reach calls of up to 15 steps. Blocks alternate; timing is
CPU seconds of this process (time.process_time), which load from other processes on a
shared machine does not inflate. Resets are not timed. Writes
bench/results/primitive_overhead.{json,md}.

    .venv/bin/python bench/primitive_overhead.py [--steps 100] [--blocks 16]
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


def layer(env, index: int, steps: int, seed: int) -> tuple[float, float, list]:
    """Run PAMDP calls for about `steps` atomic steps: CPU time of the calls, CPU time inside
    robosuite's env.step during them, and the actions sent."""
    sent = []
    step = env._env_step  # the control step the PAMDP calls (the spec's control loop)
    inner = [0.0]

    def recording(action):
        sent.append(action)
        t = time.process_time()
        out = step(action)
        inner[0] += time.process_time() - t
        return out

    env._env_step = recording
    rng = np.random.default_rng(seed)
    lo = -0.3 if index == 0 else -1.0
    elapsed, done, episode = 0.0, 0, 0
    try:
        env.reset(seed)
        sent.append(("reset", seed))
        while done < steps:
            if env.steps_used >= env.horizon:
                episode += 1
                env.reset(seed + episode)
                sent.append(("reset", seed + episode))
            p = rng.uniform(lo, -lo, size=env.max_param_dim)
            t = time.process_time()
            _, _, _, info = env.step(index, p)
            elapsed += time.process_time() - t
            done += info["atomic_steps"]
    finally:
        env._env_step = step
    return elapsed, inner[0], sent


def bare(env, sent: list) -> tuple[float, int]:
    step = env._env_step
    elapsed, n = 0.0, 0
    for item in sent:
        if isinstance(item, tuple):
            env.reset(item[1])
            continue
        t = time.process_time()
        step(item)
        elapsed += time.process_time() - t
        n += 1
    return elapsed, n


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--blocks", type=int, default=16)
    ap.add_argument("--loop", choices=["fast", "robosuite"], default="fast")
    args = ap.parse_args()
    env = build_env(
        load_spec(ROOT / "specs/lift.yaml", overrides=[f"task.control_loop={args.loop}"])
    )
    layer(env, 0, 50, 99)  # warm-up
    totals = {"atomic": [0.0, 0.0, 0.0, 0], "reach": [0.0, 0.0, 0.0, 0]}
    for b in range(args.blocks):
        for name, index in (("atomic", 0), ("reach", 1)):
            t_layer, t_inner, sent = layer(env, index, args.steps, seed=100 * b + index)
            t_bare, n = bare(env, sent)
            totals[name][0] += t_layer
            totals[name][1] += t_inner
            totals[name][2] += t_bare
            totals[name][3] += n
    result = {
        "task": "Lift",
        "control_loop": args.loop,
        "steps_per_block": args.steps,
        "blocks": args.blocks,
    }
    lines = [
        "| path | CPU ms / atomic step through the layer | of which the layer's own work | "
        "bare control step, same actions | overhead (own work / bare step) | "
        "overhead (layer / bare, noisier) |",
        "|---|---|---|---|---|---|",
    ]
    for name, (tl, ti, tb, n) in totals.items():
        ms_l, ms_own, ms_b = 1e3 * tl / n, 1e3 * (tl - ti) / n, 1e3 * tb / n
        result[name] = {
            "layer_ms_per_step": ms_l,
            "layer_own_ms_per_step": ms_own,
            "bare_ms_per_step": ms_b,
            "layer_steps_per_s": 1e3 / ms_l,
            "bare_steps_per_s": 1e3 / ms_b,
            "overhead_pct": 100 * ms_own / ms_b,
            "overhead_pct_end_to_end": 100 * (ms_l / ms_b - 1),
            "atomic_steps": n,
        }
        lines.append(
            f"| PAMDP `{name}` calls | {ms_l:.2f} | {ms_own:.3f} | {ms_b:.2f} | "
            f"{100 * ms_own / ms_b:.1f}% | {100 * (ms_l / ms_b - 1):+.1f}% |"
        )
    result["clock"] = "process_time (CPU seconds of this process)"
    result["machine"] = platform.processor() or platform.machine()
    result["command"] = (
        f"python bench/primitive_overhead.py --steps {args.steps} --blocks {args.blocks} "
        f"--loop {args.loop}"
    )
    out = ROOT / "bench/results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "primitive_overhead.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / "primitive_overhead.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
