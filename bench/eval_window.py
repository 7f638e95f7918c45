"""Mean evaluation success over a window of epochs, per run (issue #14).

    python bench/eval_window.py RUN_OR_RECORD [...] --epochs LO HI [--json]

A run's final evaluation is 20 episodes, each in-training one 10: one final number is a
coarse measure of a setting, and the budget search (docs/cpu_budget.md) compares settings by
the mean of the in-training evaluations over a window of epochs as well. Per run folder or
committed record (searched recursively for run.json, as `maple report` does): the number of
evaluations whose epoch lies in [LO, HI], the mean of their success rates and of their task
reward /100, the lowest and highest success, and the final evaluation's success.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from maple_cli.report.load import find_runs, load_run


def window(metrics: list[dict], lo: int, hi: int) -> dict | None:
    """The window's summary of a run's evaluation rows, or None when none lies in it."""
    rows = [m for m in metrics if "success_rate" in m and lo <= m.get("epoch", -1) <= hi]
    if not rows:
        return None
    success = [float(m["success_rate"]) for m in rows]
    return {
        "evaluations": len(rows),
        "success_mean": sum(success) / len(rows),
        "reward_mean": sum(float(m["reward_norm"]) for m in rows) / len(rows),
        "success_min": min(success),
        "success_max": max(success),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders or folders holding them")
    ap.add_argument("--epochs", nargs=2, type=int, required=True, metavar=("LO", "HI"))
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = ap.parse_args(argv)
    lo, hi = args.epochs
    if lo > hi:
        print(f"error: --epochs {lo} {hi}: LO is above HI; give the window low to high",
              file=sys.stderr)  # fmt: skip
        return 2
    out = []
    for root in args.runs:
        folders = find_runs(root) if root.is_dir() else []
        if not folders:
            print(f"error: {root}: no run folder (run.json) found; give a run folder or a record",
                  file=sys.stderr)  # fmt: skip
            return 2
        for folder in folders:
            run = load_run(folder, root)
            w = window(run.metrics, lo, hi)
            final = run.final["success_rate"] if run.final else None
            out.append({"run": str(folder), **(w or {"evaluations": 0}), "final": final})
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"evaluations with epoch in [{lo}, {hi}]:\n")
    print("| run | evaluations | success mean | min-max | reward /100 mean | final |")
    print("|---|---|---|---|---|---|")
    for r in out:
        final = "-" if r["final"] is None else f"{100 * r['final']:.0f}%"
        if r["evaluations"] == 0:
            print(f"| {r['run']} | 0 | - | - | - | {final} |")
            continue
        print(
            f"| {r['run']} | {r['evaluations']} | {100 * r['success_mean']:.1f}% | "
            f"{100 * r['success_min']:.0f}-{100 * r['success_max']:.0f}% | "
            f"{r['reward_mean']:.1f} | {final} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
