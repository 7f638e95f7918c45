"""The shipped plans of our own tasks (Cleanup, PegInsertion) over seeded episodes.

    .venv/bin/python bench/plans_custom.py [--episodes 20] [--seed 0]

Real robosuite simulation through the PAMDP env, exactly as `maple rollout` runs a plan.
Per task: success rate (task success at any atomic step, the paper's measure), success at the
episode's end, mean atomic steps, normalised task reward, the per-stage outcomes the success
test combines, and the mean affordance score of each primitive's calls. Writes
bench/results/plans_custom.{json,md}. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from maple_cli.envs import build_env
from maple_cli.plans import load_plan, run_episode
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]
TASKS = ("cleanup", "peg_insertion")


def stage_outcomes(name: str, task) -> dict[str, float]:
    """What the success test combines, at the episode's end."""
    if name == "cleanup":
        return {
            "spam_in_bin": float(task.spam_in_bin()),
            "jello_to_corner_m": task.jello_to_corner(),
        }
    t, d, cos = task.alignment()
    return {"t": t, "d": d, "cos": cos}


def run_task(name: str, episodes: int, seed: int) -> dict:
    env = build_env(load_spec(ROOT / "specs" / f"{name}.yaml"))
    plan = load_plan(ROOT / "specs" / "plans" / f"{name}.yaml", env)
    rows, affordance = [], defaultdict(list)
    start = time.perf_counter()
    for i in range(episodes):
        r = run_episode(env, plan, seed + i, keep_calls=True)
        for call in r.calls:
            affordance[call["primitive"]].append(call["affordance"])
        rows.append({**r.summary(), **stage_outcomes(name, env.env)})
    wall = time.perf_counter() - start
    env.close()
    n = len(rows)
    return {
        "task": name,
        "command": (
            f"maple rollout specs/{name}.yaml --plan specs/plans/{name}.yaml "
            f"-n {episodes} --seed {seed}"
        ),
        "episodes": n,
        "success_rate": sum(r["success"] for r in rows) / n,
        "success_final_rate": sum(r["success_final"] for r in rows) / n,
        "atomic_steps_mean": float(np.mean([r["atomic_steps"] for r in rows])),
        "atomic_steps_max": int(max(r["atomic_steps"] for r in rows)),
        "reward_norm_mean": float(np.mean([r["reward_norm"] for r in rows])),
        "affordance_mean": {k: float(np.mean(v)) for k, v in affordance.items()},
        "failed_seeds": [r["seed"] for r in rows if not r["success"]],
        "wall_s": wall,
        "rows": rows,
    }


def markdown(results: list[dict]) -> str:
    lines = [
        "| task | success (any step) | success (end) | mean atomic steps (max) | reward_norm "
        "| failed seeds | command |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['task']} | {100 * r['success_rate']:.0f}% "
            f"| {100 * r['success_final_rate']:.0f}% "
            f"| {r['atomic_steps_mean']:.1f} ({r['atomic_steps_max']}) "
            f"| {r['reward_norm_mean']:.1f} "
            f"| {', '.join(map(str, r['failed_seeds'])) or '-'} | `{r['command']}` |"
        )
    lines.append("")
    lines.append("Mean affordance score per primitive (1 = inside the keypoint box):")
    lines.append("")
    for r in results:
        aff = ", ".join(f"{k} {v:.2f}" for k, v in r["affordance_mean"].items())
        lines.append(f"- {r['task']}: {aff}")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    ap.add_argument(
        "--out", default="plans_custom", help="results name: bench/results/OUT.{json,md}"
    )
    args = ap.parse_args()
    results = [run_task(name, args.episodes, args.seed) for name in TASKS]
    out = ROOT / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    meta = {"machine": platform.platform(), "python": platform.python_version()}
    meta["command"] = (
        f"python bench/plans_custom.py --episodes {args.episodes} --seed {args.seed} "
        f"--out {args.out}"
    )
    doc = json.dumps({"meta": meta, "results": results}, indent=1)
    (out / f"{args.out}.json").write_text(doc)
    table = markdown(results)
    (out / f"{args.out}.md").write_text(table)
    print(table)


if __name__ == "__main__":
    main()
