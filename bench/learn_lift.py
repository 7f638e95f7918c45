"""Learning curves of `maple` and `atomic` on Lift under the same CPU-sized budget.

Runs both baselines as `maple run specs/lift.yaml --baseline B --budget quick` (with
`--resume` where a run was started), in parallel, one torch thread each, into
runs/bench_learn_lift/, and every minute rewrites
bench/results/learn_lift/learn_lift.json and learn_lift.png (stem: --name) from their
metrics.jsonl, so partial results exist while it runs. Killed, it resumes: run it again
with the same arguments.

    nohup .venv/bin/python bench/learn_lift.py > bench/results/learn_lift/learn_lift.log 2>&1 &
    .venv/bin/python bench/learn_lift.py --plot-only      # redraw from the run folders

The figure of merit: the atomic steps (and wall time) at which `maple` first reaches >= 80%
evaluation success, and `atomic`'s success at that many atomic steps.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from maple_cli.run_folder import run_key

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results" / "learn_lift"
BASELINES = ("maple", "atomic")
THRESHOLD = 0.8


def rows(folder: Path) -> list[dict]:
    path = folder / "metrics.jsonl"
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return out


def summarise(
    runs: Path,
    spec_name: str,
    budget: str,
    seed: int,
    extra: list[str],
    baselines: tuple[str, ...] = BASELINES,
) -> dict:
    curves = {}
    status = {}
    for b in baselines:
        folder = runs / run_key(spec_name, b, seed)
        curves[b] = [
            {k: r[k] for k in ("epoch", "atomic_steps", "wall_s", "success_rate", "reward_norm")}
            for r in rows(folder)
        ]
        info = folder / "run.json"
        status[b] = json.loads(info.read_text()) if info.is_file() else {}
        final = folder / "final.json"
        if final.is_file():
            f = json.loads(final.read_text())
            status[b]["final"] = {k: f[k] for k in ("success_rate", "reward_norm", "episodes")}
    first = next((r for r in curves.get("maple", []) if r["success_rate"] >= THRESHOLD), None)
    atomic_then = None
    if first is not None and "atomic" in curves:
        before = [r for r in curves["atomic"] if r["atomic_steps"] <= first["atomic_steps"]]
        atomic_then = before[-1] if before else None
    return {
        "what": "maple vs atomic on Lift, same budget; success = task success at any step "
        "of an evaluation episode (deterministic policy)",
        "command": f"maple run specs/lift.yaml --baseline B --budget {budget} "
        + " ".join(f"--set {s}" for s in extra),
        "budget": budget,
        "sets": list(extra),
        "seed": seed,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs (shared), torch 1 thread",
        "threshold": THRESHOLD,
        "maple_first_at_threshold": first,
        "atomic_at_that_budget": atomic_then,
        "curves": curves,
        "runs": {
            b: {
                k: status[b].get(k)
                for k in ("status", "epoch", "total_epochs", "atomic_steps", "final", "git_rev")
            }
            for b in baselines
        },
    }


def plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for b, style in zip(summary["curves"], ("-o", "-s"), strict=False):
        c = summary["curves"][b]
        x = [r["atomic_steps"] / 1000 for r in c]
        axes[0].plot(x, [100 * r["success_rate"] for r in c], style, label=b, ms=4)
        axes[1].plot(x, [r["reward_norm"] for r in c], style, label=b, ms=4)
    axes[0].axhline(100 * THRESHOLD, color="grey", lw=0.8, ls="--")
    axes[0].set_ylabel("evaluation success (%)")
    axes[1].set_ylabel("task reward (0-100)")
    for ax in axes:
        ax.set_xlabel("atomic steps (thousands)")
        ax.grid(alpha=0.3)
        ax.legend()
    sets = "".join(f", {x}" for x in summary.get("sets", []))
    fig.suptitle(f"Lift, budget '{summary['budget']}'{sets}, seed {summary['seed']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(summary: dict, name: str) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    tmp = RESULTS / f".{name}.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    os.replace(tmp, RESULTS / f"{name}.json")
    plot(summary, RESULTS / f"{name}.png")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", default="quick")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", dest="sets", action="append", default=[])
    ap.add_argument("--runs-dir", type=Path, default=ROOT / "runs" / "bench_learn_lift")
    ap.add_argument("--name", default="learn_lift", help="results file stem")
    ap.add_argument(
        "--baselines", nargs="+", default=list(BASELINES), choices=BASELINES,
        help="which of the two to run (default both)",
    )  # fmt: skip
    ap.add_argument("--plot-only", action="store_true")
    ap.add_argument("--every", type=float, default=60.0, help="seconds between rewrites")
    args = ap.parse_args()

    spec_name = "lift"
    launch = tuple(dict.fromkeys(args.baselines))
    # The summary shows every baseline with a run folder, so a one-baseline run adds to it.
    baselines = tuple(
        b for b in BASELINES
        if b in launch or (args.runs_dir / run_key(spec_name, b, args.seed)).is_dir()
    )  # fmt: skip
    if args.plot_only:
        write(
            summarise(args.runs_dir, spec_name, args.budget, args.seed, args.sets, baselines),
            args.name,
        )
        return 0
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    procs = {}
    for b in launch:
        cmd = [sys.executable, "-m", "maple_cli", "run", "specs/lift.yaml", "--baseline", b,
               "--budget", args.budget, "--seed", str(args.seed), "--runs-dir",
               str(args.runs_dir), "--threads", "1"]  # fmt: skip
        folder = args.runs_dir / run_key(spec_name, b, args.seed)
        if folder.is_dir() and any(folder.iterdir()):
            cmd.append("--resume")  # started earlier: continue it
        for s in args.sets:
            cmd += ["--set", s]
        log = open(RESULTS / f"{args.name}_{b}.log", "a")  # noqa: SIM115 (lives with the child)
        procs[b] = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=log, stderr=log)
        print(f"started {b}: pid {procs[b].pid}: {' '.join(cmd)}", flush=True)
    t0 = time.monotonic()
    try:
        while True:
            alive = [b for b, p in procs.items() if p.poll() is None]
            summary = summarise(
                args.runs_dir, spec_name, args.budget, args.seed, args.sets, baselines
            )
            write(summary, args.name)
            first = summary["maple_first_at_threshold"]
            print(
                f"[{time.monotonic() - t0:7.0f} s] "
                + "  ".join(
                    f"{b}: {len(summary['curves'][b])} evals, last "
                    f"{summary['curves'][b][-1]['success_rate'] if summary['curves'][b] else '-'}"
                    for b in baselines
                )
                + (f"  maple >= 80% at {first['atomic_steps']} steps" if first else ""),
                flush=True,
            )
            if not alive:
                break
            time.sleep(args.every)
    except KeyboardInterrupt:
        for p in procs.values():
            p.send_signal(2)
        for p in procs.values():
            p.wait()
    codes = {b: p.returncode for b, p in procs.items()}
    print(f"done: exit codes {codes}", flush=True)
    return 0 if all(c == 0 for c in codes.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
