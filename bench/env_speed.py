"""Atomic steps per second through PrimitiveEnv with robosuite's control loop and the lean
one, on all eight tasks, beside the raw physics rate that bounds them; plus what the lean
loop must keep: the same plan outcome on seeds 0..N-1 and the largest qpos deviation.

Per task, in one process and interleaved (the order of the two loops alternates from round
to round, so load from other processes on a shared machine falls on both):
- `atomic`: rounds of random atomic calls (one control step per call: the layer's per-call
  work on every step, the worst case), the same parameters and seeded resets for both;
- `plan`: the task's scripted plan (specs/plans/<task>.yaml) on seeds 0..N-1, once per loop
  per seed: its calls are multi-step primitives, as a trained policy's mostly are. Per
  seed, success, episode length, task reward (within 1e-9 relative) and the qpos of every
  atomic step are compared between the loops: the seeds whose success differs, those whose
  length or reward differs, the largest qpos deviation;
- `physics`: the raw limit, `n_substeps x (mj_step1 + mj_step2)` per control step, timed
  from the states the lean loop passed through (mj_setState, then the substeps with the
  controls recorded there): no controller at all. Atomic calls and plan calls each get
  their own limit, from their own states (a plan's contacts, Wipe's pressing or Nut's
  mesh contacts, cost more than random arm motion).

Speeds are CPU seconds of this process (time.process_time) and wall seconds; the ratio is
the median over rounds of (robosuite time / lean time) for the same work. Writes
bench/results/env_speed.{json,md}.

    .venv/bin/python bench/env_speed.py [--tasks lift ...] [--rounds 5] [--calls 60]
        [--plan-seeds 20] [--task-code] [--exact] [--out STEM]

`--task-code` adds a variant, the lean loop with robosuite's own task code
(`lean_task_code` off), and a column with the lean task code's own gain
(maple_cli/envs/lean_task.py); `--exact` adds the lean loop with robosuite's own OSC maths
(`task.control_loop: exact`, bit-identical) and a column with the fast (Cholesky) kernel's
gain over it. Their plan states are compared with robosuite's loop's too, per variant.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import mujoco
import numpy as np

from maple_cli.envs import build_env
from maple_cli.plans import load_plan, run_episode
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]
TASKS = sorted(p.stem for p in (ROOT / "specs/plans").glob("*.yaml"))
"""Every shipped task with a scripted plan: the eight tasks of the paper."""
LOOPS = ("robosuite", "fast")
TASK_CODE = "fast_robosuite_task_code"
"""--task-code: the lean loop with robosuite's own task code (`lean_task_code` off), to
show what maple_cli.envs.lean_task adds on its own."""


GAINS = {
    TASK_CODE: ("task_code", "lean task code's gain"),
    "exact": ("exact", "Cholesky OSC's gain over the exact kernel"),
}
"""Extra variants: (key prefix in the JSON, table column); each is timed against `fast`."""


def build(task: str, loop: str):
    env = build_env(
        load_spec(
            ROOT / f"specs/{task}.yaml",
            overrides=[f"task.control_loop={'fast' if loop == TASK_CODE else loop}"],
        )
    )
    if loop == TASK_CODE:
        env.env.lean_task_code = False
    return env


def rotated(loops: tuple[str, ...], r: int) -> tuple[str, ...]:
    """The order of round r: each variant goes first in turn (load falls on all)."""
    k = r % len(loops)
    return loops[k:] + loops[:k]


class Clock:
    """CPU and wall seconds of a block."""

    def __enter__(self):
        self.cpu, self.wall = time.process_time(), time.perf_counter()
        return self

    def __exit__(self, *exc) -> None:
        self.cpu = time.process_time() - self.cpu
        self.wall = time.perf_counter() - self.wall


def sim_state(env) -> np.ndarray:
    """MuJoCo's integration state (controls included), for physics_rate to start from."""
    m, d = env.env.sim.model._model, env.env.sim.data._data
    s = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(m, d, s, mujoco.mjtState.mjSTATE_INTEGRATION)
    return s


def atomic_round(env, calls: int, seed: int, states: list | None = None) -> tuple[Clock, int]:
    """`calls` random atomic calls from a seeded reset (resets are not timed)."""
    rng = np.random.default_rng(seed)
    params = rng.uniform(-1, 1, (calls, env.max_param_dim))
    env.reset(seed)
    steps, total = 0, Clock()
    total.cpu = total.wall = 0.0
    for k in range(calls):
        if env.steps_used >= env.horizon:
            env.reset(seed + 1000 + k)
        if states is not None:  # the state this control step starts from (not timed)
            states.append(sim_state(env))
        with Clock() as c:
            env.step(0, params[k])
        total.cpu += c.cpu
        total.wall += c.wall
        steps += 1
    return total, steps


def physics_rate(env, states: list) -> tuple[float, float]:
    """Control steps per CPU and wall second of bare physics from the recorded states."""
    m, d = env.env.sim.model._model, env.env.sim.data._data
    n = int(env.env.control_timestep / env.env.model_timestep)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    cpu = wall = 0.0
    for s in states:
        mujoco.mj_setState(m, d, s, spec)
        with Clock() as c:
            for _ in range(n):
                mujoco.mj_step1(m, d)
                mujoco.mj_step2(m, d)
        cpu += c.cpu
        wall += c.wall
    return len(states) / cpu, len(states) / wall


def plan_episode(
    env, plan, seed: int, states: list | None = None
) -> tuple[Clock, dict, np.ndarray]:
    """One plan episode, timed; the qpos after every atomic step, and into `states` the
    state each atomic step after the first starts from (the hook is timed: record on
    every loop so that it costs each the same)."""
    trace: list[np.ndarray] = []

    def hook() -> None:
        trace.append(env.env.sim.data.qpos.copy())
        if states is not None:
            states.append(sim_state(env))

    with env.watching(hook), Clock() as c:
        res = run_episode(env, plan, seed=seed)
    out = {"success": res.success, "task_reward": res.task_reward, "steps": res.atomic_steps}
    return c, out, np.array(trace)


def same_outcome(a: dict, b: dict) -> bool:
    """The same success and length, and the task reward within 1e-9 relative (the fast
    kernel's 1e-14 torque differences reach the reward's last digits)."""
    return (a["success"], a["steps"]) == (b["success"], b["steps"]) and bool(
        np.isclose(a["task_reward"], b["task_reward"], rtol=1e-9, atol=1e-12)
    )


def median_ratio(slow: list[float], fast: list[float]) -> float:
    return statistics.median(s / f for s, f in zip(slow, fast, strict=True))


def bench_task(
    task: str, rounds: int, calls: int, plan_seeds: int, loops: tuple[str, ...] = LOOPS
) -> dict:
    envs = {loop: build(task, loop) for loop in loops}
    for env in envs.values():  # warm-up: numba compiles on first use, caches fill
        atomic_round(env, 10, 999)
    cpu = {loop: [] for loop in loops}
    wall = {loop: [] for loop in loops}
    steps = 0
    states: list = []
    for r in range(rounds):
        for loop in rotated(loops, r):
            c, steps = atomic_round(
                envs[loop], calls, seed=r, states=states if loop == "fast" else None
            )
            cpu[loop].append(c.cpu)
            wall[loop].append(c.wall)
    phys_cpu, phys_wall = physics_rate(envs["fast"], states)
    row: dict = {"task": task, "atomic_calls_per_round": steps, "rounds": rounds}
    for loop in loops:
        row[f"atomic_{loop}_steps_per_cpu_s"] = steps * rounds / sum(cpu[loop])
        row[f"atomic_{loop}_steps_per_wall_s"] = steps * rounds / sum(wall[loop])
    row["atomic_ratio_cpu"] = median_ratio(cpu["robosuite"], cpu["fast"])
    row["atomic_ratio_wall"] = median_ratio(wall["robosuite"], wall["fast"])
    row["physics_steps_per_cpu_s"] = phys_cpu
    row["physics_steps_per_wall_s"] = phys_wall
    row["atomic_fast_share_of_physics"] = row["atomic_fast_steps_per_cpu_s"] / phys_cpu

    plans = {loop: load_plan(ROOT / f"specs/plans/{task}.yaml", envs[loop]) for loop in loops}
    pcpu = {loop: [] for loop in loops}
    psteps = {loop: 0 for loop in loops}
    outcome = {loop: [] for loop in loops}
    max_dev = {loop: 0.0 for loop in loops[1:]}
    differing: dict[str, list[int]] = {loop: [] for loop in loops[1:]}
    success_differing: dict[str, list[int]] = {loop: [] for loop in loops[1:]}
    plan_states: dict[str, list] = {loop: [] for loop in loops}  # recorded on all: same cost
    for seed in range(plan_seeds):
        traces = {}
        for loop in rotated(loops, seed):
            c, out, trace = plan_episode(envs[loop], plans[loop], seed, plan_states[loop])
            pcpu[loop].append(c.cpu)
            psteps[loop] += out["steps"]
            outcome[loop].append(out)
            traces[loop] = trace
        a = traces["robosuite"]
        for other in loops[1:]:
            b = traces[other]
            if not same_outcome(outcome["robosuite"][-1], outcome[other][-1]) or (
                a.shape != b.shape
            ):
                differing[other].append(seed)
            if outcome["robosuite"][-1]["success"] != outcome[other][-1]["success"]:
                success_differing[other].append(seed)
            if a.shape == b.shape and a.size:
                max_dev[other] = max(max_dev[other], float(np.max(np.abs(a - b))))
    for loop, (key, _) in GAINS.items():
        if loop in loops:
            row[f"{key}_ratio_atomic_cpu"] = median_ratio(cpu[loop], cpu["fast"])
    if plan_seeds:
        for loop in loops:
            row[f"plan_{loop}_steps_per_cpu_s"] = psteps[loop] / sum(pcpu[loop])
            row[f"plan_{loop}_success"] = sum(o["success"] for o in outcome[loop]) / plan_seeds

        def per_step(loop: str) -> list[float]:
            """CPU seconds per atomic step of each plan episode."""
            return [t / o["steps"] for t, o in zip(pcpu[loop], outcome[loop], strict=True)]

        row["plan_ratio_cpu"] = median_ratio(per_step("robosuite"), per_step("fast"))
        for loop, (key, _) in GAINS.items():
            if loop in loops:
                row[f"{key}_ratio_plan_cpu"] = median_ratio(per_step(loop), per_step("fast"))
        plan_phys, _ = physics_rate(envs["fast"], plan_states["fast"])
        row["plan_physics_steps_per_cpu_s"] = plan_phys
        row["plan_fast_share_of_physics"] = row["plan_fast_steps_per_cpu_s"] / plan_phys
        row["plan_seeds"] = plan_seeds
        row["plan_max_qpos_deviation"] = max_dev["fast"]
        row["plan_seeds_differing"] = differing["fast"]
        row["plan_seeds_success_differing"] = success_differing["fast"]
        for loop in loops[2:]:
            row[f"plan_max_qpos_deviation_{loop}"] = max_dev[loop]
            row[f"plan_seeds_differing_{loop}"] = differing[loop]
            row[f"plan_seeds_success_differing_{loop}"] = success_differing[loop]
    for env in envs.values():
        env.close()
    return row


def table(rows: dict) -> list[str]:
    lines = [
        "| task | atomic calls: robosuite / lean (steps/s) | ratio | plan calls: robosuite / "
        "lean (steps/s) | ratio | physics limit (steps/s; atomic / plan states) | lean's "
        "share of it (atomic / plan) | plan success robosuite / lean (seeds) | largest qpos "
        "deviation |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    gains = [
        (key, title)
        for key, title in GAINS.values()
        if any(f"{key}_ratio_atomic_cpu" in r for r in rows.values())
    ]
    for _, title in gains:
        lines[0] += f" {title} (atomic / plan) |"
        lines[1] += "---|"
    for task in TASKS:
        if task not in rows:
            continue
        r = rows[task]
        plan = (
            f"{r['plan_robosuite_steps_per_cpu_s']:.0f} / {r['plan_fast_steps_per_cpu_s']:.0f} | "
            f"{r['plan_ratio_cpu']:.2f}x"
            if "plan_ratio_cpu" in r
            else "- | -"
        )
        share = f"{r['atomic_fast_share_of_physics']:.0%}"
        if "plan_fast_share_of_physics" in r:
            share += f" / {r['plan_fast_share_of_physics']:.0%}"
        success = "-"
        if "plan_seeds" in r:
            head = (
                f"{r['plan_robosuite_success']:.0%} / {r['plan_fast_success']:.0%} "
                f"({r['plan_seeds']}; "
            )
            if "plan_seeds_success_differing" in r:
                tail = (
                    f"success differs: {r['plan_seeds_success_differing'] or 'none'}; "
                    f"length or reward: {len(r['plan_seeds_differing'])})"
                )
            else:  # older records compared whole outcomes only
                tail = f"differing: {r['plan_seeds_differing'] or 'none'})"
            success = head + tail
        dev = f"{r['plan_max_qpos_deviation']:.1g}" if "plan_seeds" in r else "-"
        phys = f"{r['physics_steps_per_cpu_s']:.0f}"
        if "plan_physics_steps_per_cpu_s" in r:
            phys += f" / {r['plan_physics_steps_per_cpu_s']:.0f}"
        lines.append(
            f"| {task} | {r['atomic_robosuite_steps_per_cpu_s']:.0f} / "
            f"{r['atomic_fast_steps_per_cpu_s']:.0f} | {r['atomic_ratio_cpu']:.2f}x | {plan} | "
            f"{phys} | {share} | {success} | {dev} |"
        )
        for key, _ in gains:
            gain = [r.get(f"{key}_ratio_{kind}_cpu") for kind in ("atomic", "plan")]
            lines[-1] += " " + " / ".join("-" if g is None else f"{g:.2f}x" for g in gain) + " |"
    return lines


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", nargs="*", default=TASKS, choices=TASKS)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--calls", type=int, default=60)
    ap.add_argument("--plan-seeds", type=int, default=20)
    ap.add_argument("--out", default="env_speed", help="file stem under bench/results/")
    ap.add_argument(
        "--task-code",
        action="store_true",
        help="also time the lean loop with robosuite's own task code (lean_task_code off)",
    )
    ap.add_argument(
        "--exact",
        action="store_true",
        help="also time the lean loop with robosuite's own OSC maths (control_loop: exact)",
    )
    args = ap.parse_args()
    loops = (*LOOPS, *([TASK_CODE] if args.task_code else []), *(["exact"] if args.exact else []))
    out = ROOT / "bench/results"
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{args.out}.json"
    saved = json.loads(path.read_text()) if path.exists() else {}
    rows = saved.get("tasks", {})
    for task in args.tasks:
        load = os.getloadavg()[0]
        rows[task] = bench_task(task, args.rounds, args.calls, args.plan_seeds, loops)
        rows[task]["load_avg_1min_before"] = load
        print(task, json.dumps(rows[task]), flush=True)
        meta = {
            "clock": "process_time (CPU seconds of this process); wall rates in the JSON",
            "machine": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "command": "python bench/env_speed.py "
            + " ".join(
                [
                    f"--rounds {args.rounds}",
                    f"--calls {args.calls}",
                    f"--plan-seeds {args.plan_seeds}",
                    *(["--task-code"] if args.task_code else []),
                    *(["--exact"] if args.exact else []),
                ]
            ),  # fmt: skip
        }
        path.write_text(json.dumps({**meta, "tasks": rows}, indent=2) + "\n")
    lines = table(rows)
    (out / f"{args.out}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
