"""Where a PegInsertion policy leaves the peg: its deterministic episodes, call by call.

    python bench/peg_alignment.py runs/search/r22/peg_insertion/maple/seed_100 --seeds 7 8

Per call: the primitive, its used parameters, the call's reward, whether the handle is
held, and the peg's (t, d, cos) against the hole (success: |t| <= 0.05, d < 0.05, cos >
0.95; the hole leaves 1 cm of clearance on each side of the shaft, so entering takes d
under ~0.01). Written to tell a policy that never aligns the peg from one that aligns it
and never pushes it in (issue #14, round 22). Give seeds outside the run's evaluation
seeds (those are drawn from SeedSequence([seed, 1]); small integers are not among them).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from probe_agent import load_agent

from maple_cli.envs.factory import build_env


def trace(folder: Path, seed: int) -> list[dict]:
    """One deterministic episode of the run's last checkpoint; one row per call."""
    spec, agent, _ = load_agent(folder)
    if spec.task.env != "PegInsertion":
        raise SystemExit(f"error: {folder}: a {spec.task.env} run; this probe is PegInsertion's")
    env = build_env(spec)
    rows = []
    try:
        obs = env.reset(seed)
        for call in range(spec.agent.max_calls):
            a, x = agent.act(obs, call, deterministic=True)
            obs, r, done, info = env.step(a, x)
            t, d, cos = env.env.alignment()
            rows.append(
                {
                    "primitive": env.names[a],
                    "params": [round(float(v), 2) for v in x[: env.param_dims[a]]],
                    "reward": float(r),
                    "held": bool(env.env.handle_grasped()),
                    "t": t,
                    "d": d,
                    "cos": cos,
                    "success": bool(info.get("success", False)),
                }
            )
            if done or info.get("discard"):
                break
    finally:
        env.close()
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--seeds", type=int, nargs="+", default=[7])
    args = ap.parse_args()
    for seed in args.seeds:
        print(f"### seed {seed}\n")
        print("| call | primitive | params | reward | held | t | d | cos |")
        print("|---|---|---|---|---|---|---|---|")
        for i, row in enumerate(trace(args.run, seed)):
            print(
                f"| {i} | {row['primitive']} | {row['params']} | {row['reward']:.2f} | "
                f"{'yes' if row['held'] else 'no'} | {row['t']:+.3f} | {row['d']:.3f} | "
                f"{row['cos']:+.3f} |"
            )
        print()


if __name__ == "__main__":
    main()
