"""Plan success per task over seeded episodes (default 20, seeds 0..19): the figures the
table in docs/primitives_and_tasks.md quotes. Writes bench/results/plans.{json,md}.

    .venv/bin/python bench/plans.py [--episodes 20] [--tasks lift stack ...]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from maple_cli.envs import build_env
from maple_cli.plans import load_plan, run_plan, summarize
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]
TASKS = ["lift", "stack", "pick_place_can", "door", "nut_assembly", "wipe"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tasks", nargs="*", default=TASKS)
    args = ap.parse_args()
    out = ROOT / "bench/results"
    out.mkdir(parents=True, exist_ok=True)
    path = out / "plans.json"
    rows = json.loads(path.read_text()) if path.exists() else {}
    for task in args.tasks:
        env = build_env(load_spec(ROOT / f"specs/{task}.yaml"))
        plan = load_plan(ROOT / f"specs/plans/{task}.yaml", env)
        t = time.perf_counter()
        s = summarize(run_plan(env, plan, args.episodes, seed=args.seed))
        wall = time.perf_counter() - t
        env.close()
        rows[task] = {
            "episodes": args.episodes,
            "seed": args.seed,
            "success_rate": s["success_rate"],
            "atomic_steps_mean": s["atomic_steps_mean"],
            "task_reward_mean": s["task_reward_mean"],
            "wiped_fraction_mean": s.get("wiped_fraction_mean"),
            "wall_s": wall,
            "command": f"maple rollout specs/{task}.yaml --plan specs/plans/{task}.yaml "
            f"--episodes {args.episodes} --seed {args.seed}",
        }
        print(task, json.dumps(rows[task]), flush=True)
        path.write_text(json.dumps(rows, indent=2) + "\n")
    lines = [
        "| task | success | markers wiped | mean atomic steps | command |",
        "|---|---|---|---|---|",
    ]
    for task in TASKS:
        if task not in rows:
            continue
        r = rows[task]
        wiped = "-" if r["wiped_fraction_mean"] is None else f"{r['wiped_fraction_mean']:.0%}"
        lines.append(
            f"| {task} | {r['success_rate']:.0%} ({r['episodes']} episodes) | {wiped} | "
            f"{r['atomic_steps_mean']:.1f} | `{r['command']}` |"
        )
    (out / "plans.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
