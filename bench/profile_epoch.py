"""Where a quick-budget run's time goes, per epoch: exploration, gradient updates, evaluation,
checkpoints and logging, and inside the episodes the primitive layer, the controller, the
physics and robosuite's task code. The next bottleneck should be visible here.

A real `Runner` on Lift with the `quick` budget runs under cProfile for a few epochs (a
short warm-up first, excluded from the per-epoch figures; `--epochs` 3 with one evaluation of
10 episodes at the end, as quick evaluates every 3 epochs). Phases are the cumulative times
of the runner's own functions, split by caller; the breakdown of the environment step is by
function (tottime of MuJoCo's step functions, cumulative times of the lean loop's OSC
kernel, of robosuite's policy-step control and of the task's reward/observations).
The profiler's clock is CPU time of this process (load from other processes is not
counted); cProfile inflates Python-heavy code more than C, so read shares, not speeds.
Writes bench/results/profile_epoch.{json,md}.

    .venv/bin/python bench/profile_epoch.py [--loop fast|exact|robosuite] [--epochs 3]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import tempfile
import time
from pathlib import Path

import torch

from maple_cli.runner import Runner
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]


def find(stats: pstats.Stats, file_part: str, name: str) -> list[tuple]:
    return [k for k in stats.stats if file_part in k[0] and k[2] == name]


def cum(stats: pstats.Stats, file_part: str, name: str, caller: str | None = None) -> float:
    """Cumulative seconds of a function (only the part called from `caller`, if given)."""
    total = 0.0
    for key in find(stats, file_part, name):
        cc, nc, tt, ct, callers = stats.stats[key]
        if caller is None:
            total += ct
        else:
            total += sum(v[3] for k, v in callers.items() if k[2] == caller)
    return total


def tot(stats: pstats.Stats, file_part: str, name: str) -> float:
    return sum(stats.stats[k][2] for k in find(stats, file_part, name))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--loop", choices=["fast", "exact", "robosuite"], default="fast")
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=600)
    args = ap.parse_args()
    sets = [
        f"task.control_loop={args.loop}",
        f"train.epochs={args.epochs}",
        f"train.warmup_steps={args.warmup}",
        f"eval.every={args.epochs}",
        "eval.final_episodes=10",
    ]
    spec = load_spec(ROOT / "specs/lift.yaml", budget="quick", overrides=sets)
    torch.manual_seed(0)
    with tempfile.TemporaryDirectory() as tmp:
        runner = Runner(spec, Path(tmp) / "run", budget="quick", threads=1)
        prof = cProfile.Profile(time.process_time)  # CPU seconds: load elsewhere is not counted
        prof.enable()
        runner.run()
        prof.disable()
    st = pstats.Stats(prof)
    total = sum(v[2] for v in st.stats.values())
    r = "maple_cli/runner.py"
    warmup_share = cum(st, r, "_episode", "_loop")  # warm-up + exploration: split below
    c = runner.c
    expl_steps = c.atomic_steps
    warm_frac = min(c.warmup_steps, expl_steps) / max(expl_steps, 1)
    phases = {
        "exploration episodes": warmup_share * (1 - warm_frac),
        "gradient updates": cum(st, r, "_train"),
        "evaluation (episodes and metrics)": cum(st, r, "_evaluate"),
        "checkpoints": cum(st, r, "_save"),
    }
    warm = warmup_share * warm_frac
    episodes = cum(st, r, "_episode")
    video = cum(st, "maple_cli/logging/video.py", "grab")  # the final evaluation's film
    inside = {
        "policy (agent.act)": cum(st, "maple_cli/agents/sac.py", "act"),
        "episode logging (MCAP)": cum(st, "maple_cli/logging/mcap_log.py", "log_call")
        + cum(st, "maple_cli/logging/mcap_log.py", "log_episode"),
        "primitive layer (PrimitiveEnv.step minus the control step and video)": 0.0,
        "final evaluation's video (once per run; MuJoCo's renderer)": video,
        "controller: OSC substeps (lean kernel or robosuite's stack)": 0.0,
        "controller: policy substep (lean policy_control)": 0.0,
        "physics (mj_step1 + mj_step2 + mj_step + mj_forward)": sum(
            tot(st, "", f"<built-in method mujoco._functions.{f}>")
            for f in ("mj_step1", "mj_step2", "mj_step", "mj_forward")
        ),
        "task code (reward, observables, observations)": cum(
            st, "robosuite/environments", "_post_action"
        )
        + cum(st, "robosuite/environments/base.py", "_get_observations")
        + cum(st, "maple_cli/envs/lean_loop.py", "_sample_all")
        + cum(st, "robosuite/environments/base.py", "_update_observables"),
        "resets": cum(st, "maple_cli/envs/pamdp.py", "reset"),
    }  # fmt: skip
    env_step = cum(st, "maple_cli/envs/pamdp.py", "step")
    control_step = (
        cum(st, "maple_cli/envs/lean_loop.py", "step")
        if args.loop != "robosuite"
        else cum(st, "robosuite/environments/base.py", "step")
    )
    layer = env_step - control_step - video
    inside["primitive layer (PrimitiveEnv.step minus the control step and video)"] = layer
    policy_control = cum(st, "robosuite/robots/fixed_base_robot.py", "control")
    if args.loop != "robosuite":
        inside["controller: OSC substeps (lean kernel or robosuite's stack)"] = cum(
            st, "maple_cli/envs/lean_loop.py", "arm_torques"
        )
        inside["controller: policy substep (lean policy_control)"] = cum(
            st, "maple_cli/envs/lean_loop.py", "policy_control"
        )
    else:
        inside["controller: OSC substeps (lean kernel or robosuite's stack)"] = policy_control
        del inside["controller: policy substep (lean policy_control)"]
    inside["the rest (the substep loop itself, agent/buffer bookkeeping)"] = episodes - sum(
        inside.values()
    )
    epochs = args.epochs
    result = {
        "task": "Lift",
        "budget": "quick",
        "control_loop": args.loop,
        "epochs": epochs,
        "warmup_steps": c.warmup_steps,
        "exploration_steps": expl_steps,
        "updates": c.grad_steps,
        "profiled_s": total,
        "warmup_s": warm,
        "per_epoch_s": {k: v / epochs for k, v in phases.items()},
        "episodes_s": episodes,
        "inside_episodes_s": inside,
        "command": f"python bench/profile_epoch.py --loop {args.loop} --epochs {epochs} "
        f"--warmup {args.warmup}",
    }
    epoch_total = sum(phases.values()) / epochs
    lines = [
        f"Lift, quick budget, `task.control_loop: {args.loop}`, under cProfile "
        f"({epochs} epochs after a {c.warmup_steps}-step warm-up; one evaluation of 10 "
        "episodes every 3 epochs, as quick does).",
        "",
        "| per epoch | seconds | share |",
        "|---|---|---|",
    ]
    for k, v in phases.items():
        lines.append(f"| {k} | {v / epochs:.1f} | {v / epochs / epoch_total:.0%} |")
    lines.append(f"| **epoch** | **{epoch_total:.1f}** | 100% |")
    lines += ["", "| inside the episodes (exploration and evaluation) | share |", "|---|---|"]
    for k, v in inside.items():
        lines.append(f"| {k} | {v / episodes:.0%} |")
    out = ROOT / "bench/results"
    stem = "profile_epoch" if args.loop == "fast" else f"profile_epoch_{args.loop}"
    (out / f"{stem}.json").write_text(json.dumps(result, indent=2) + "\n")
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
