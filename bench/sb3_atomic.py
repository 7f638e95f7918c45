"""Stable-Baselines3's SAC against maple's `atomic` baseline on atomic Lift, same budget.

Both train on the same environment (specs/lift.yaml with the atomic baseline: one atomic
step per call, MAPLE's reward, truncated at the horizon) with the settings of one maple
budget, read from the resolved spec so that nothing is typed twice:

- networks: agent.hidden_sizes, ReLU (SB3: `net_arch`, the same);
- one learning rate, agent.lr (SB3 has one rate for networks and temperature; where
  agent.alpha_lr differs, settings.json says `alpha_lr_matches: false`);
- batch, buffer, tau, gamma: agent.* (the same);
- warm-up: train.warmup_steps (SB3: `learning_starts`);
- updates: train_steps_per_epoch after each expl_steps_per_epoch (SB3: `train_freq` = the
  exploration steps, `gradient_steps` = the train steps);
- entropy target: agent.high_entropy.param_target for its epochs, then -d (SB3:
  `target_entropy`, switched at the same atomic step by a callback);
- evaluation: deterministic, eval.episodes every eval.every epochs and eval.final_episodes
  at the end, on the reset seeds SeedSequence([seed, 1]) (SB3: the same seeds, counts and
  steps, on a second environment).

The differences that remain: SB3's warm-up actions are uniform (maple's come from the
untrained policy), its last-layer initialisation is PyTorch's default (maple's is uniform
+-init_w), and SB3 collects exactly expl_steps_per_epoch steps per round (maple whole
episodes until it has them).

    .venv/bin/pip install -e '.[sb3]'
    .venv/bin/python bench/sb3_atomic.py --budget quick --seeds 0     # both, side by side
    .venv/bin/python bench/sb3_atomic.py --plot-only                  # redraw from the runs

Each pair (maple, SB3) runs side by side as two one-thread processes, so both see the same
machine; wall and CPU seconds (the child's own rusage) per training atomic step are both
reported. Results: bench/results/sb3_atomic/ (sb3_atomic.json, .md, .png, and each run's
compact record).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results" / "sb3_atomic"
SPEC = ROOT / "specs" / "lift.yaml"
NAME = "lift"


def resolved(budget: str, seed: int, overrides: list[str]):
    from maple_cli.spec.loader import load_spec

    return load_spec(SPEC, baseline="atomic", budget=budget, overrides=[f"seed={seed}", *overrides])


def sb3_folder(runs: Path, seed: int) -> Path:
    return runs / NAME / "sb3_sac" / f"seed_{seed}"


def maple_folder(runs: Path, seed: int) -> Path:
    from maple_cli.run_folder import run_key

    return runs / run_key(NAME, "atomic", seed)


# ------------------------------------------------------------------------------ SB3 worker
def train_sb3(budget: str, seed: int, overrides: list[str], folder: Path) -> None:
    """SB3 SAC with the budget's settings; metrics.jsonl and final.json like a maple run."""
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    from maple_cli.gym import PrimitiveGymEnv

    torch.set_num_threads(1)
    spec = resolved(budget, seed, overrides)
    ag, tr, ev = spec.agent, spec.train, spec.eval
    env, eval_env = PrimitiveGymEnv(spec), PrimitiveGymEnv(spec)
    d = int(env.action_space.shape[0])
    target = ag.param_entropy_target if ag.param_entropy_target is not None else -float(d)
    phase_end = tr.warmup_steps + ag.high_entropy.epochs * tr.expl_steps_per_epoch
    seeds = np.random.SeedSequence([seed, 1]).generate_state(max(ev.episodes, ev.final_episodes))
    total = tr.warmup_steps + tr.epochs * tr.expl_steps_per_epoch
    every = ev.every * tr.expl_steps_per_epoch
    norm = 100.0 / (spec.task.horizon * spec.task.reward_scale)
    folder.mkdir(parents=True, exist_ok=True)
    metrics = folder / "metrics.jsonl"
    metrics.write_text("")
    t0, c0 = time.monotonic(), time.process_time()

    def evaluate(model, n: int) -> dict:
        ok, rewards = [], []
        for s in seeds[:n]:
            obs, _ = eval_env.reset(seed=int(s))
            success, reward, done = False, 0.0, False
            while not done:
                a, _ = model.predict(obs, deterministic=True)
                obs, _, term, trunc, info = eval_env.step(a)
                success = success or bool(info["task_success_any"])
                reward += float(info["task_reward_sum"])
                done = term or trunc
            ok.append(success)
            rewards.append(reward * norm)
        return {"success_rate": float(np.mean(ok)), "reward_norm": float(np.mean(rewards))}

    def log(row: dict) -> None:
        row.update(wall_s=time.monotonic() - t0, cpu_s=time.process_time() - c0)
        with metrics.open("a") as f:
            f.write(json.dumps(row) + "\n")

    class Schedule(BaseCallback):
        """The high-entropy phase's target, then -d; evaluations at maple's steps (at the
        start of a rollout, so after the previous round's gradient steps, as maple's)."""

        def __init__(self) -> None:
            super().__init__()
            self.next_eval = tr.warmup_steps + every

        def _on_step(self) -> bool:
            self.model.target_entropy = (
                ag.high_entropy.param_target if self.num_timesteps < phase_end else target
            )
            return True

        def _on_rollout_start(self) -> None:
            if self.next_eval <= self.num_timesteps < total:
                self.next_eval += every
                log({"atomic_steps": self.num_timesteps, **evaluate(self.model, ev.episodes)})

    model = SAC(
        "MlpPolicy",
        env,
        learning_rate=ag.lr,  # SB3 has one rate; `alpha_lr_matches` says if maple's differs
        buffer_size=ag.buffer_size,
        learning_starts=tr.warmup_steps,
        batch_size=ag.batch_size,
        tau=ag.tau,
        gamma=ag.gamma,
        train_freq=(tr.expl_steps_per_epoch, "step"),
        gradient_steps=tr.train_steps_per_epoch,
        ent_coef=f"auto_{ag.init_alpha}",
        target_entropy=ag.high_entropy.param_target if ag.high_entropy.epochs else target,
        policy_kwargs={"net_arch": list(ag.hidden_sizes)},
        seed=seed,
        device="cpu",
        verbose=0,
    )
    model.learn(total_timesteps=total, callback=Schedule())
    row = {"atomic_steps": total, **evaluate(model, ev.final_episodes)}
    log(row)
    row["episodes"] = ev.final_episodes
    (folder / "final.json").write_text(json.dumps(row, indent=2) + "\n")
    (folder / "settings.json").write_text(
        json.dumps(
            {
                "sb3": __import__("stable_baselines3").__version__,
                "budget": budget,
                "seed": seed,
                "learning_rate": model.learning_rate,
                "alpha_lr_matches": ag.alpha_lr in (None, ag.lr),
                "net_arch": list(ag.hidden_sizes),
                "batch_size": ag.batch_size,
                "buffer_size": ag.buffer_size,
                "tau": ag.tau,
                "gamma": ag.gamma,
                "learning_starts": tr.warmup_steps,
                "train_freq": tr.expl_steps_per_epoch,
                "gradient_steps": tr.train_steps_per_epoch,
                "target_entropy": [ag.high_entropy.param_target, target],
                "phase_end_step": phase_end,
            },
            indent=2,
        )
        + "\n"
    )
    env.close()
    eval_env.close()


# ------------------------------------------------------------------------------ driver
def run_pair(budget: str, seed: int, overrides: list[str], runs: Path) -> dict:
    """maple's atomic run and SB3's, side by side; each child's own CPU seconds."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": "egl"}
    sets = [a for o in overrides for a in ("--set", o)]
    ours = [sys.executable, "-m", "maple_cli", "run", str(SPEC), "--baseline", "atomic",
            "--budget", budget, "--seed", str(seed), "--runs-dir", str(runs), "--no-progress",
            "--set", "logging.video.evaluations=none", *sets]  # fmt: skip
    theirs = [sys.executable, __file__, "--worker", "--budget", budget, "--seed", str(seed),
              "--runs-dir", str(runs), *sets]  # fmt: skip
    procs = {
        "maple": subprocess.Popen(ours, cwd=ROOT, env=env),
        "sb3": subprocess.Popen(theirs, cwd=ROOT, env=env),
    }
    cpu, wall, t0 = {}, {}, time.monotonic()
    left = dict(procs)
    while left:
        pid, status, usage = os.wait4(-1, 0)
        for k, p in list(left.items()):
            if p.pid == pid:
                p.returncode = os.waitstatus_to_exitcode(status)
                cpu[k] = usage.ru_utime + usage.ru_stime
                wall[k] = time.monotonic() - t0
                del left[k]
    bad = {k: p.returncode for k, p in procs.items() if p.returncode}
    if bad:
        raise SystemExit(f"seed {seed}: runs failed: {bad}")
    return {"seed": seed, "cpu_s": cpu, "wall_s": wall}


def method_record(folder: Path, timing: dict, key: str) -> dict:
    """One method's curve, final figures and times from its run folder."""
    from maple_cli.run_folder import MetricsFile

    final = json.loads((folder / "final.json").read_text())
    return {
        "curve": [
            (r["atomic_steps"], r["success_rate"], r["reward_norm"])
            for r in MetricsFile(folder / "metrics.jsonl").rows()
        ],
        "final_success": final["success_rate"],
        "final_reward_norm": final["reward_norm"],
        "atomic_steps": final["atomic_steps"],
        "wall_s": timing.get("wall_s", {}).get(key),
        "cpu_s": timing.get("cpu_s", {}).get(key),
    }


def summarise(runs: Path, seeds: list[int], timing: dict[int, dict], budget: str) -> dict:
    out: dict = {"budget": budget, "task": "Lift", "seeds": seeds, "runs": {}}
    for s in seeds:
        t = timing.get(s, {})
        out["runs"][s] = {
            "maple_atomic": method_record(maple_folder(runs, s), t, "maple"),
            "sb3_sac": method_record(sb3_folder(runs, s), t, "sb3"),
        }
    return out


def write(doc: dict, results: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results.mkdir(parents=True, exist_ok=True)
    (results / "sb3_atomic.json").write_text(json.dumps(doc, indent=2) + "\n")
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    lines = ["| seed | method | final success | final reward /100 | atomic steps | wall s | "
             "CPU s | atomic steps per wall s | per CPU s |", "|" + "---|" * 9]  # fmt: skip
    for s, methods in doc["runs"].items():
        for m, style in (("maple_atomic", "-"), ("sb3_sac", "--")):
            r = methods[m]
            x = [c[0] for c in r["curve"]]
            axes[0].plot(x, [100 * c[1] for c in r["curve"]], style, label=f"{m} seed {s}")
            axes[1].plot(x, [c[2] for c in r["curve"]], style, label=f"{m} seed {s}")
            wall, cpu = r["wall_s"], r["cpu_s"]
            rate = f"{r['atomic_steps'] / wall:.0f}" if wall else "-"
            crate = f"{r['atomic_steps'] / cpu:.0f}" if cpu else "-"
            lines.append(
                f"| {s} | {m} | {r['final_success']:.0%} | {r['final_reward_norm']:.1f} | "
                f"{r['atomic_steps']} | {wall or 0:.0f} | {cpu or 0:.0f} | {rate} | {crate} |"
            )
    axes[0].set(xlabel="atomic steps", ylabel="eval success (%)", title="Lift, atomic action")
    axes[1].set(xlabel="atomic steps", ylabel="eval task reward /100")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(results / "sb3_atomic.png", dpi=110)
    (results / "sb3_atomic.md").write_text(
        f"# SB3 SAC vs maple atomic, Lift, budget {doc['budget']}\n\n" + "\n".join(lines) + "\n"
    )


def keep(runs: Path, seeds: list[int], results: Path) -> None:
    """Each run's compact record (never checkpoints) under bench/results/sb3_atomic/."""
    import shutil

    for s in seeds:
        for src, dst in ((maple_folder(runs, s), f"maple_atomic_seed_{s}"),
                         (sb3_folder(runs, s), f"sb3_sac_seed_{s}")):  # fmt: skip
            out = results / dst
            out.mkdir(parents=True, exist_ok=True)
            for f in ("spec.yaml", "run.json", "metrics.jsonl", "final.json", "settings.json"):
                if (src / f).is_file():
                    shutil.copy2(src / f, out / f)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", default="quick")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--seed", type=int, default=0, help="(worker) the seed")
    ap.add_argument("--set", dest="sets", action="append", default=[], help="dotted.key=VALUE")
    ap.add_argument("--runs-dir", type=Path, default=ROOT / "runs" / "sb3_atomic")
    ap.add_argument("--out", type=Path, default=RESULTS, help="where the results go")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--plot-only", action="store_true")
    a = ap.parse_args()
    if a.worker:
        train_sb3(a.budget, a.seed, a.sets, sb3_folder(a.runs_dir, a.seed))
        return
    timing_path = a.runs_dir / "timing.json"
    timing = {int(k): v for k, v in json.loads(timing_path.read_text()).items()} if (
        timing_path.is_file()) else {}  # fmt: skip
    if not a.plot_only:
        for s in a.seeds:
            timing[s] = run_pair(a.budget, s, a.sets, a.runs_dir)
            timing_path.parent.mkdir(parents=True, exist_ok=True)
            timing_path.write_text(json.dumps(timing, indent=2))
    doc = summarise(a.runs_dir, a.seeds, timing, a.budget)
    write(doc, a.out)
    keep(a.runs_dir, a.seeds, a.out)
    print((a.out / "sb3_atomic.md").read_text())


if __name__ == "__main__":
    main()
