"""What the paper's full grid costs: per-epoch cost of a paper-sized run, per task, here.

A paper run (spec defaults, `--budget paper`) is 1000 epochs of 3000 exploration atomic
steps and 1000 gradient steps at batch 1024, plus the 30k-step warm-up and an evaluation
of 20 episodes every 10 epochs. Running one takes days on a CPU, so this measures the two
parts an epoch is made of, with the engine's own pieces (build_env, make_agent,
ReplayBuffer) at paper sizes, and scales them:
    epoch_s = (expl + warmup/epochs + eval_episodes * horizon / eval_every) * step_s
              + train_steps * update_s
step_s: CPU seconds per atomic step of exploration (policy act + primitive env step +
store); update_s: CPU seconds per gradient step (sample a batch of 1024 + agent.update).
CPU time (one torch thread), not wall time, so that other load on a shared machine does
not inflate the per-core cost; the wall times are recorded beside them.
The estimate for the grid (tasks x 5 methods x 5 seeds) assumes every method costs what
`maple` costs (atomic: same env steps, cheaper updates) and one run per core.

    .venv/bin/python bench/sweep_cost.py [--specs specs/lift.yaml ...] [--steps 450]
        [--updates 30] [--threads 1] [--device cpu]

Results: bench/results/sweep_cost.json. Run it on a quiet machine: it times the CPU.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch

from maple_cli.agents import ReplayBuffer, make_agent
from maple_cli.envs import build_env
from maple_cli.spec.loader import load_spec
from maple_cli.sweep.grid import discover_specs

ROOT = Path(__file__).resolve().parents[1]
METHODS, SEEDS = 5, 5


def measure(path: Path, steps: int, updates: int, device: torch.device) -> dict:
    spec = load_spec(path, baseline="maple", budget=None)
    t0 = time.perf_counter()
    env = build_env(spec)
    build_s = time.perf_counter() - t0
    agent = make_agent(env.obs_dim, list(env.param_dims), spec.agent, device=device, seed=0)
    buf = ReplayBuffer(100_000, env.obs_dim, env.max_param_dim, spec.agent.max_calls)
    rng = np.random.default_rng(0)
    done_steps, calls, obs = 0, 0, env.reset(seed=0)
    t0, c0 = time.perf_counter(), time.process_time()
    while done_steps < steps:
        a, x = agent.act(obs, calls, False)
        nxt, r, done, info = env.step(int(a), x)
        done_steps += int(info["atomic_steps"])
        if not info.get("discard"):
            buf.add(obs, calls, int(a), x, float(r), nxt, calls + 1, bool(done))
        calls, obs = calls + 1, nxt
        if done:
            calls, obs = 0, env.reset(seed=int(rng.integers(2**31 - 1)))
    step_wall = (time.perf_counter() - t0) / done_steps
    step_s = (time.process_time() - c0) / done_steps
    env.close()
    bs = spec.agent.batch_size
    for _ in range(3):  # allocator and thread-pool warm-up, not timed
        agent.update(buf.sample(bs, rng, device), 0)
    if device.type == "cuda":
        torch.cuda.synchronize()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(updates):
        agent.update(buf.sample(bs, rng, device), 0)
    if device.type == "cuda":
        torch.cuda.synchronize()
    update_wall = (time.perf_counter() - t0) / updates
    update_s = (time.process_time() - c0) / updates
    if device.type == "cuda":  # the GPU's time is not this process's CPU time
        update_s = update_wall
    tr, ev = spec.train, spec.eval
    env_steps = (
        tr.expl_steps_per_epoch
        + tr.warmup_steps / tr.epochs
        + ev.episodes * spec.task.horizon / ev.every
    )
    epoch_env_s = env_steps * step_s
    epoch_update_s = tr.train_steps_per_epoch * update_s
    epoch_s = epoch_env_s + epoch_update_s
    return {
        "spec": str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path),
        "task": spec.task.env,
        "library": spec.library.names,
        "obs_dim": env.obs_dim,
        "env_build_s": round(build_s, 2),
        "measured_atomic_steps": done_steps,
        "measured_updates": updates,
        "step_ms": round(1e3 * step_s, 2),
        "update_ms": round(1e3 * update_s, 1),
        "step_wall_ms": round(1e3 * step_wall, 2),
        "update_wall_ms": round(1e3 * update_wall, 1),
        "epochs": tr.epochs,
        "epoch_s": round(epoch_s, 1),
        "epoch_env_s": round(epoch_env_s, 1),
        "epoch_update_s": round(epoch_update_s, 1),
        "run_h": round(tr.epochs * epoch_s / 3600, 1),
        "run_env_only_h": round(tr.epochs * epoch_env_s / 3600, 1),
    }


def _cpu_name() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--specs", nargs="*", type=Path, default=None)
    ap.add_argument("--steps", type=int, default=450, help="atomic steps timed per task")
    ap.add_argument("--updates", type=int, default=30, help="gradient steps timed per task")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (a sweep: 1/run)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--cores", type=int, nargs="*", default=[os.cpu_count() or 1, 32, 64])
    ap.add_argument("--out", type=Path, default=ROOT / "bench/results/sweep_cost.json")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    specs = args.specs or discover_specs(ROOT / "specs")
    load0 = os.getloadavg()[0]
    tasks = []
    for path in specs:
        r = measure(path, args.steps, args.updates, device)
        tasks.append(r)
        print(
            f"{r['task']:<18} step {r['step_ms']:6.2f} ms  update {r['update_ms']:6.1f} ms  "
            f"epoch {r['epoch_s']:6.1f} s ({r['epoch_env_s']:.0f} env + "
            f"{r['epoch_update_s']:.0f} updates)  run {r['run_h']:6.1f} h",
            flush=True,
        )
    runs_per_task = METHODS * SEEDS
    core_h = sum(t["run_h"] for t in tasks) * runs_per_task
    env_core_h = sum(t["run_env_only_h"] for t in tasks) * runs_per_task
    longest = max(t["run_h"] for t in tasks)
    grid = {
        "tasks": len(tasks),
        "runs": len(tasks) * runs_per_task,
        "cpu_core_hours": round(core_h, 0),
        "wall_h_by_cores": {str(c): round(max(core_h / c, longest), 1) for c in args.cores},
        "longest_run_h": longest,
        "env_only_core_hours": round(env_core_h, 0),
        "note": (
            "One single-threaded run per core, every method costed as maple. wall_h_by_cores"
            " is core-hours / cores, at least the longest run. With a GPU the gradient"
            " steps leave the CPU: env_only_core_hours is the CPU work that remains (a"
            " lower bound: GPU update time not measured here)."
        ),
    }
    doc = {
        "command": "python bench/sweep_cost.py "
        + " ".join(
            f"--{k} {v}"
            for k, v in (
                ("steps", args.steps),
                ("updates", args.updates),
                ("threads", args.threads),
                ("device", args.device),
            )
        ),
        "machine": {
            "cpu": _cpu_name(),
            "cores": os.cpu_count(),
            "torch_threads": args.threads,
            "device": str(device),
            "torch": torch.__version__,
            "load_avg_start": round(load0, 2),
            "load_avg_end": round(os.getloadavg()[0], 2),
        },
        "tasks": tasks,
        "grid": grid,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps(grid, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
