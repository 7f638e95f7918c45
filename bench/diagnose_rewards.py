"""Issue #14, item 1 (the part that needs no training): does the reward the agent optimises
rank each task's scripted plan above the behaviours MAPLE collapsed onto at the quick budget?

    nice -n 10 .venv/bin/python bench/diagnose_rewards.py [--seed0 1000] [--episodes 10]
        [--trunc-episodes 5] [--tasks lift stack ...]

Per task (spec specs/<task>.yaml, loaded with budget "quick", baseline maple) and behaviour,
seeded episodes run through the PAMDP env exactly as the runner runs them:

- the per-call reward is what PrimitiveEnv.step returns (maple_cli/envs/pamdp.py, `total =
  float(reward) - self._aff_scale * (1.0 - score)`: the LAST atomic step's task reward minus
  affordances.scale * (1 - affordance score));
- the SAC target is `y = s.reward_scale * reward + (1.0 - done) * s.gamma * soft_v`
  (maple_cli/agents/sac.py, Agent.losses) with done always False (the runner stores every
  transition non-terminal, maple_cli/runner.py `_episode`), so the return of a behaviour from
  the first call is G = sum_t gamma^t * agent.reward_scale * r_t over the stored calls, plus
  the time-limit bootstrap gamma^T * V(s_T) the critic adds at the end (not observable without
  a critic; `G_boot` below estimates it by assuming the last call's reward persists:
  gamma^T * reward_scale * r_last / (1 - gamma));
- a call that overruns the atomic budget (info["discard"]) is not stored and ends the
  episode (runner `_episode`): it is excluded from every sum here.

Seeds seed0 .. seed0 + episodes - 1 (default 1000-1009), checked against the evaluation
seeds the runner draws (np.random.SeedSequence([spec.seed, 1]).generate_state(n)) for spec
seeds 0-99. Writes bench/results/diagnose_rewards.{json,md}. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from maple_cli.envs import affordance, build_env
from maple_cli.envs.pamdp import PrimitiveEnv
from maple_cli.plans import Plan, load_plan, run_episode
from maple_cli.primitives.interpreter import bind, reached_point
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]
TASKS = [
    "lift",
    "stack",
    "pick_place_can",
    "door",
    "nut_assembly",
    "wipe",
    "cleanup",
    "peg_insertion",
]
BUDGET = "quick"

# A chooser picks the next call: (env, call number, rng) -> (primitive index, params).
Chooser = Callable[[PrimitiveEnv, int, np.random.Generator], tuple[int, np.ndarray]]


def _zero(env: PrimitiveEnv) -> np.ndarray:
    return np.zeros(env.max_param_dim)


def _rand(env: PrimitiveEnv, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, env.max_param_dim)


def only(name: str, random_params: bool) -> Chooser:
    def choose(env, n, rng):
        p = _rand(env, rng) if random_params else _zero(env)
        return env.names.index(name), p

    choose.needs = {name}
    return choose


def uniform_random(env, n, rng):
    return int(rng.integers(len(env.names))), _rand(env, rng)


def sequence(parts: list[tuple[str, int | None]], random_params: bool) -> Chooser:
    """Calls `name` `count` times for each part in order; count None = until the budget ends.
    A count given as -1 means "N", fixed at its first call as (atomic steps left) // 5: the
    PegInsertion sketch `atomic x N, release x N` (release takes 4 steps) fills the budget."""
    state: dict[str, int] = {}

    def choose(env, n, rng):
        if n == 0:
            state.clear()  # a new episode
        k = n
        for name, count in parts:
            if count == -1:
                if "N" not in state:
                    state["N"] = max(1, (env.horizon - env.steps_used) // 5)
                count = state["N"]
            if count is None or k < count:
                p = _rand(env, rng) if random_params else _zero(env)
                return env.names.index(name), p
            k -= count
        name = parts[-1][0]
        p = _rand(env, rng) if random_params else _zero(env)
        return env.names.index(name), p

    choose.needs = {name for name, _ in parts}
    return choose


def generic_behaviours() -> dict[str, Chooser]:
    return {
        "release_all": only("release", False),
        "atomic_zero": only("atomic", False),
        "atomic_random": only("atomic", True),
        "uniform_random": uniform_random,
    }


def task_mixes(task: str) -> dict[str, Chooser]:
    """The final sketches of the failed quick-budget runs reported in issue #14."""
    if task == "peg_insertion":
        parts = [("release", 1), ("grasp", 2), ("atomic", -1), ("release", None)]
        return {
            "mix_peg_zero": sequence(parts, False),
            "mix_peg_random": sequence(parts, True),
        }
    if task == "stack":
        parts = [("release", 33), ("atomic", None)]
        return {"mix_stack_zero": sequence(parts, False)}
    if task == "pick_place_can":
        parts = [("release", 36), ("atomic", None)]
        return {"mix_ppc_zero": sequence(parts, False)}
    if task == "cleanup":
        return {"push_random": only("push", True)}
    return {}


def call_record(info: dict, reward: float, phase: str) -> dict:
    return {
        "primitive": info["primitive"],
        "reward": float(reward),
        "task_reward": float(info["task_reward"]),
        "task_reward_sum": float(info["task_reward_sum"]),
        "affordance": float(info["affordance"]),
        "atomic_steps": int(info["atomic_steps"]),
        "success_any": bool(info["task_success_any"]),
        "success_end": bool(info["task_success"]),
        "discard": bool(info["discard"]),
        "phase": phase,
    }


def pad(env: PrimitiveEnv, calls: list[dict], chooser: Chooser, rng, phase: str) -> None:
    """Continue the episode with `chooser` until the atomic budget is spent (or overrun)."""
    while env.steps_used < env.horizon and not (calls and calls[-1]["discard"]):
        i, p = chooser(env, len(calls), rng)
        _, r, _, info = env.step(i, p)
        calls.append(call_record(info, r, phase))


def run_behaviour(env: PrimitiveEnv, seed: int, chooser: Chooser, rng) -> list[dict]:
    env.reset(seed)
    calls: list[dict] = []
    pad(env, calls, chooser, rng, "behaviour")
    return calls


def run_plan_padded(env: PrimitiveEnv, plan: Plan, seed: int, padding: Chooser, rng):
    """The plan's calls (maple_cli.plans.run_episode), then `padding` to the budget's end."""
    res = run_episode(env, plan, seed, keep_calls=True)
    calls = [call_record(c, c["reward"], "plan") for c in res.calls]
    plan_calls = len(calls)
    pad(env, calls, padding, rng, "padding")
    return calls, plan_calls


def episode_stats(calls: list[dict], gamma: float, rs: float, aff_scale: float) -> dict:
    stored = [c for c in calls if not c["discard"]]
    disc = gamma ** np.arange(len(stored))
    r = np.array([c["reward"] for c in stored])
    task_last = np.array([c["task_reward"] for c in stored])
    pen = r - task_last  # = -aff_scale * (1 - score)
    is_plan = np.array([c["phase"] == "plan" for c in stored], dtype=bool)
    g = float(np.sum(disc * rs * r))
    t_n = len(stored)
    r_last = float(r[-1]) if t_n else 0.0
    g_boot = g + (gamma**t_n) * rs * r_last / (1.0 - gamma)
    # the runner's 0-100 score leaves the discarded call out too (it breaks before adding)
    return {
        "G": g,
        "G_boot": float(g_boot),
        "G_task": float(np.sum(disc * rs * task_last)),
        "G_penalty": float(np.sum(disc * rs * pen)),
        "G_task_plan_phase": float(np.sum((disc * rs * task_last)[is_plan])),
        "G_task_after_plan": float(np.sum((disc * rs * task_last)[~is_plan])),
        "G_task_last10": float(np.sum((disc * rs * task_last)[-10:])),
        "task_reward_last_sum": float(task_last.sum()),
        "task_reward_atomic_sum": float(sum(c["task_reward_sum"] for c in stored)),
        "penalty_sum": float(-pen.sum()),
        "calls": t_n,
        "discarded_calls": len(calls) - t_n,
        "atomic_steps": int(sum(c["atomic_steps"] for c in stored)),
        "success_any": bool(any(c["success_any"] for c in stored)),
        "success_end": bool(stored[-1]["success_end"]) if stored else False,
        "r_last": r_last,
    }


def aggregate(eps: list[dict], horizon: int, task_rs: float) -> dict:
    out: dict = {"episodes": len(eps)}
    for key in (
        "G",
        "G_boot",
        "G_task",
        "G_penalty",
        "G_task_plan_phase",
        "G_task_after_plan",
        "G_task_last10",
        "task_reward_last_sum",
        "task_reward_atomic_sum",
        "penalty_sum",
        "calls",
        "atomic_steps",
        "r_last",
    ):
        v = np.array([e[key] for e in eps], dtype=float)
        out[key] = float(v.mean())
        out[key + "_std"] = float(v.std())
    out["reward_norm"] = 100.0 * out["task_reward_atomic_sum"] / (horizon * task_rs)
    out["success_rate"] = float(np.mean([e["success_any"] for e in eps]))
    out["success_end_rate"] = float(np.mean([e["success_end"] for e in eps]))
    out["discarded_calls"] = float(np.mean([e["discarded_calls"] for e in eps]))
    out["G_per_episode"] = [round(e["G"], 3) for e in eps]
    return out


def scores_at_reset(env: PrimitiveEnv, seeds: list[int], draws: int = 200) -> dict:
    """Per primitive: the affordance score of uniformly random parameters at the reset state,
    computed as PrimitiveEnv.step computes it (before the call runs; nothing is stepped)."""
    out = {}
    per: dict[str, list[float]] = {n: [] for n in env.names}
    for s in seeds:
        env.reset(s)
        rng = np.random.default_rng([s, 3])
        points = env.env.maple_points()
        for i, prim in enumerate(env.library):
            pts = affordance.group_points(env._groups[i], points)
            for _ in range(draws):
                if pts is None:
                    per[prim.name].append(1.0)
                    continue
                flat = rng.uniform(-1.0, 1.0, env.max_param_dim)[: env.param_dims[i]]
                values = bind(prim, flat, env.spec.workspace, env.atomic_dim)
                x = reached_point(prim, values)
                x = env.ctrl.pos() if x is None else x
                sc = affordance.score(pts, x, env._thresholds[i], env._aff_sharpness)
                per[prim.name].append(float(sc))
    for name, v in per.items():
        a = np.array(v)
        out[name] = {
            "mean_score": float(a.mean()),
            "mean_penalty": float(env._aff_scale * (1.0 - a).mean()),
            "share_score_above_0.5": float((a > 0.5).mean()),
        }
    return out


def eval_seed_clash(seeds: list[int], spec_seeds: range, n: int) -> list[int]:
    """Seeds of ours that the runner would use as evaluation seeds for some spec seed."""
    ours = set(seeds)
    hits = set()
    for s in spec_seeds:
        ev = np.random.SeedSequence([s, 1]).generate_state(n)
        hits |= ours & {int(v) for v in ev}
    return sorted(hits)


def diagnose(task: str, seeds: list[int], trunc_seeds: list[int]) -> dict:
    spec = load_spec(ROOT / f"specs/{task}.yaml", budget=BUDGET)
    env = build_env(spec)
    gamma, rs, aff = spec.agent.gamma, spec.agent.reward_scale, spec.affordances.scale
    horizon, task_rs = spec.task.horizon, spec.task.reward_scale
    plan = load_plan(ROOT / f"specs/plans/{task}.yaml", env)
    t0 = time.process_time()
    rows: dict[str, dict] = {}
    paddings = {"atomic_zero": only("atomic", False), "release": only("release", False)}
    paddings = {k: v for k, v in paddings.items() if v.needs <= set(env.names)}
    plan_trace = None
    for pname, padder in paddings.items():
        eps = []
        for s in seeds:
            rng = np.random.default_rng([s, 7])
            calls, n_plan = run_plan_padded(env, plan, s, padder, rng)
            st = episode_stats(calls, gamma, rs, aff)
            st["plan_calls"] = n_plan
            eps.append(st)
            if plan_trace is None:
                plan_trace = {
                    "seed": s,
                    "padding": pname,
                    "calls": [
                        {
                            k: (round(c[k], 4) if isinstance(c[k], float) else c[k])
                            for k in (
                                "primitive",
                                "reward",
                                "task_reward",
                                "affordance",
                                "atomic_steps",
                                "phase",
                                "discard",
                            )
                        }
                        for c in calls
                    ],
                }
        row = aggregate(eps, horizon, task_rs)
        row["plan_calls"] = float(np.mean([e["plan_calls"] for e in eps]))
        rows[f"plan+{pname}"] = row
        print(task, f"plan+{pname}", f"G={row['G']:.2f}", flush=True)
    behaviours = {**generic_behaviours(), **task_mixes(task)}
    behaviours = {
        k: v for k, v in behaviours.items() if getattr(v, "needs", set()) <= set(env.names)
    }
    for j, (bname, chooser) in enumerate(behaviours.items()):
        eps = []
        for s in seeds:
            rng = np.random.default_rng([s, 100 + j])
            eps.append(episode_stats(run_behaviour(env, s, chooser, rng), gamma, rs, aff))
        rows[bname] = aggregate(eps, horizon, task_rs)
        print(task, bname, f"G={rows[bname]['G']:.2f}", flush=True)
    # the plan truncated after each of its steps (a step = one entry of the plan file with
    # its repeats), padded with zero atomic calls (which hold the arm and the gripper)
    trunc = []
    for k in range(1, len(plan.steps)):
        part = Plan(plan.file, plan.steps[:k], plan.description)
        eps = []
        for s in trunc_seeds:
            rng = np.random.default_rng([s, 7])
            calls, n_plan = run_plan_padded(env, part, s, paddings["atomic_zero"], rng)
            st = episode_stats(calls, gamma, rs, aff)
            st["plan_calls"] = n_plan
            eps.append(st)
        a = aggregate(eps, horizon, task_rs)
        trunc.append(
            {
                "after_step": k,
                "last_primitive": plan.steps[k - 1].primitive,
                "plan_calls": float(np.mean([e["plan_calls"] for e in eps])),
                "G": a["G"],
                "G_std": a["G_std"],
                "G_boot": a["G_boot"],
                "success_rate": a["success_rate"],
                "penalty_sum": a["penalty_sum"],
                "episodes": len(eps),
            }
        )
        print(task, f"truncated after step {k}", f"G={a['G']:.2f}", flush=True)
    reset_scores = scores_at_reset(env, seeds)
    cpu = time.process_time() - t0
    env.close()
    collapse = {
        k: v["G"] for k, v in rows.items() if not k.startswith("plan+") and k != "uniform_random"
    }
    best_collapse = max(collapse, key=collapse.get)
    return {
        "task": task,
        "env": spec.task.env,
        "library": list(env.names),
        "gamma": gamma,
        "agent_reward_scale": rs,
        "affordance_scale": aff,
        "horizon": horizon,
        "task_reward_scale": task_rs,
        "seeds": seeds,
        "trunc_seeds": trunc_seeds,
        "behaviours": rows,
        "truncated_plan": trunc,
        "random_param_scores_at_reset": reset_scores,
        "plan_trace": plan_trace,
        "best_collapse": best_collapse,
        "plan_minus_best_collapse": {
            p: rows[p]["G"] - collapse[best_collapse] for p in rows if p.startswith("plan+")
        },
        "cpu_s": cpu,
    }


def fmt(x: float, nd: int = 1) -> str:
    return f"{x:.{nd}f}"


def write_md(result: dict, path: Path) -> None:
    lines = [
        "# Reward diagnosis: the agent's own discounted return per behaviour (issue #14, item 1)",
        "",
        f"Command: `{result['command']}`",
        "",
        f"Specs: specs/<task>.yaml, baseline maple, budget `{BUDGET}` "
        "(agent.gamma 0.99, agent.reward_scale 1.0, affordances.scale 15: the defaults; the "
        "quick budget changes neither). Seeds "
        f"{result['seeds'][0]}-{result['seeds'][-1]} ({len(result['seeds'])} per behaviour; "
        f"truncated plans on {len(result['trunc_seeds'])}); none is an evaluation seed of the "
        f"runner for spec seeds 0-99 (checked: clashes {result['eval_seed_clashes']}).",
        "",
        "G = sum_t 0.99^t x r_t over the stored calls of one episode from its first call, r_t = "
        "the call's last-step task reward - 15 x (1 - affordance score); the discarded "
        "overrun call excluded. G_boot adds 0.99^T r_last / (1 - 0.99), the time-limit "
        "bootstrap if the last call's reward persisted (an assumption, see docs/diagnosis.md). "
        "task/call = undiscounted sum of the per-call (last-step) task reward the agent sees; "
        "norm = the runner's 0-100 score (all atomic steps). pen = undiscounted affordance "
        "penalty total. succ = success at any step.",
        "",
    ]
    for task, r in result["tasks"].items():
        lines += [
            f"## {task}",
            "",
            "| behaviour | G (std) | G_boot | task/call | norm | pen | succ | calls |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for b, v in r["behaviours"].items():
            lines.append(
                f"| {b} | {fmt(v['G'])} ({fmt(v['G_std'])}) | {fmt(v['G_boot'])} | "
                f"{fmt(v['task_reward_last_sum'])} | {fmt(v['reward_norm'])} | "
                f"{fmt(v['penalty_sum'])} | {v['success_rate']:.0%} | {fmt(v['calls'])} |"
            )
        for p in r["plan_minus_best_collapse"]:
            v = r["behaviours"][p]
            lines.append("")
            lines.append(
                f"- {p}: {fmt(v['plan_calls'])} plan calls; G = {fmt(v['G'], 2)} = task "
                f"{fmt(v['G_task'], 2)} (during the plan {fmt(v['G_task_plan_phase'], 2)}, "
                f"after it {fmt(v['G_task_after_plan'], 2)}; last 10 calls "
                f"{fmt(v['G_task_last10'], 2)}) + penalty {fmt(v['G_penalty'], 2)}; "
                f"minus the best collapse ({r['best_collapse']}): "
                f"{fmt(r['plan_minus_best_collapse'][p], 2)}"
            )
        lines += [
            "",
            "Plan truncated after step k (then zero atomic calls to the budget's end):",
            "",
            "| k | last primitive | plan calls | G (std) | G_boot | succ |",
            "|---|---|---|---|---|---|",
        ]
        for t in r["truncated_plan"]:
            lines.append(
                f"| {t['after_step']} | {t['last_primitive']} | {fmt(t['plan_calls'])} | "
                f"{fmt(t['G'])} ({fmt(t['G_std'])}) | {fmt(t['G_boot'])} | "
                f"{t['success_rate']:.0%} |"
            )
        sc = r["random_param_scores_at_reset"]
        lines += [
            "",
            "Uniformly random parameters at the reset state (200 draws x each seed): mean "
            "penalty 15 x (1 - score), share of draws with score > 0.5: "
            + "; ".join(
                f"{n} {fmt(v['mean_penalty'], 2)}, {v['share_score_above_0.5']:.1%}"
                for n, v in sc.items()
            ),
            "",
            f"CPU: {fmt(r['cpu_s'])} s",
            "",
        ]
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed0", type=int, default=1000)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--trunc-episodes", type=int, default=5)
    ap.add_argument("--tasks", nargs="*", default=TASKS)
    args = ap.parse_args()
    seeds = list(range(args.seed0, args.seed0 + args.episodes))
    trunc_seeds = seeds[: args.trunc_episodes]
    clashes = eval_seed_clash(seeds, range(100), 20)
    if clashes:
        sys.exit(f"seeds {clashes} are evaluation seeds of the runner; pick another range")
    out = ROOT / "bench/results"
    out.mkdir(parents=True, exist_ok=True)
    path = out / "diagnose_rewards.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    tasks = old.get("tasks", {}) if old.get("seeds") == seeds else {}
    for task in args.tasks:
        tasks[task] = diagnose(task, seeds, trunc_seeds)
        result = {
            "command": "nice -n 10 .venv/bin/python bench/diagnose_rewards.py "
            + " ".join(sys.argv[1:]),
            "budget": BUDGET,
            "seeds": seeds,
            "trunc_seeds": trunc_seeds,
            "eval_seed_clashes": clashes,
            "machine": platform.machine(),
            "tasks": {t: tasks[t] for t in TASKS if t in tasks},
        }
        path.write_text(json.dumps(result, indent=1) + "\n")
        write_md(result, out / "diagnose_rewards.md")


if __name__ == "__main__":
    main()
